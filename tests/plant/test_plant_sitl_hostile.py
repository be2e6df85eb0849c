"""A real PX4 flies on the plant while a client holds the simulator port with half a MAVLink
frame and 200 more connections stay open (tests/plant/sitl_hostile.py, in its own namespace)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_plant_sitl import SITL, needs_sitl

pytestmark = [needs_sitl, pytest.mark.slow, pytest.mark.sitl]
HERE = Path(__file__).resolve().parent


def test_px4_connects_boots_and_takes_off_past_a_half_frame_holding_the_port(quad_fmu):
    env = dict(os.environ, QUADFMU_NETNS="1", QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(HERE.parents[1]), str(HERE), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(["unshare", "-n", "-m", sys.executable, str(HERE / "sitl_hostile.py"), "--fmu",
                           str(quad_fmu)], capture_output=True, text=True, timeout=240, env=env,
                          cwd=str(HERE.parents[1]))
    lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    r = json.loads(lines[-1][len("RESULT "):])
    assert r["ok"], f"{r.get('error')}\n{r.get('trace')}\n{r.get('logs', '')[-3000:]}"
    v = r["stats"]["vehicles"][0]
    assert v["connections"] == 1 and v["restarts"] == 0 and v["step_failures"] == 0, v
    assert r["refused"] >= 201  # the holder and the silent crowd were closed
