"""Every script in examples/ runs as a user would run it, and prints what it promises."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from mavbridge_gcs import free_port

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(name: str, *args: str, timeout: float = 120) -> str:
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                         timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_every_example_has_a_test():
    tested = set(re.findall(r'run\("(\w+\.py)"', Path(__file__).read_text()))
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_core_simulate_levels_the_vehicle():
    last = run("core_simulate.py").splitlines()[-1]
    phi, theta, psi = (float(v) for v in re.findall(r"(?:phi|theta|psi) = ([-+.\d]+)", last))
    assert last.startswith("t = 8.0 s") and max(abs(phi), abs(theta), abs(psi)) < 0.02


@pytest.mark.slow
def test_fmpy_loop_follows_the_changed_setpoint(quad_fmu):
    last = run("fmpy_inputs.py", str(quad_fmu)).splitlines()[-1]
    x, z = (float(v) for v in re.findall(r"[xz] = ([-+.\d]+) m", last))
    assert last.startswith("t = 6.0 s") and abs(z - 1.0) < 0.05 and 0.5 < x < 1.2


@pytest.mark.slow
def test_dask_sweep_runs_five_gains(fmu_cache, quad_fmu):
    pytest.importorskip("dask.distributed")
    out = run("dask_sweep.py", timeout=300)  # its FMU: the session's build, found in the session's cache
    assert len(re.findall(r"^kp = .*: ok,", out, re.M)) == 5 and "5 runs on 2 workers" in out


@pytest.mark.slow
def test_pymavlink_client_flies_takeoff_and_landing(fmu_cache, quad_fmu):
    out = run("pymavlink_client.py", str(free_port()), timeout=240)
    assert "vehicle 1 is up" in out and "landed" in out.splitlines()[-1]
