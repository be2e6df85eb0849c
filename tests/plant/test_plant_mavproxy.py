"""The MAVProxy recipes of docs/autopilots.md, typed as written into real MAVProxy, fly real PX4 and ArduCopter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from mavproxy_recipe import launch_line, recipe
from page_commands import commands, words
from sitl_flight import MAVPROXY
from test_plant_sitl import SITL, needs_sitl

pytestmark = [needs_sitl, pytest.mark.slow, pytest.mark.sitl,
              pytest.mark.skipif(not MAVPROXY.exists(), reason="no MAVProxy in this environment")]
HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


def test_the_recipes_are_what_the_page_shows():
    assert recipe("px4") == ["param set MIS_TAKEOFF_ALT 5", "arm throttle", "long DO_SET_MODE 1 4 2",
                             "long DO_SET_MODE 1 4 6"]
    assert recipe("ardupilot") == ["mode guided", "arm throttle", "takeoff 5", "mode land"]


def test_the_readme_launches_the_autopilots_as_this_page_does():
    """README.md's two launch lines are the ones the recipes fly, so that flight runs them too."""
    readme = [words(c) for c in commands(REPO / "README.md") if " --launch " in c and "--view" not in c]
    assert readme == [words(launch_line("px4")), words(launch_line("ardupilot"))]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_pages_mavproxy_recipe_takes_off_holds_and_lands(quad_fmu, autopilot):
    env = dict(os.environ, QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(["unshare", "-n", "-m", sys.executable, str(HERE / "mavproxy_recipe.py"), autopilot,
                           "--fmu", str(quad_fmu)], capture_output=True, text=True, timeout=1200, env=env,
                          cwd=str(REPO))
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    r = json.loads(lines[-1][len("RESULT "):])
    shown = "\n".join(r.get("mavproxy", []))
    assert r["ok"], f"{r.get('error')}\n{shown}\n{r.get('plant_log', '')}\n{r.get('trace', '')}"
    assert r["commands"] == recipe(autopilot)
    assert r["launch"].startswith(f"mavbridge --autopilot {autopilot} --launch {SITL}")
    assert r["target"] == 5.0 and abs(r["climbed"] - 5.0) < 1.0, shown
    assert r["final_height"] < 0.5 and not r["armed"], shown
