"""quad_native.fmu's own statuses (docs/native.md): a call that cannot be honoured (unknown or
mistyped reference, setting an output or a fixed parameter in step mode) is fmi2Error; a rejected
parameter change is fmi2Discard and keeps the old value; a wrong GUID is refused.

The bad values both FMUs refuse alike are tests/fmu/test_fmu_errors.py's, run on both.
"""

from __future__ import annotations

import fmpy
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmuhost import FMI_DISCARD, FMI_ERROR, MESSAGES, core_run, max_deviation


def reasons(quad, mark: int) -> list[str]:
    found = [m for m in MESSAGES[mark:] if m.instance == quad.name and m.category == "logStatusError"]
    assert all(m.status == FMI_ERROR for m in found)
    return [m.text for m in found]


def test_calls_that_cannot_be_honoured_are_errors(native):
    native.start(mode=1)
    vr = {n: v.valueReference for n, v in native.vars.items()}
    bad = [
        (lambda: native.slave.setReal([vr["x"]], [1.0]), "x is an output"),
        (lambda: native.slave.setInteger([vr["integrator"]], [1]), "parameter integrator is fixed"),
        (lambda: native.slave.setReal([vr["h"]], [0.01]), "parameter h is fixed"),
        (lambda: native.slave.setReal([vr["mode"]], [1.0]), "is of type Integer"),
        (lambda: native.slave.getReal([100000]), "unknown value reference 100000"),
        (lambda: native.slave.getBoolean([vr["z"]]), "is of type Real"),
    ]
    for call, text in bad:
        mark = len(MESSAGES)
        with pytest.raises(FMICallException) as failure:
            call()
        assert failure.value.status == FMI_ERROR
        assert any(text in r for r in reasons(native, mark)), (text, reasons(native, mark))
    assert native.get("h", "integrator") == [0.001, 3]
    native.step(0.01)  # the instance carries on

def test_rejected_parameter_change_is_a_discard_and_keeps_the_old_value(native, quad_fmu):
    start = {"phi0": 0.3}
    native.start(**start)
    native.run(0.2, 0.01)
    native.set(m=-1.0)
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:
        native.step(0.01)
    assert failure.value.status == FMI_DISCARD
    assert "rejected parameter change: parameter m=-1.0: must be > 0" in reasons(native, mark)[-1]
    assert native.get("m") == [0.468]
    # a good tunable change then applies, as quad.fmu applies it (the core with set_params)
    native.set(kp=12.0)
    run = native.run(0.6, 0.01)
    reference = core_run(start, 0.6, 0.01, ["phi", "x", "z"], schedule=[(0.2, {"kp": 12.0})])
    assert max_deviation(run, reference, ["phi", "x", "z"], slice(None), slice(20, None)) == 0.0

def test_wrong_guid_or_interface_is_refused(native_fmu, native_dir):
    md = fmpy.read_model_description(str(native_fmu))
    slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=native_dir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong_guid")
    with pytest.raises(Exception, match="[Ii]nstantiat"):
        slave.instantiate()

