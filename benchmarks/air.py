"""Cost of the air options, measured in one run: `python benchmarks/air.py`.

Prints, for the plain model and each option on its own and all together:
- microseconds per internal step of one closed-loop Vehicle (mode 2, EL, RK4; what quad.fmu runs),
- nanoseconds per vehicle-step of simulate_batch (mode 2, EL, RK4) for N = 1000 and 10000,
each with its ratio to the plain model. Turbulence is measured with drag on (without drag the
wind does nothing); the batch turbulence row uses one seed for all vehicles, and a row with 200
different seeds shows the cost of drawing 200 noise streams (pure Python, one block of 4096
steps per seed).
"""

from __future__ import annotations

import math
import time

import numpy as np

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.simulate import simulate_batch

DRAG = dict(rotor_drag=8e-5, drag_area_x=0.012, drag_area_y=0.012, drag_area_z=0.03)
OPTIONS = {
    "plain (vacuum)": {},
    "rotor drag": dict(rotor_drag=8e-5),
    "body drag": dict(drag_area_x=0.012, drag_area_y=0.012, drag_area_z=0.03),
    "turbulence + drag": dict(**DRAG, turbulence_intensity=1.0, turbulence_intensity_z=0.5),
    "ground effect": dict(ground_contact=True, rotor_radius=0.12),
    "everything": dict(**DRAG, turbulence_intensity=1.0, turbulence_intensity_z=0.5, ground_contact=True,
                       rotor_radius=0.12),
}
INITIAL = InitialConditions(position=(0.0, 0.0, 2.0))
INPUTS = Inputs(mode=2, position_ref=(1.0, -1.0, 2.5), wind=(4.0, 1.0, 0.0))


def cpu_seconds(fn) -> float:
    """CPU time of this process for one call of fn (s): other processes' load on a shared machine
    inflates wall time, much less the CPU time spent here."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def scalar_us_per_step(extra: dict, seconds: float = 2.0) -> float:
    p = Params(**extra)

    def run():
        v = Vehicle(p, INITIAL)
        v.advance(INPUTS, seconds)

    Vehicle(p, INITIAL).advance(INPUTS, 0.01)  # warm caches (noise block, kernels)
    return cpu_seconds(run) / (seconds / p.h) * 1e6


def batch_ns_per_vehicle_step(extra: dict, n: int, seconds: float = 0.2, seeds: bool = False) -> float:
    p = Params(**extra)
    params = [p.with_values(turbulence_seed=i) for i in range(n)] if seeds else p
    initial = np.repeat(np.array(INITIAL.el_state())[:, None], n, axis=1)
    inputs = {"mode": 2, "position_ref": [[1.0], [-1.0], [2.5]], "wind": [[4.0], [1.0], [0.0]]}
    simulate_batch(params, initial, inputs, 2 * p.h)  # warm

    def run():
        simulate_batch(params, initial, inputs, seconds)

    return cpu_seconds(run) / (n * seconds / p.h) * 1e9


def main(rounds: int = 5) -> None:
    # Rounds interleave the options, each keeping its best time: a shared machine's load drifts,
    # and this way it drifts over every option alike.
    print(f"air options: cost per step (best of {rounds} interleaved rounds), ratio to the plain model")
    best = {name: [math.inf] * 3 for name in OPTIONS}
    for _ in range(rounds):
        for name, extra in OPTIONS.items():
            row = (scalar_us_per_step(extra), batch_ns_per_vehicle_step(extra, 1000),
                   batch_ns_per_vehicle_step(extra, 10000, seconds=0.05))
            best[name] = [min(a, b) for a, b in zip(best[name], row)]
    print(f"{'option':22s} {'scalar us/step':>15s} {'x':>6s} {'batch N=1e3 ns':>15s} {'x':>6s} "
          f"{'batch N=1e4 ns':>15s} {'x':>6s}")
    base = best["plain (vacuum)"]
    for name, row in best.items():
        print(f"{name:22s} {row[0]:15.2f} {row[0] / base[0]:6.2f} {row[1]:15.1f} {row[1] / base[1]:6.2f} "
              f"{row[2]:15.1f} {row[2] / base[2]:6.2f}")
    # one noise block (4096 steps) per seed in pure Python: N seeds cost N blocks, over a block's length
    seeded = batch_ns_per_vehicle_step(OPTIONS["turbulence + drag"], 200, seconds=4.096, seeds=True)
    print(f"{'turbulence, 200 seeds':22s} {'':15s} {'':6s} {seeded:15.1f} {seeded / base[1]:6.2f}  (N = 200)")


if __name__ == "__main__":
    main()
