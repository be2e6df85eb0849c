"""Real PX4 and ArduCopter SITL flights on quad.fmu, each in its own network and mount namespace."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SITL = Path(os.environ.get("QUADFMU_SITL", REPO.parent / "shared" / "sitl"))


@pytest.fixture
def fly(quad_fmu):
    """fly(scenario, *options, timeout=...) -> the flight's result dict (see sitl_flight.py)."""

    def run(scenario: str, *options: str, timeout: float = 240.0) -> dict:
        env = dict(os.environ, QUADFMU_NETNS="1", QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1",
                   PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
        cmd = ["unshare", "-n", "-m", sys.executable, str(HERE / "sitl_flight.py"), scenario, "--fmu", str(quad_fmu),
               *options]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=str(REPO))
        lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
        assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
        result = json.loads(lines[-1][len("RESULT "):])
        assert result["ok"], (f"{result.get('error')}\nevents: {result.get('events')}\ntexts: {result.get('texts')}\n"
                              f"acks: {result.get('acks')}\n{result.get('trace')}\n{result.get('logs', '')[-4000:]}\n"
                              f"{proc.stderr[-3000:]}")
        return result

    return run
