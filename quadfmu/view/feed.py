"""The latest state of each vehicle of a flight, handed from the flight's loop to the view's server.

`store` runs in the flight loop's thread (a tap's callback) and only keeps a reference: no lock,
no copy, no encoding, nothing that can wait. The server's threads call `message`, which encodes
the newest snapshots once per change, however many browsers read them.
"""

from __future__ import annotations

import json
import math
import threading
import time


def finite(value):
    """`value` with every non-finite float as None (JSON has no NaN; a browser's parser refuses it)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


class LiveFeed:
    """One slot per vehicle: (wall time, simulation time, values) of its latest snapshot."""

    def __init__(self, vehicles: int) -> None:
        self._latest: list[tuple[float, float, dict] | None] = [None] * vehicles
        self._count = 0  # snapshots stored so far: the server sends only when it moved
        self._encoded: tuple[int, bytes] = (-1, b"")
        self._encode_lock = threading.Lock()

    def store(self, index: int, sim_time: float, values: dict) -> None:
        """Keep `values` (a dict the caller no longer changes) as vehicle `index`'s latest state."""
        self._latest[index] = (time.monotonic(), sim_time, values)
        self._count += 1

    def callback(self, index: int):
        """A tap callback `(sim_time, values)` storing into vehicle `index`'s slot."""
        return lambda sim_time, values: self.store(index, sim_time, values)

    @property
    def count(self) -> int:
        return self._count

    def message(self) -> tuple[int, bytes]:
        """(count, JSON of every vehicle's latest snapshot): one encoding per change, shared by all readers."""
        count = self._count
        with self._encode_lock:
            if self._encoded[0] != count:
                vehicles = [None if s is None else {"wall": s[0], "t": s[1], **finite(s[2])} for s in self._latest]
                self._encoded = (count, json.dumps({"vehicles": vehicles}, separators=(",", ":")).encode())
            return self._encoded
