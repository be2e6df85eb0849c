"""quad.fmu and quad_native.fmu speed: real-time factors in fmpy and in a C host, FMU overhead
over the core, and RK45 at equal accuracy.

Run: `python benchmarks/fmu.py` (builds both FMUs from the working tree into a temporary folder;
about a minute). Every figure printed is measured in this run; the issues' targets are printed
next to them, not asserted.

0. Both FMUs, RK4 h = 1 ms, Euler-Lagrange, the mode 1 step response for 20 s, stepped by an
   fmpy FMU2Slave loop (doStep, then getReal of six outputs, as a host does): communication
   steps of 10 ms (bounded by fmpy's cost per call) and 1 s (bounded by the model's own cost),
   the ratio native / Python; the C host of docs/c_host/ on quad_native.fmu at 10 ms steps, and
   what one internal step and one fmpy call cost; RK45 on quad_native.fmu over the grid of 3.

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

The floor: the same tumble as the plainest pure-Python program would step it (floor_run: a
quaternion Newton-Euler right-hand side, classic RK4 at h = 1 ms, no controller, no checks, no
outputs), timed in this run. quad.fmu's figures are also printed as multiples of the floor's
real-time factor, so a change in the model's cost shows whatever the machine's load: RK4 at 1 s
communication steps (the model's own cost, fmpy's per-call cost spread thin) on the floor's own
motion, the open-loop tumble, in both formulations (like for like), and on the step response,
whose attitude PID the floor does not have; and RK45's fastest setting in the FMU2Slave loop.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.fmu.build import build_quad
from quadfmu.native.build import build_native

STOP = 20.0
PAPER = {"phi0": -0.8, "theta0": -0.28, "psi0": 0.0, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0}
RECORD = ("x", "y", "z", "phi", "theta", "psi")
ATTITUDE = ("phi", "theta", "psi")
TARGET_RK4, TARGET_OVERHEAD, TARGET_RK45 = 140.0, 1.2, 800.0
TARGET_NATIVE_FMPY, TARGET_NATIVE_RATIO, TARGET_C_HOST = 1000.0, 50.0, 5000.0
TARGET_RK4_FLOOR, TARGET_RK45_FLOOR = 0.8, 8.0  # quad.fmu's real-time factor / the floor's
C_HOST = Path(__file__).resolve().parent.parent / "docs" / "c_host" / "c_host.c"
C_HOST_STEPS = 20000  # 200 s simulated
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


def floor_run(stop: float = STOP, h: float = 1e-3) -> tuple:
    """The tumble of section 3 stepped by the plainest pure-Python program: quaternion
    Newton-Euler, RK4 at h, the thrust held, the quaternion renormalised after each step."""
    p = Params()
    m, g, ixx, iyy, izz = p.m, p.g, p.Ixx, p.Iyy, p.Izz
    thrust = p.m * p.g + 1.0
    kx, ky, kz = (izz - iyy) / ixx, (ixx - izz) / iyy, (iyy - ixx) / izz

    def f(s):
        _, _, _, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr = s
        a = 2.0 * thrust / m
        return (vx, vy, vz, a * (qx * qz + qw * qy), a * (qy * qz - qw * qx),
                0.5 * a * (1.0 - 2.0 * (qx * qx + qy * qy)) - g,
                -0.5 * (qx * wp + qy * wq + qz * wr), 0.5 * (qw * wp + qy * wr - qz * wq),
                0.5 * (qw * wq + qz * wp - qx * wr), 0.5 * (qw * wr + qx * wq - qy * wp),
                -kx * wq * wr, -ky * wr * wp, -kz * wp * wq)

    s = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -0.3, -1.2, 1.5)
    for _ in range(int(round(stop / h))):
        k1 = f(s)
        k2 = f(tuple(y + 0.5 * h * k for y, k in zip(s, k1)))
        k3 = f(tuple(y + 0.5 * h * k for y, k in zip(s, k2)))
        k4 = f(tuple(y + h * k for y, k in zip(s, k3)))
        s = tuple(y + h / 6.0 * (a + 2.0 * (b + c) + d) for y, a, b, c, d in zip(s, k1, k2, k3, k4))
        n = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
        s = (*s[:6], s[6] / n, s[7] / n, s[8] / n, s[9] / n, *s[10:])
    return s


def timed_floor() -> tuple[float, float]:
    """(wall, CPU) real-time factors of floor_run, each the best of 5."""
    wall, cpu = math.inf, math.inf
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        floor_run()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return STOP / wall, STOP / cpu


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


def step_loop(fmu: str, start: dict, interval: float, stop: float = STOP, names=RECORD):
    """(wall time, CPU time of the stepping loop, last outputs): FMU2Slave, doStep + getReal per step."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.simulation import apply_start_values

    md = fmpy.read_model_description(fmu)
    unzipped = fmpy.extract(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    apply_start_values(slave, md, dict(start))  # each by its type: quad_native refuses a Real for an Integer
    slave.exitInitializationMode()
    refs = [vr[n] for n in names]
    n = int(round(stop / interval))
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        slave.doStep(i * interval, (i + 1) * interval - i * interval)
        values = slave.getReal(refs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return wall, cpu, values


def c_host_run(fmu: str, tmp: Path) -> tuple[float, float] | None:
    """(wall, CPU) time of C_HOST_STEPS steps of 10 ms in docs/c_host/c_host.c (None without gcc)."""
    import subprocess
    import zipfile

    if shutil.which("gcc") is None:
        return None
    exe = tmp / "c_host"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(C_HOST), "-ldl", "-I",
                    str(Path(fmpy.__file__).parent / "c-code")], check=True)
    unzipped = tmp / "native_unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipped)
    md = fmpy.read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    best = (math.inf, math.inf)
    for _ in range(5):
        out = subprocess.run([str(exe), str(unzipped), md.guid, "quad_native", str(vr["phi0"]), str(vr["z"]),
                              str(vr["phi"]), str(C_HOST_STEPS)], capture_output=True, text=True, check=True,
                             env={"PATH": "/usr/bin:/bin"})
        words = next(s for s in out.stdout.splitlines() if s.startswith("wall=")).split()
        best = (min(best[0], float(words[0].split("=")[1])), min(best[1], float(words[2].split("=")[1])))
    return best


def native_section(fmu: str, native: str, tmp: Path, floor: tuple[float, float]) -> None:
    print(f"0. quad.fmu and quad_native.fmu, RK4, h = 1 ms, Euler-Lagrange, mode 1 step response, {STOP:g} s, "
          f"FMU2Slave loop (doStep + getReal of {len(RECORD)} outputs per step)")
    print("   (wall time; in brackets the process's CPU time, what the figure would be on an idle machine)")
    rtf, cpu_rtf = {}, {}
    for interval in (0.01, 1.0):
        for name, path in (("quad.fmu", fmu), ("quad_native.fmu", native)):
            runs = [step_loop(path, PAPER, interval) for _ in range(5)]
            wall, cpu, values = min(r[0] for r in runs), min(r[1] for r in runs), runs[-1][2]
            rtf[name, interval], cpu_rtf[name, interval] = STOP / wall, STOP / cpu
            print(f"   {name:16s} communication step {interval:5g} s: {wall * 1e3:8.1f} ms = {STOP / wall:8.0f}x "
                  f"real time [{STOP / cpu:.0f}x] (phi at {STOP:g} s: {values[3]:.12f})")
    floor_wall, floor_cpu = floor
    for interval in (0.01, 1.0):
        print(f"   quad.fmu at {interval:g} s steps / the floor: {rtf['quad.fmu', interval] / floor_wall:.2f} "
              f"[{cpu_rtf['quad.fmu', interval] / floor_cpu:.2f}]")
    like_the_floor(fmu)
    ratio = rtf["quad_native.fmu", 1.0] / rtf["quad.fmu", 1.0]
    native_10ms = rtf["quad_native.fmu", 0.01]
    print(f"   target quad_native >= {TARGET_NATIVE_FMPY:g}x real time in fmpy at 10 ms steps: "
          f"{verdict(native_10ms >= TARGET_NATIVE_FMPY)} (measured {native_10ms:.0f}x)")
    cpu_ratio = cpu_rtf["quad_native.fmu", 1.0] / cpu_rtf["quad.fmu", 1.0]
    print(f"   target native / Python >= {TARGET_NATIVE_RATIO:g} at 1 s steps: {verdict(ratio >= TARGET_NATIVE_RATIO)} "
          f"(measured {ratio:.0f} [{cpu_ratio:.0f}]; {rtf['quad_native.fmu', 0.01] / rtf['quad.fmu', 0.01]:.0f} "
          f"at 10 ms steps)")
    timed = c_host_run(native, tmp)
    if timed is None:
        print("   C host: no gcc here, skipped")
        return
    wall, cpu = timed
    simulated = C_HOST_STEPS * 0.01
    c_rtf = simulated / wall
    print(f"   C host (docs/c_host/, nothing preloaded), 10 ms steps, {simulated:g} s: {wall * 1e3:.1f} ms = "
          f"{c_rtf:.0f}x real time [{simulated / cpu:.0f}x]; target >= {TARGET_C_HOST:g}x: "
          f"{verdict(c_rtf >= TARGET_C_HOST)}")
    fmpy_call = STOP / cpu_rtf["quad_native.fmu", 0.01] / (STOP / 0.01) - cpu / C_HOST_STEPS
    print(f"   where the time goes (CPU time): one internal step of 1 ms (controller sample + RK4 step + checks, "
          f"outputs once per 10 ms) {cpu / (simulated / 1e-3) * 1e6:.3f} us in C; fmpy's doStep + getReal through "
          f"ctypes add {fmpy_call * 1e6:.1f} us per communication step")


def like_the_floor(fmu: str) -> None:
    """quad.fmu on the floor's own motion (the open-loop tumble: no controller), RK4 at 1 s
    communication steps, in both formulations; and what the controller adds per internal step.
    Each figure alternates its runs with the floor's, so both see the same machine: on a shared
    machine the speed of a core changes by tens of percent from one second to the next."""
    steps = STOP / 1e-3
    print("   like for like, the floor's tumble (mode 0, no controller), RK4 h = 1 ms, 1 s steps, CPU time per step, "
          "each against the floor timed alternately with it:")
    ratios = {}
    for name, start in (("Euler-Lagrange", {**tumble_start(), "formulation": 1}),
                        ("quaternion", {**tumble_start(), "formulation": 2}),
                        ("the step response", PAPER)):
        fmu_cpu = floor_cpu = math.inf
        for _ in range(5):
            fmu_cpu = min(fmu_cpu, step_loop(fmu, start, 1.0)[1])
            c0 = time.process_time()
            floor_run()
            floor_cpu = min(floor_cpu, time.process_time() - c0)
        ratios[name] = floor_cpu / fmu_cpu
        print(f"     quad.fmu, {name:17s}: {fmu_cpu / steps * 1e6:6.2f} us per step, the floor "
              f"{floor_cpu / steps * 1e6:.2f} us: {ratios[name]:.2f}x the floor")
    print("     (the step response is mode 1, Euler-Lagrange: its attitude PID samples at every 1 ms step, which the "
          "floor does not have)")
    el = ratios["Euler-Lagrange"]
    print(f"   target quad.fmu RK4 >= {TARGET_RK4_FLOOR:g}x the floor on the floor's own motion (Euler-Lagrange, the "
          f"default): {verdict(el >= TARGET_RK4_FLOOR)} (measured {el:.2f})")


def rk45_grid(name: str, fmu: str, start: dict, reference: dict, floor: tuple[float, float]) -> None:
    """The RK45 grid on one FMU: every (rtol, h) setting, then the fastest within ATTITUDE_TOL."""
    fixed, _ = best_of(3, lambda: fmu_run(fmu, PAPER, 0.01, stop=0.01))
    rk4_time, rk4_res = best_of(2, lambda: fmu_run(fmu, start, 0.1, names=ATTITUDE))
    print(f"   {name}: RK4 h = 1 ms for comparison: {STOP / rk4_time:.0f}x real time (open loop), "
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
    if not passing:
        print(f"   {name}: no setting reaches {ATTITUDE_TOL:g} rad; target >= {TARGET_RK45:g}x: NOT met")
        return
    _, rtol, h, err = passing[0]
    loosest = max(r[1] for r in passing)
    s = {**start, "integrator": 4, "rtol": rtol, "h": h}
    wall, _ = best_of(3, lambda: fmu_run(fmu, s, 0.1, names=ATTITUDE))
    loops = [step_loop(fmu, s, 0.1, names=ATTITUDE) for _ in range(3)]
    loop, loop_cpu = min(r[0] for r in loops), min(r[1] for r in loops)
    print(f"   {name}: fastest within {ATTITUDE_TOL:g} rad: rtol {rtol:g}, h {h:g} s -> {STOP / wall:.0f}x real time "
          f"(best of 3: {wall:.3f} s; {STOP / max(wall - fixed, 1e-9):.0f}x without the fixed cost of "
          f"{fixed * 1e3:.1f} ms per simulate_fmu call), attitude error {err:.1e} rad; loosest rtol within "
          f"{ATTITUDE_TOL:g} rad: {loosest:g}; target >= {TARGET_RK45:g}x: {verdict(STOP / wall >= TARGET_RK45)}; "
          f"in an FMU2Slave loop at 0.1 s steps: {STOP / loop:.0f}x [{STOP / loop_cpu:.0f}x]")
    if name == "quad.fmu":
        floor_wall, floor_cpu = floor
        times, times_cpu = STOP / loop / floor_wall, STOP / loop_cpu / floor_cpu
        print(f"   quad.fmu RK45 (FMU2Slave loop) / the floor: {times:.2f} [{times_cpu:.2f}]; target >= "
              f"{TARGET_RK45_FLOOR:g} (CPU time): {verdict(times_cpu >= TARGET_RK45_FLOOR)}")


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
        native = str(build_native(Path(tmp) / "quad_native.fmu"))
        print(f"quad.fmu and quad_native.fmu built from the working tree; Python {sys.version.split()[0]}, "
              f"fmpy {fmpy.__version__}; load average {os.getloadavg()[0]:.2f} at the start\n")
        floor = timed_floor()
        print(f"floor (pure-Python quaternion Newton-Euler, RK4 h = 1 ms, the tumble of 3., no controller, checks or "
              f"outputs): {floor[0]:.0f}x real time [{floor[1]:.0f}x]\n")
        native_section(fmu, native, Path(tmp), floor)
        print()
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
        for name, path in (("quad.fmu", fmu), ("quad_native.fmu", native)):
            rk45_grid(name, path, start, reference, floor)
        print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
