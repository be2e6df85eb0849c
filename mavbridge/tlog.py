"""Telemetry log (.tlog): each packet as an 8-byte big-endian microsecond UNIX time stamp followed
by the raw MAVLink bytes, the format MAVProxy writes and pymavlink/mavlogdump read.

Each record is one write to a buffered file; close() flushes, so a clean shutdown leaves the
file complete up to its last record.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

_STAMP = struct.Struct(">Q")
FLUSH_INTERVAL = 1.0  # s


class Tlog:
    def __init__(self, path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb", buffering=1 << 16)  # noqa: SIM115 - closed in close()
        self._last_flush = time.monotonic()
        self.records = 0

    def write(self, packet: bytes, stamp: float | None = None) -> None:
        if self._file is None:
            return
        t = time.time() if stamp is None else stamp
        self._file.write(_STAMP.pack(int(t * 1e6)) + packet)
        self.records += 1

    def tick(self) -> None:
        """Flush now and then so that readers see a recent log."""
        now = time.monotonic()
        if self._file is not None and now - self._last_flush >= FLUSH_INTERVAL:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None
