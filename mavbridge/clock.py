"""Pacing against a monotonic clock with absolute deadlines: step n is due at start + n step / speed.

Deadlines never accumulate error (no drift). A loop that falls more than MAX_LAG behind (the
machine was suspended, a debugger stopped it) is re-anchored instead of racing to catch up;
that is counted. speed 0 means as fast as possible: every step is due at once.
"""

from __future__ import annotations

import time
from array import array

MAX_LAG = 1.0  # s of wall time
LATENESS_SAMPLES = 1 << 16  # step lateness samples kept for the statistics


class Pacer:
    def __init__(self, step: float, speed: float, clock=time.monotonic) -> None:
        if not step > 0:
            raise ValueError(f"step {step!r} must be > 0")
        if not speed >= 0:
            raise ValueError(f"speed {speed!r} must be >= 0")
        self.step = step
        self.speed = speed
        self.clock = clock
        self.start = clock()
        self.n = 0
        self.resyncs = 0
        self.lateness = array("d")  # s, wall time each step began after its deadline (ring buffer)
        self._next_sample = 0

    @property
    def period(self) -> float:
        """Wall seconds per step (0 when unpaced)."""
        return self.step / self.speed if self.speed > 0 else 0.0

    def restart(self) -> None:
        self.start = self.clock()
        self.n = 0

    def deadline(self) -> float:
        return self.start + self.n * self.period

    def due(self, now: float) -> bool:
        return self.speed == 0 or now >= self.deadline()

    def stepped(self, began: float) -> None:
        """Record that the step due at deadline() began at `began`; move to the next one."""
        if self.speed > 0:
            late = began - self.deadline()
            if late > MAX_LAG:
                self.resyncs += 1
                self.start = began - self.n * self.period
                late = 0.0
            self.note_lateness(late)
        self.n += 1

    def note_lateness(self, late: float) -> None:
        """One step's lateness, for the statistics (a step taken elsewhere, e.g. in compiled code)."""
        if len(self.lateness) < LATENESS_SAMPLES:
            self.lateness.append(late)
        else:
            self.lateness[self._next_sample] = late
            self._next_sample = (self._next_sample + 1) % LATENESS_SAMPLES

    def lateness_percentiles(self, *qs: float) -> list[float]:
        data = sorted(self.lateness)
        if not data:
            return [0.0 for _ in qs]
        return [data[min(int(q / 100.0 * len(data)), len(data) - 1)] for q in qs]
