"""quad_native.fmu against quad.fmu, in fmpy (FMI 2.0, and FMI 3.0 for the native build) and in the
C host of docs/c_host/, on every platform this machine can run: x86-64 natively, win64 under Wine
and aarch64 under qemu-user. The last two are smoke figures (an emulator, a compatibility layer
and its start-up), not speed claims for those platforms.

Run: `python benchmarks/native.py [--host-only]` (--host-only: x86-64 only). It builds the FMUs
into a temporary folder: a few minutes the first time zig compiles its C libraries. Every figure
printed is measured in this run, with the load average beside it: on a shared machine the wall
times move with it, CPU times less.

Case: the paper's step response in mode 1, RK4 h = 1 ms, 10 ms communication steps, six outputs
read after every step (as a host does).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fmu import PAPER, RECORD, step_loop  # noqa: E402 - benchmarks/fmu.py, beside this file

from quadfmu.fmu.build import build_quad  # noqa: E402
from quadfmu.native.build import build_native  # noqa: E402
from quadfmu.native.platforms import zig_available, zig_cc  # noqa: E402

STOP = 20.0
INTERVAL = 0.01
C_HOST = ROOT / "docs" / "c_host" / "c_host.c"
HEADERS = Path(fmpy.__file__).parent / "c-code"
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")


def load() -> str:
    return "load average {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def fmi3_loop(fmu: str, start: dict, interval: float, stop: float = STOP) -> tuple[float, float]:
    """(wall, CPU) of the same loop through FMU3Slave: doStep + getFloat64 per step."""
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(fmu)
    unzipped = fmpy.extract(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="quad_native", instanceName="bench")
    slave.instantiate()
    slave.enterInitializationMode(startTime=0.0)
    slave.setFloat64([vr[k] for k in start], list(start.values()))
    slave.exitInitializationMode()
    refs = [vr[n] for n in RECORD]
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(int(round(stop / interval))):
        slave.doStep(i * interval, (i + 1) * interval - i * interval)
        slave.getFloat64(refs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return wall, cpu


def host_command(fmu: str, folder: Path, steps: int) -> list[str]:
    unzipped = folder / f"{Path(fmu).stem}_unzipped"
    if not unzipped.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unzipped)
    md = fmpy.read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(unzipped), md.guid, md.coSimulation.modelIdentifier, str(vr["phi0"]), str(vr["z"]), str(vr["phi"]),
            str(steps)]


def timed_host(command: list[str], env: dict, repeats: int = 3) -> tuple[float, float, float]:
    """(best loop wall, best loop CPU, whole process wall) of the C host's runs."""
    best_wall = best_cpu = best_process = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run(command, capture_output=True, text=True, env=env, timeout=600, check=True)
        best_process = min(best_process, time.perf_counter() - t0)
        words = next(s for s in out.stdout.splitlines() if s.startswith("wall=")).split()
        best_wall, best_cpu = min(best_wall, float(words[0][5:])), min(best_cpu, float(words[2][4:]))
    return best_wall, best_cpu, best_process


def libpython() -> str | None:
    name, folder = sysconfig.get_config_var("LDLIBRARY") or "", sysconfig.get_config_var("LIBDIR") or ""
    path = Path(folder) / name
    return str(path) if ".so" in name and path.exists() else None


def wine() -> str | None:
    return shutil.which("wine") or shutil.which("wine64") or next(
        (p for p in ("/usr/lib/wine/wine64", "/usr/lib/wine/wine") if os.access(p, os.X_OK)), None)


def main() -> int:
    print(f"start: {load()}")
    with tempfile.TemporaryDirectory(prefix="quadfmu_bench_native_") as tmp:
        tmp = Path(tmp)
        quad = str(build_quad(tmp / "quad.fmu"))
        platforms = "all" if zig_available() and "--host-only" not in sys.argv[1:] else "host"
        native = str(build_native(tmp / "quad_native.fmu", 2, platforms, announce=print))
        native3 = str(build_native(tmp / "quad_native_fmi3.fmu", 3, "host"))
        steps = int(round(STOP / INTERVAL))
        print(f"1. fmpy, {STOP:g} s at {INTERVAL * 1e3:g} ms steps (doStep + 6 outputs read), best of 3 "
              f"(wall [CPU]); {load()}")
        figures = {}
        for name, run in (("quad.fmu (FMI 2.0)", lambda: step_loop(quad, PAPER, INTERVAL)[:2]),
                          ("quad_native.fmu (FMI 2.0)", lambda: step_loop(native, PAPER, INTERVAL)[:2]),
                          ("quad_native_fmi3.fmu (FMI 3.0)", lambda: fmi3_loop(native3, PAPER, INTERVAL))):
            runs = [run() for _ in range(3)]
            wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
            figures[name] = wall
            print(f"   {name:32s} {wall * 1e3:8.1f} ms = {STOP / wall:7.0f}x real time [{STOP / cpu:.0f}x]")
        base = figures["quad.fmu (FMI 2.0)"]
        print(f"   ratios to quad.fmu: native FMI 2.0 {base / figures['quad_native.fmu (FMI 2.0)']:.0f}x, "
              f"native FMI 3.0 {base / figures['quad_native_fmi3.fmu (FMI 3.0)']:.0f}x")

        print(f"2. the C host (docs/c_host/), {steps} steps of {INTERVAL * 1e3:g} ms; the loop's wall [CPU] time, "
              f"best of 3; {load()}")
        if shutil.which("gcc") is None:
            print("   no gcc: skipped")
            return 0
        exe = tmp / "c_host"
        subprocess.run(["gcc", "-O2", "-o", str(exe), str(C_HOST), "-ldl", "-I", str(HEADERS)], check=True)
        native_x86 = timed_host([str(exe), *host_command(native, tmp, steps)], {"PATH": "/usr/bin:/bin"})
        rows = [("quad_native.fmu, linux64 (x86-64)", native_x86)]
        lib = libpython()
        if lib:
            try:
                rows.append(("quad.fmu, linux64 (libpython preloaded)",
                             timed_host([str(exe), *host_command(quad, tmp, steps)],
                                        {"PATH": "/usr/bin:/bin", "LD_PRELOAD": lib})))
            except subprocess.CalledProcessError as failed:  # printed, not fatal: the native rows still count
                print(f"   quad.fmu in the C host failed (exit {failed.returncode}): "
                      f"{(failed.stderr or '').strip().splitlines()[-1:] or ['no message']}")
        if platforms == "all" and (program := wine()):
            exe_win = tmp / "c_host.exe"
            # in tmp: zig names its own sources relative to a working directory that holds them (a
            # checkout with its venv), and keys its C libraries by that name: MinGW would build again
            subprocess.run([*zig_cc("x86_64-windows-gnu"), "-O2", "-s", "-I", str(HEADERS), "-o", str(exe_win),
                            str(C_HOST)], check=True, capture_output=True, cwd=tmp)
            env = {"PATH": os.environ.get("PATH", ""), "HOME": str(tmp), "WINEPREFIX": str(tmp / "wine"),
                   "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
            rows.append(("quad_native.fmu, win64 under Wine (smoke)",
                         timed_host([program, str(exe_win), *host_command(native, tmp, steps)], env)))
        if platforms == "all" and shutil.which("qemu-aarch64") and AARCH64_SYSROOT.is_dir():
            exe_arm = tmp / "c_host_aarch64"
            subprocess.run([*zig_cc("aarch64-linux-gnu.2.17"), "-O2", "-s", "-I", str(HEADERS), "-o", str(exe_arm),
                            str(C_HOST), "-ldl"], check=True, capture_output=True, cwd=tmp)
            rows.append(("quad_native.fmu, aarch64 under qemu (smoke)",
                         timed_host(["qemu-aarch64", "-L", str(AARCH64_SYSROOT), str(exe_arm),
                                     *host_command(native, tmp, steps)], {"PATH": "/usr/bin:/bin"})))
        simulated = steps * INTERVAL
        for name, (wall, cpu, process) in rows:
            # Under Wine the host's clock() reads 0: no CPU figure rather than a meaningless one.
            cpu_text = f"{simulated / cpu:.0f}x" if cpu > 0.05 * wall else "CPU time not measured"
            print(f"   {name:44s} {wall * 1e3:8.1f} ms = {simulated / wall:8.0f}x real time "
                  f"[{cpu_text}]; whole process {process:.2f} s; "
                  f"{native_x86[0] / wall:.3g} of x86-64 native's speed")
    print(f"end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
