"""`mavbridge --autopilot ... --launch ...`: the command line starts the autopilots and flies them."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from sitl_flight import private_tmp_script, visible_paths
from test_plant_sitl import SITL, needs_sitl

pytestmark = [needs_sitl, pytest.mark.slow, pytest.mark.sitl]
REPO = Path(__file__).resolve().parents[2]


def _in_namespace(script: str, timeout: float) -> subprocess.CompletedProcess:
    """Run a shell script with its own loopback and /tmp (the autopilots' ports and lock files)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(["unshare", "-n", "-m", "bash", "-c", "set -e; ip link set lo up; " + script],
                          capture_output=True, text=True, timeout=timeout, env=env, cwd=str(REPO))


def _mavbridge(fmu: Path, *args: str) -> str:
    # A /tmp of the namespace's own, the checkout and environment still visible; the FMU, perhaps
    # in the caller's /tmp, is held open across the mount and copied into the new one.
    return (f"exec 3<{shlex.quote(str(fmu))}; {private_tmp_script(visible_paths())}; cat <&3 > /tmp/quad.fmu; "
            f"{shlex.quote(sys.executable)} -m mavbridge --fmu /tmp/quad.fmu --stats-json /tmp/stats.json "
            + " ".join(shlex.quote(a) for a in args) + "; cat /tmp/stats.json")


def _stats(proc: subprocess.CompletedProcess) -> dict:
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout[proc.stdout.index("{"):])


def test_two_arducopters_launched_by_mavbridge_each_fly_their_own_fmu(quad_fmu):
    proc = _in_namespace(_mavbridge(quad_fmu, "--autopilot", "ardupilot", "--launch", str(SITL / "ardupilot" /
                                    "arducopter"), "--instances", "2", "--speed", "0", "--duration", "2"), 180)
    stats = _stats(proc)
    assert [v["instance"] for v in stats["vehicles"]] == [0, 1] and stats["processes"] == 2  # one loop, one core each
    assert all(v["sim_time"] >= 2.0 - 1e-6 and v["step_failures"] == 0 for v in stats["vehicles"])
    assert "instance 1: ardupilot plant for vehicle 'paper' (plus frame), 1200 Hz physics" in proc.stderr


def test_px4_launched_by_mavbridge_runs_in_lockstep_with_the_iris(quad_fmu):
    proc = _in_namespace(_mavbridge(quad_fmu, "--autopilot", "px4", "--launch", str(SITL / "px4"), "--speed", "0",
                                    "--duration", "10"), 180)
    stats = _stats(proc)
    v = stats["vehicles"][0]
    assert v["vehicle"] == "iris" and v["frame"] == 2
    assert v["answers"] > 2000 and v["connections"] == 1  # PX4 answered in lockstep for most of the 2,500 steps
    assert "PX4 connected on TCP port 4560" in proc.stderr
