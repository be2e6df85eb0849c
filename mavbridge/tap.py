"""Taps: copies of a vehicle's state, taken out of a loop that must not wait for them.

A loop that steps an FMU (the plant's lockstep, the built-in autopilot's real-time loop) offers
each step to its taps; a tap that is due has the loop read the outputs it names (one getReal)
and calls its callback in the loop's own thread. The callback must be quick (store, append,
hand over to a queue): whatever the tap's consumer does with the values (draw them, write them)
happens elsewhere. So a 3D view reads at most ~30 snapshots a wall second and a flight
recorder one every few milliseconds of simulation time, and neither slows the flight.

This module imports nothing of mavbridge: the plant and the built-in autopilot both use it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

# What a tap reads unless told otherwise: the true state (FMU outputs, ENU/FLU, SI units).
STATE_OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
                 "omega1_out", "omega2_out", "omega3_out", "omega4_out")


@dataclass
class Tap:
    """Calls `callback(sim_time, values)` at most every `sim_interval` s of simulation time and at
    most every `wall_interval` s of wall time (both when both are given; neither: every step).

    `values` maps each of `names` to the FMU output's value, plus what the loop knows besides the
    FMU (for example `armed`). A vehicle that starts a new flight calls `restart`: simulation time
    begins again at 0 and the next step is due at once.
    """

    callback: Callable[[float, dict], None]
    names: tuple[str, ...] = STATE_OUTPUTS
    sim_interval: float | None = None
    wall_interval: float | None = None
    next_sim: float = field(default=-math.inf, init=False)
    next_wall: float = field(default=-math.inf, init=False)

    def due(self, sim_time: float, wall_now: float) -> bool:
        return sim_time >= self.next_sim and wall_now >= self.next_wall

    def take(self, sim_time: float, wall_now: float, values: dict) -> None:
        """Hands `values` to the callback and schedules the next copy."""
        if self.sim_interval is not None:
            # A small tolerance: step times are sums of floats, and a tap every 0.02 s of a 0.004 s
            # step must not slip to every 0.024 s.
            self.next_sim = sim_time + self.sim_interval - 1e-9
        if self.wall_interval is not None:
            self.next_wall = wall_now + self.wall_interval
        self.callback(sim_time, values)

    def restart(self) -> None:
        self.next_sim = self.next_wall = -math.inf
