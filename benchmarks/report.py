"""Run the benchmark scripts and write their output, as printed, into benchmarks/results.md.

    python benchmarks/report.py [NAME ...]     (default: every script of BENCHMARKS; many minutes)

That file is the one place measured figures live: the documentation's benchmarks page includes
it, and user pages point there instead of quoting figures. Each section comes from one run of
one script, never typed by hand, headed by the date, the machine and its load average at the
start. A script that cannot run here (the autopilot flights need the SITL binaries and root for
`unshare`) gets a section saying why, and the report exits 1.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# Every benchmark, one line each: benchmarks/NAME.py and what it measures. A new benchmark is one more line.
BENCHMARKS = {
    "core": "physics core: us per RK4 step, ns per vehicle-step in batches",
    "fmu": "quad.fmu through fmpy: real-time factors, FMU/core overhead, RK45",
    "sweep": "sweeps: runs/s for 1 vs 2 workers, FMU vs batch engine",
    "bridge": "mavbridge: real-time factor, step jitter, CPU share, top speed",
    "air": "the air options: cost per step of drag, wind, turbulence, ground effect",
    "autopilots": "plant mode: PX4 and ArduCopter SITL on quad.fmu, speed and the plant's CPU share",
    "view": "the 3D view: PX4 and ArduCopter SITL at speed 0 with the page open in headless Chromium vs without --view",
    "campaign": "campaigns: PX4 and ArduCopter missions per wall second, 1 vs 2 at a time, against by hand",
    "native": "quad_native vs quad.fmu in fmpy and the C host: x86-64, win64 under Wine, aarch64 under qemu",
}
RESULTS = HERE / "results.md"


def run(name: str) -> tuple[str, str, float, float, bool]:
    """(output, start time, wall seconds, load average at the start, whether it ran) of one script."""
    load = os.getloadavg()[0]  # other work on the machine moves every figure: say how much there was
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    started = time.perf_counter()
    out = subprocess.run([sys.executable, str(HERE / f"{name}.py")], capture_output=True, text=True, timeout=3600,
                         cwd=HERE.parent)
    if out.returncode != 0:
        why = (out.stderr.strip().splitlines() or [f"exit code {out.returncode}"])[-1]
        return f"not measured: benchmarks/{name}.py failed: {why}", stamp, time.perf_counter() - started, load, False
    return out.stdout.rstrip(), stamp, time.perf_counter() - started, load, True


# A page can show one section as it is here: `--8<-- "benchmarks/results.md:NAME"` (pymdownx.snippets).
def _marked(name: str, section: str) -> str:
    heading, rest = section.split("\n", 1)
    return f"{heading}\n<!-- --8<-- [start:{name}] -->\n{rest.strip()}\n<!-- --8<-- [end:{name}] -->"


def _unmarked(section: str) -> str:
    return "\n".join(line for line in section.splitlines() if not line.startswith("<!-- --8<-- ["))


def main(names: list[str]) -> int:
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        print(f"unknown benchmark(s) {unknown}; known: {', '.join(BENCHMARKS)}", file=sys.stderr)
        return 2
    old = RESULTS.read_text().split("\n## ")[1:] if RESULTS.exists() else []
    sections = {s.split("\n", 1)[0].split()[0]: "## " + _unmarked(s).rstrip() for s in old}
    status = 0
    for name in names or BENCHMARKS:
        print(f"running benchmarks/{name}.py ...", file=sys.stderr)
        output, stamp, wall, load, ran = run(name)
        status |= 0 if ran else 1
        sections[name] = (f"## {name}\n\n{BENCHMARKS[name]}. `python benchmarks/{name}.py`, started {stamp}, "
                          f"{wall:.0f} s, on {platform.machine()} with {os.cpu_count()} cores (load average "
                          f"{load:.1f} at the start), Python {platform.python_version()}:\n\n"
                          f"```text\n{output}\n```")
    body = "\n\n".join(_marked(n, sections[n]) for n in BENCHMARKS if n in sections)
    RESULTS.write_text("<!-- written by benchmarks/report.py: do not edit by hand -->\n\n" + body + "\n")
    print(f"wrote {RESULTS}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
