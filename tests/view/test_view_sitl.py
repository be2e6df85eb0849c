"""The view of a real PX4 SITL flight: `mavbridge --autopilot px4 --launch ... --view` in headless Chromium."""

from __future__ import annotations

import base64
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from browser import changed_share

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SITL = Path(os.environ.get("QUADFMU_SITL", REPO.parent / "shared" / "sitl"))
NEAR = 30  # px


@pytest.mark.slow
@pytest.mark.sitl
def test_a_px4_flight_is_seen_taking_off_in_the_browser(browser_here, quad_fmu):
    if not (SITL / "px4" / "bin" / "px4").is_file():
        if os.environ.get("QUADFMU_REQUIRE_SITL") == "1":
            pytest.fail(f"QUADFMU_REQUIRE_SITL=1 but there is no PX4 SITL in {SITL}")
        pytest.skip(f"no PX4 SITL in {SITL}")
    env = dict(os.environ, QUADFMU_NETNS="1", QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(["unshare", "-n", "-m", sys.executable, str(HERE / "sitl_view.py"), "--fmu", str(quad_fmu)],
                          capture_output=True, text=True, timeout=300, env=env, cwd=str(REPO))
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads(lines[-1][len("RESULT "):])
    assert result["ok"], f"{result.get('error')}\n{result.get('trace')}\n{result.get('log')}"
    ground, air = result["ground"], result["air"]
    for seen in (ground, air):
        pixels = seen["pixels"]
        assert pixels["count"] > 20, f"the vehicle's body colour is not on the screen: {pixels}"
        assert min(math.hypot(pixels["x"] - d["x"], pixels["y"] - d["y"]) for d in seen["drawn"]) < NEAR, seen["drawn"]
    assert air["pixels"]["y"] < ground["pixels"]["y"] - 20, (ground["pixels"], air["pixels"])
    assert changed_share(base64.b64decode(ground["png"]), base64.b64decode(air["png"])) > 0.001
    assert ground["hud"]["mode"] == "disarmed" and air["hud"]["mode"] == "armed", (ground["hud"], air["hud"])
    assert float(air["hud"]["height"].split()[0]) > 2.0 > float(ground["hud"]["height"].split()[0])
    assert ground["hud"]["time"] != air["hud"]["time"]
    assert result["errors"] == []
    assert all(url.startswith(result["url"]) or url.startswith("data:") for url in result["requests"])
