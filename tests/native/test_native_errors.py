"""quad_native.fmu's statuses (docs/native.md): an invalid setup is fmi2Error at
fmi2ExitInitializationMode (and at every doStep after); a step that cannot be taken (bad input,
Euler singularity, divergence, rejected parameter change) is fmi2Discard with the state as
before; a call that cannot be honoured (unknown or mistyped reference, setting an output or a
fixed parameter in step mode) is fmi2Error. Every one logs its reason; fmi2Reset recovers.

The cases are quad.fmu's (tests/fmu/test_fmu_errors.py), so both FMUs face the same list.
"""

from __future__ import annotations

import math
from dataclasses import fields

import fmpy
import pytest
from borrowed import borrow
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmuhost import FMI_DISCARD, FMI_ERROR, MESSAGES, core_run, core_vehicle, max_deviation

from quadfmu.core import QuadError
from quadfmu.core.sensors import SensorConfig

SENSOR_NAMES = {f.name for f in fields(SensorConfig)}

errors = borrow("test_fmu_errors")
CASES = errors.CASES

def is_setup_error(start: dict) -> bool:
    """Whether the core refuses to build this vehicle at all (as opposed to failing a step)."""
    return core_refusal(start) is not None

def reasons(quad, mark: int) -> list[str]:
    found = [m for m in MESSAGES[mark:] if m.instance == quad.name and m.category == "logStatusError"]
    assert all(m.status == FMI_ERROR for m in found)
    return [m.text for m in found]

def check_reason(name: str, reason: str) -> None:
    _, _, _, needed, any_of = CASES[name]
    low = reason.lower()
    for part in needed:
        assert part.lower() in low, f"{name}: {part!r} not in {reason!r}"
    assert not any_of or any(p.lower() in low for p in any_of), f"{name}: none of {any_of} in {reason!r}"

@pytest.mark.parametrize("name", list(CASES))
def test_bad_value_gives_the_documented_status_with_reason_then_reset_works(native, name):
    start, dt, steps, _, _ = CASES[name]
    native.reset()
    mark = len(MESSAGES)
    if is_setup_error(start):
        with pytest.raises(FMICallException) as failure:
            native.start(**start)
        assert failure.value.status == FMI_ERROR
        assert "invalid model setup" in reasons(native, mark)[-1]
        with pytest.raises(FMICallException) as again:
            native.step(dt)
        assert again.value.status == FMI_ERROR
        assert native.get("x") != native.get("x")  # no model: outputs read NaN
    else:
        native.start(**start)
        for _ in range(steps - 1):
            native.step(dt)
        t_before, x_before = native.t, native.get("x", "phi", "omega1_out")
        with pytest.raises(FMICallException) as failure:
            native.step(dt)
        assert failure.value.status == FMI_DISCARD
        assert native.get("x", "phi", "omega1_out") == x_before  # the state is as before the call
        native.t = t_before
    reason = reasons(native, mark)[-1 if not is_setup_error(start) else 0]
    print(f"{name}: {reason[:160]}")
    check_reason(name, reason)
    assert errors.normal_run_after(native) == 0.0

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


def _bad_setups():
    """One bad value at a time for every parameter and initial value the core validates."""

    from quadfmu.core import Params

    cases = []
    for f in fields(Params):
        if f.type in ("float", float):
            cases += [{f.name: v} for v in (0.0, -1.0, math.nan, math.inf, 2.0)]
    cases += [{"formulation": 0}, {"formulation": 3}, {"integrator": 0}, {"integrator": 5}, {"Ixx": 0.02},
              {"Iyy": 0.02}, {"max_tilt": 1.6}, {"rtol": 1.0}, {"theta0": -math.pi / 2}, {"dpsi0": math.inf},
              {"control_start_time": math.nan}]
    # plant mode and air rules, and the sensors' configuration (SensorConfig, checked first)
    cases += [{"frame": 0}, {"frame": 3}, {"spin_direction": 0}, {"spin_direction": 2}, {"turbulence_seed": -1},
              {"motor_min": 0.99, "motor_max": 0.5}, {"motor_max": 1.5}, {"motor_expo": 1.5}, {"rotor_radius": 0.1},
              {"home_lat": 95.0}, {"home_lon": -200.0}, {"home_alt": 1e300}, {"home_alt": -1e4}, {"gps_rate": 0.0},
              {"gps_rate": 0.0, "m": 0.0}]
    for f in fields(SensorConfig):
        if f.type in ("float", float):
            cases += [{f.name: v} for v in (math.nan, -1.0)]
    return cases


def core_refusal(start: dict) -> str | None:
    """The core's reason for refusing this setup, as quad.fmu builds it (SensorConfig first), or None."""
    try:
        SensorConfig(**{k: v for k, v in start.items() if k in SENSOR_NAMES})
        core_vehicle(start)
    except QuadError as error:
        return str(error)
    return None


def test_every_setup_the_core_refuses_the_native_fmu_refuses_in_the_same_words(native):
    """The hand-written validation in vehicle.c against the core's, value by value: after a
    merge that adds a parameter rule to the core, this names the case the C lacks."""
    refused = 0
    for start in _bad_setups():
        expected = core_refusal(start)
        native.reset()
        mark = len(MESSAGES)
        if expected is None:
            native.start(**start)
            continue
        with pytest.raises(FMICallException):
            native.start(**start)
        assert reasons(native, mark)[-1] == f"invalid model setup: {expected}", start
        refused += 1
    assert refused > 60
