"""Tunable parameters changed mid-run act from the next step; rejected changes are undone."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_DISCARD, MESSAGES, core_run, max_deviation

START = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0, "phi_ref": 0.1}
STOP, DT, AT = 2.0, 0.01, 0.5
CHANGE = int(round(AT / DT))


def _reals(quad):
    return [n for n in quad.outputs if quad.vars[n].type == "Real"]


@pytest.mark.parametrize("change", [{"kp": 20.0}, {"kd": 1.0, "ki": 0.0}, {"m": 0.6}, {"l": 0.3, "Izz": 9e-3},
                                    {"control_start_time": 1.0}])
def test_tunable_change_mid_run_changes_the_trajectory_as_the_core_does(quad, change):
    quad.start(**START)
    base = quad.run(STOP, DT)
    quad.reset()
    quad.start(**START)
    changed = quad.run(STOP, DT, schedule=[(AT, change)])
    names = _reals(quad)
    head = slice(0, CHANGE + 1)
    assert max_deviation(changed, base, names, head, head) == 0.0  # identical before the change
    assert max_deviation(changed, base, names) > 1e-4  # different after it (rotor speeds at least)
    core = core_run(START, STOP, DT, names, schedule=[(AT, change)])
    assert max_deviation(changed, core, names) <= 1e-12
    for name, value in change.items():
        assert quad.get(name) == [value]


@pytest.mark.parametrize("name, value, reason", [
    ("m", -1.0, "parameter m=-1.0: must be > 0"),
    ("kp", float("nan"), "parameter kp=nan: must be a finite number"),
    ("Ixx", 0.05, "triangle inequality"),
])  # (fixed parameters are refused by the setter itself: tests/fmu/test_fmu_semantics.py)
def test_rejected_change_discards_and_keeps_the_old_value(quad, name, value, reason):
    quad.start(**START)
    base = quad.run(STOP, DT)
    old = quad.get(name)
    quad.reset()
    quad.start(**START)
    quad.run(AT, DT)
    mark = len(MESSAGES)
    quad.set(**{name: value})
    with pytest.raises(FMICallException) as failure:
        quad.step(DT)
    assert failure.value.status == FMI_DISCARD
    errors = [m.text for m in MESSAGES[mark:] if m.category == "logStatusError"]
    assert errors and "rejected parameter change" in errors[-1] and reason in errors[-1], errors
    assert quad.get(name) == old
    rest = quad.run(STOP, DT)  # goes on with the old value as if nothing had been tried
    names = _reals(quad)
    assert max_deviation(rest, base, names, slice(None), slice(CHANGE, None)) == 0.0
    assert np.all(np.isfinite(rest["phi"]))
