"""A serialized state is untrusted input: 200 random corruptions of a real state (and two of known
fields, h = 1e-12 and a step count of 1e8), each offered to the FMU in a fresh process. None may
crash or hang the host; each is refused by fmi2DeSerializeFMUstate with fmi2Error and a reason, or
gives a state that then steps (or refuses the step with a reason). quad_native.fmu's state is a
binary copy of its data, checked field by field; quad.fmu's is JSON."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).with_name("state_corruption.py")
CASES = 200


@pytest.mark.slow
def test_corrupted_states_never_crash_or_hang_the_host(any_fmu, tmp_path):
    try:
        done = subprocess.run([sys.executable, str(SCRIPT), str(any_fmu), str(CASES), "20261221"], capture_output=True,
                              text=True, timeout=300, cwd=tmp_path)
    except subprocess.TimeoutExpired as hung:
        last = (hung.stdout or b"").decode(errors="replace").splitlines()[-1:]
        pytest.fail(f"hung at case {last}")
    lines = done.stdout.splitlines()
    assert done.returncode == 0, f"exit {done.returncode} at case {lines[-1:]}\n{done.stderr[-2000:]}"
    assert lines[-1].startswith("done"), lines[-3:]
    outcomes = [line.split(": ", 1)[1].split(" | ")[0] for line in lines[:-1]]
    assert len(outcomes) == CASES + 2
    assert set(outcomes) <= {"deserialize 3", "stepped", "step 2", "step 3"}, set(outcomes)
    if "quad_native" in any_fmu.name:
        assert outcomes[:2] == ["deserialize 3", "deserialize 3"], lines[:2]  # h and the step count are checked
        assert outcomes.count("deserialize 3") > 10
