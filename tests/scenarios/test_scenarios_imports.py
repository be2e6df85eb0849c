"""Parsing and running a scenario needs fmpy, not the FMU builder: pythonfmu is only for building."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

PROBE = """
import json, sys
from quadfmu.scenarios import load_scenario, run_scenario
scenario = load_scenario("hover")
after_parse = sorted(m for m in sys.modules if m.split(".")[0] == "pythonfmu")
outcome = run_scenario(scenario.with_stop_time(0.5), fmu=sys.argv[1])
print(json.dumps({
    "after_parse": after_parse,
    "builder": "quadfmu.fmu.build" in sys.modules,
    "pythonfmu_files": sorted({getattr(m, "__file__", "") or "" for n, m in sys.modules.items()
                               if n.split(".")[0] == "pythonfmu"}),
    "passed": bool(outcome.result["time"][-1] == 0.5),
}))
"""


@pytest.mark.slow
def test_scenario_path_never_imports_pythonfmu_or_the_builder(quad_fmu):
    out = subprocess.run([sys.executable, "-c", PROBE, str(quad_fmu)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.splitlines()[-1])
    assert seen["after_parse"] == [] and not seen["builder"] and seen["passed"]
    # the FMU brings its own pythonfmu runtime (in its resources/); the installed one stays unused
    assert seen["pythonfmu_files"] and all("/resources/pythonfmu/" in f for f in seen["pythonfmu_files"])
