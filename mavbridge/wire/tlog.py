"""Telemetry log (.tlog): each packet as an 8-byte big-endian microsecond UNIX time stamp followed
by the raw MAVLink bytes, the format MAVProxy writes and pymavlink/mavlogdump read.

Each record is one write to a buffered file; close() flushes, so a clean shutdown leaves the
file complete up to its last record. A failing write (disk full) ends the log, not the bridge.
"""

from __future__ import annotations

import logging
import os
import struct
import time
from pathlib import Path

_STAMP = struct.Struct(">Q")
FLUSH_INTERVAL = 1.0  # s

log = logging.getLogger("mavbridge")


class Tlog:
    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb", buffering=1 << 16)  # noqa: SIM115 - closed in close()
        self._last_flush = time.monotonic()
        self.records = 0

    def write(self, packet: bytes, stamp: float | None = None) -> None:
        if self._file is None:
            return
        t = time.time() if stamp is None else stamp
        try:
            self._file.write(_STAMP.pack(int(t * 1e6)) + packet)
        except OSError as error:
            self._fail(error)
            return
        self.records += 1

    def tick(self) -> None:
        """Flush now and then so that readers see a recent log."""
        now = time.monotonic()
        if self._file is not None and now - self._last_flush >= FLUSH_INTERVAL:
            try:
                self._file.flush()
            except OSError as error:
                self._fail(error)
            self._last_flush = now

    def _fail(self, error: OSError) -> None:
        log.error("tlog %s: %s; no more records are written", self.path, error)
        try:
            self._file.close()
        except OSError:
            pass
        self._file = None

    def close(self) -> None:
        if self._file is not None:
            try:
                self._file.flush()
            except OSError as error:
                self._fail(error)
                return
            self._file.close()
            self._file = None
