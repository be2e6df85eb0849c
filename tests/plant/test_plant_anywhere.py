"""A real-autopilot flight from a checkout and a virtual environment under /tmp, and no folder left behind.

The flights replace /tmp in their mount namespace (PX4's lock and socket files go there); what
they run from must stay visible even when it lives in the /tmp they replace.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from test_plant_sitl import SITL, needs_sitl

pytestmark = [needs_sitl, pytest.mark.slow, pytest.mark.sitl]
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def checkout_under_tmp():
    """A copy of this checkout and a virtual environment (seeing this one's packages), both under /tmp."""
    base = Path(tempfile.mkdtemp(prefix="quadfmu_clone_", dir="/tmp"))
    try:
        checkout = base / "quadfmu"
        shutil.copytree(REPO, checkout, ignore=shutil.ignore_patterns(".venv", ".git", "__pycache__", "*.egg-info",
                                                                      "site", ".bench"))
        venv = base / "venv"
        subprocess.run([sys._base_executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
        (packages,) = (venv / "lib").glob("python*/site-packages")
        (packages / "outer_environment.pth").write_text("\n".join(site.getsitepackages()) + "\n")
        yield checkout, venv / "bin" / "python"
    finally:
        shutil.rmtree(base, ignore_errors=True)


def test_a_flight_runs_from_a_checkout_and_venv_under_tmp_and_leaves_no_folder(quad_fmu, checkout_under_tmp):
    checkout, python = checkout_under_tmp
    scratch = Path(tempfile.mkdtemp(prefix="quadfmu_tmpdir_", dir="/var/tmp"))  # outside the namespace's /tmp
    try:
        env = dict(os.environ, QUADFMU_NETNS="1", QUADFMU_SITL=str(SITL), PYTHONUNBUFFERED="1",
                   PYTHONPATH=str(checkout), TMPDIR=str(scratch))
        cmd = ["unshare", "-n", "-m", str(python), str(checkout / "tests" / "plant" / "sitl_flight.py"),
               "hover-process", "--autopilot", "px4", "--hover", "5", "--fmu", str(quad_fmu)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=str(checkout))
        lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
        assert lines, f"no result (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        result = json.loads(lines[-1][len("RESULT "):])
        assert result["ok"], f"{result.get('error')}\n{result.get('logs', '')[-3000:]}\n{proc.stderr[-3000:]}"
        assert result["sim"] >= 5.0
        assert list(scratch.iterdir()) == []  # the autopilot's working folder went with the flight
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
