"""quad.fmu speed through fmpy: real-time factors, FMU overhead over the core, and RK45 at equal accuracy.

Run: `python benchmarks/fmu.py` (builds quad.fmu from the working tree into a temporary folder;
about 25 s). Every figure printed is measured in this run; the issue's targets are printed
next to them, not asserted.

1. RK4, h = 1 ms, Euler-Lagrange: the paper's step response in mode 1 for 20 s, through
   fmpy.simulate_fmu with output intervals 0.01 s and 0.1 s. Real-time factor = 20 s / wall time
   of the whole simulate_fmu call (extraction and instantiation included; their fixed cost is
   printed separately).
2. The same runs with quadfmu.core.Vehicle driven directly (advance per output interval, the
   outputs read at each), and the ratio FMU time / core time.
3. RK45: an open-loop 20 s tumble-and-climb (mode 0, each rotor (m g + 1 N) / 4, initial Euler
   rates (-0.3, -1.2, 1.5) rad/s) against a reference from RK4 with h = 1e-4 s; over a grid of
   rtol and max step h, the fastest setting whose largest attitude error (phi, theta, psi, at
   every 0.1 s) is <= 1e-6 rad, with its real-time factor.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.fmu.build import build_quad

STOP = 20.0
PAPER = {"phi0": -0.8, "theta0": -0.28, "psi0": 0.0, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0}
RECORD = ("x", "y", "z", "phi", "theta", "psi")
ATTITUDE = ("phi", "theta", "psi")
TARGET_RK4, TARGET_OVERHEAD, TARGET_RK45 = 140.0, 1.2, 800.0
RK45_RTOL = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
RK45_H = (0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5)
ATTITUDE_TOL = 1e-6


def best_of(n: int, fn):
    """(smallest wall time of n calls, result of the last call)."""
    best, result = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def fmu_run(fmu: str, start: dict, interval: float, stop: float = STOP, names=RECORD):
    return fmpy.simulate_fmu(fmu, stop_time=stop, output_interval=interval, start_values=start, output=list(names))


def core_run(start: dict, interval: float, stop: float = STOP, names=RECORD) -> dict:
    """Vehicle.advance per output interval, outputs read at each, like the FMU run."""
    params = Params(**{k: v for k, v in start.items() if k in Params.__dataclass_fields__})
    g = start.get
    initial = InitialConditions((g("x0", 0.0), g("y0", 0.0), g("z0", 0.0)), (0.0, 0.0, 0.0),
                                (g("phi0", 0.0), g("theta0", 0.0), g("psi0", 0.0)),
                                (g("dphi0", 0.0), g("dtheta0", 0.0), g("dpsi0", 0.0)))
    inputs = Inputs(mode=int(g("mode", 1)), omega=tuple(float(g(f"omega{i}", 0.0)) for i in range(1, 5)))
    vehicle = Vehicle(params, initial)
    n = int(round(stop / interval))
    rows = np.empty((n + 1, len(names)))
    out = vehicle.outputs()
    rows[0] = [out[k] for k in names]
    for i in range(n):
        vehicle.advance(inputs, (i + 1) * interval - i * interval)
        out = vehicle.outputs()
        rows[i + 1] = [out[k] for k in names]
    return {k: rows[:, j] for j, k in enumerate(names)}


def tumble_start() -> dict:
    p = Params()
    w = math.sqrt((p.m * p.g + 1.0) / (4.0 * p.k))
    return {"mode": 0, **{f"omega{i}": w for i in range(1, 5)}, "dphi0": -0.3, "dtheta0": -1.2, "dpsi0": 1.5}


def attitude_error(run, reference: dict) -> float:
    return max(float(np.max(np.abs(np.asarray(run[k]) - reference[k]))) for k in ATTITUDE)


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="quadfmu_bench_") as tmp:
        fmu = str(build_quad(Path(tmp) / "quad.fmu"))
        print(f"quad.fmu built from the working tree; Python {sys.version.split()[0]}, fmpy {fmpy.__version__}")
        fixed, _ = best_of(3, lambda: fmu_run(fmu, PAPER, 0.01, stop=0.01))
        print(f"fixed cost of one simulate_fmu call (extract, load, instantiate, 1 step): {fixed * 1e3:.1f} ms\n")

        print(f"1./2. RK4, h = 1 ms, Euler-Lagrange, mode 1 step response, {STOP:g} s")
        rk4_rtf, ratio = {}, {}
        for interval in (0.01, 0.1):
            t_fmu, res = best_of(3, lambda interval=interval: fmu_run(fmu, PAPER, interval))
            t_core, ref = best_of(3, lambda interval=interval: core_run(PAPER, interval))
            dev = max(float(np.max(np.abs(res[k] - ref[k]))) for k in RECORD)
            rk4_rtf[interval] = STOP / t_fmu
            ratio[interval] = t_fmu / t_core
            print(f"   output interval {interval:g} s: FMU {t_fmu:.3f} s = {STOP / t_fmu:.0f}x real time; "
                  f"core {t_core:.3f} s = {STOP / t_core:.0f}x; FMU / core = {t_fmu / t_core:.2f} "
                  f"(FMU minus fixed cost / core = {(t_fmu - fixed) / t_core:.2f}); max |FMU - core| {dev:.1e}")
        print(f"   target RK4 >= {TARGET_RK4:g}x real time: {verdict(min(rk4_rtf.values()) >= TARGET_RK4)} "
              f"(measured {rk4_rtf[0.01]:.0f}x at 0.01 s, {rk4_rtf[0.1]:.0f}x at 0.1 s)")
        print(f"   target FMU / core <= {TARGET_OVERHEAD:g}: {verdict(max(ratio.values()) <= TARGET_OVERHEAD)} "
              f"(measured {ratio[0.01]:.2f} at 0.01 s, {ratio[0.1]:.2f} at 0.1 s)")

        print(f"\n3. RK45 at equal accuracy: open-loop tumble, {STOP:g} s, attitude error <= {ATTITUDE_TOL:g} rad")
        start = tumble_start()
        t_ref, reference = best_of(1, lambda: core_run({**start, "integrator": 3, "h": 1e-4}, 0.1, names=ATTITUDE))
        check = core_run({**start, "integrator": 3, "h": 5e-5}, 0.1, names=ATTITUDE)
        print(f"   reference: RK4 h = 1e-4 through the core ({t_ref:.1f} s); it differs from RK4 h = 5e-5 by "
              f"{attitude_error(check, reference):.1e} rad")
        rk4_time, rk4_res = best_of(2, lambda: fmu_run(fmu, start, 0.1, names=ATTITUDE))
        print(f"   for comparison, RK4 h = 1 ms through the FMU: {STOP / rk4_time:.0f}x real time (open loop), "
              f"attitude error {attitude_error(rk4_res, reference):.1e} rad")
        results = []
        print("   rtol    h max   wall s   x real time   attitude error rad")
        for rtol in RK45_RTOL:
            for h in RK45_H:
                s = {**start, "integrator": 4, "rtol": rtol, "h": h}
                wall, res = best_of(2, lambda s=s: fmu_run(fmu, s, 0.1, names=ATTITUDE))
                err = attitude_error(res, reference) if len(res) == len(reference["phi"]) else math.inf
                results.append((wall, rtol, h, err))
                mark = " ok" if err <= ATTITUDE_TOL else ""
                print(f"   {rtol:5.0e}  {h:6.3f}  {wall:7.3f}  {STOP / wall:12.0f}   {err:.1e}{mark}")
        passing = sorted(r for r in results if r[3] <= ATTITUDE_TOL)
        if passing:
            _, rtol, h, err = passing[0]
            s = {**start, "integrator": 4, "rtol": rtol, "h": h}
            wall, _ = best_of(3, lambda: fmu_run(fmu, s, 0.1, names=ATTITUDE))
            print(f"   fastest within {ATTITUDE_TOL:g} rad: rtol {rtol:g}, h {h:g} s -> {STOP / wall:.0f}x real time "
                  f"(best of 3: {wall:.3f} s; {STOP / (wall - fixed):.0f}x without the fixed cost), attitude error "
                  f"{err:.1e} rad; target >= {TARGET_RK45:g}x: {verdict(STOP / wall >= TARGET_RK45)}")
        else:
            print(f"   no setting reaches {ATTITUDE_TOL:g} rad; target >= {TARGET_RK45:g}x: NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
