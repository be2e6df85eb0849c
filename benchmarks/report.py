"""Run the benchmark scripts and write their output, as printed, into benchmarks/results.md.

    python benchmarks/report.py [core fmu sweep bridge native]     (default: all five; several minutes)

The documentation's benchmarks page includes that file: its figures come from these scripts'
own output in one run each, never typed by hand. The machine and the date head the file.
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
SCRIPTS = ("core", "fmu", "sweep", "bridge", "native")
RESULTS = HERE / "results.md"


def run(name: str) -> tuple[str, str, float, float]:
    """(output, start time, wall seconds, load average at the start) of one benchmark script."""
    load = os.getloadavg()[0]  # other work on the machine moves every figure: say how much there was
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    started = time.perf_counter()
    out = subprocess.run([sys.executable, str(HERE / f"{name}.py")], capture_output=True, text=True, timeout=1800,
                         cwd=HERE.parent)
    if out.returncode != 0:
        raise SystemExit(f"benchmarks/{name}.py failed:\n{out.stderr[-3000:]}")
    return out.stdout.rstrip(), stamp, time.perf_counter() - started, load


def main(names: list[str]) -> int:
    unknown = sorted(set(names) - set(SCRIPTS))
    if unknown:
        print(f"unknown benchmark(s) {unknown}; known: {', '.join(SCRIPTS)}", file=sys.stderr)
        return 2
    old = RESULTS.read_text().split("\n## ")[1:] if RESULTS.exists() else []
    sections = {s.split("\n", 1)[0].split()[0]: "## " + s.rstrip() for s in old}
    for name in names or SCRIPTS:
        print(f"running benchmarks/{name}.py ...", file=sys.stderr)
        output, stamp, wall, load = run(name)
        sections[name] = (f"## {name}\n\n`python benchmarks/{name}.py`, started {stamp}, {wall:.0f} s, on "
                          f"{platform.machine()} with {os.cpu_count()} cores (load average {load:.1f} at the start), "
                          f"Python {platform.python_version()}:\n\n"
                          f"```text\n{output}\n```")
    body = "\n\n".join(sections[n] for n in SCRIPTS if n in sections)
    RESULTS.write_text("<!-- written by benchmarks/report.py: do not edit by hand -->\n\n" + body + "\n")
    print(f"wrote {RESULTS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
