"""FMI 2.0 call-sequence and state rules, and the limits on work and on parameters, the same cases
on quad.fmu and quad_native.fmu (`any_quad`): each refused with a logged reason, in the same words.

quad_native.fmu answers a refused call with fmi2Error. pythonfmu 0.7.0 lets quad.fmu return only
fmi2OK, fmi2Discard (doStep) or fmi2Fatal (any exception; see quadfmu/fmu/adapter.py), so there a
refused doStep answers fmi2Discard and a refused setter or setup fmi2OK with an fmi2Error message
logged; either way the request has no effect (`Quad.refused`). Never fmi2Fatal.
"""

from __future__ import annotations

import ctypes
import json
import math

import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_DISCARD, FMI_ERROR, MESSAGES, Quad

from quadfmu.core import cosim
from quadfmu.core.params import PLAUSIBLE_MAX
from quadfmu.core.vehicle import MAX_SUBSTEPS

DT = 0.01


def refused_step(quad: Quad, t: float, dt: float, reason: str, status: int | None = None) -> str:
    """doStep(t, dt) is refused with `status` (default: the FMU's refusal) and `reason` logged."""
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:
        quad.slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
    assert failure.value.status == (quad.refused if status is None else status)
    errors = quad.errors_since(mark)
    assert errors and reason in errors[-1], errors
    return errors[-1]


def test_do_step_after_terminate_is_refused_and_reset_revives(any_quad):
    any_quad.start()
    any_quad.run(0.1, DT)
    any_quad.slave.terminate()
    refused_step(any_quad, any_quad.t, DT, cosim.TERMINATED)
    any_quad.reset()
    any_quad.start()
    any_quad.run(0.05, DT)  # usable again


def test_do_step_before_initialisation_is_refused(any_quad):
    any_quad.slave.setupExperiment(startTime=0.0)
    refused_step(any_quad, 0.0, DT, cosim.NOT_INITIALISED)


@pytest.mark.parametrize("t", [0.5, 7.0, 0.05, -3.0, math.nan, math.inf])
def test_communication_point_must_continue(any_quad, t):
    any_quad.start()
    any_quad.run(0.1, DT)
    z = any_quad.get("z", "vz", "theta")
    reason = refused_step(any_quad, t, DT, cosim.NOT_CONTINUING.format(last=0.1))
    assert reason == cosim.STEP_REFUSED.format(t=t, dt=DT, why=cosim.NOT_CONTINUING.format(last=0.1))
    assert any_quad.get("z", "vz", "theta") == z
    any_quad.run(0.2, DT)  # the right point still works
    assert any_quad.t == pytest.approx(0.2)


def test_stop_time_before_start_time_is_refused(any_quad):
    mark = len(MESSAGES)
    try:
        any_quad.slave.setupExperiment(startTime=1.0, stopTime=0.5)
    except FMICallException as error:
        assert any_quad.native and error.status == any_quad.refused
    why = cosim.STOP_BEFORE_START.format(stop=0.5, start=1.0)
    assert any(why in e for e in any_quad.errors_since(mark)), any_quad.errors_since(mark)
    any_quad.slave.enterInitializationMode()
    any_quad.slave.exitInitializationMode()
    refused_step(any_quad, 0.0, DT, why)


def test_stepping_past_the_stop_time_is_refused(any_quad):
    any_quad.slave.setupExperiment(startTime=0.0, stopTime=0.05)
    any_quad.slave.enterInitializationMode()
    any_quad.slave.exitInitializationMode()
    for n in range(5):
        any_quad.slave.doStep(currentCommunicationPoint=n * DT, communicationStepSize=DT)
    refused_step(any_quad, 0.05, DT, cosim.AFTER_STOP.format(stop=0.05))


@pytest.mark.parametrize("name, value", [("h", 0.01), ("integrator", 1), ("formulation", 2),
                                         ("ground_contact", True), ("theta0", 0.3)])
def test_fixed_parameter_after_initialisation_is_refused_at_the_setter(any_quad, name, value):
    any_quad.start()
    any_quad.run(0.1, DT)
    old = any_quad.get(name)
    mark = len(MESSAGES)
    try:
        any_quad.set(**{name: value})  # quad.fmu: fmi2OK is all pythonfmu allows; the refusal is logged
    except FMICallException as error:
        assert any_quad.native and error.status == any_quad.refused
    errors = any_quad.errors_since(mark)
    assert errors and name in errors[-1] and "fixed after initialisation" in errors[-1], errors
    assert any_quad.get(name) == old  # reads back the value it runs with
    any_quad.run(0.2, DT)  # the next steps are not discarded


def test_outputs_cannot_be_set(any_quad):
    any_quad.start()
    mark = len(MESSAGES)
    try:
        any_quad.set(z=5.0)
    except FMICallException as error:
        assert any_quad.native and error.status == any_quad.refused
    assert any("cannot be set" in e for e in any_quad.errors_since(mark))
    assert any_quad.get("z") == [0.0]


# --- bounded work: one doStep never does more than MAX_SUBSTEPS internal steps -----------------
@pytest.mark.parametrize("start, dt", [({"h": 1e-12}, DT), ({"h": 5e-324}, DT), ({}, 1e5), ({"h": 1e-6}, 1.5),
                                       ({"integrator": 4, "mode": 0, "h": 1e-12}, DT)])
def test_too_much_work_in_one_step_is_refused_at_once(any_quad, start, dt):
    """h = 1e-12 made one doStep of 0.01 s take 1e10 internal steps (it never returned in C)."""
    any_quad.start(**start)
    h = start.get("h", 1e-3)
    reason = refused_step(any_quad, 0.0, dt, f"needs more than {MAX_SUBSTEPS} internal steps of h = {h:g} s",
                          status=FMI_DISCARD)
    assert f"step size={dt!r}" in reason
    assert math.isfinite(any_quad.get("z")[0])
    any_quad.reset()
    any_quad.start()
    any_quad.run(0.05, DT)


# --- parameters no quadcopter has -----------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(PLAUSIBLE_MAX))
def test_implausible_parameters_are_refused_in_the_same_words(any_quad, name):
    """m = 1e308 dropped the vehicle and rotor_radius = 1e308 made a hover climb, in silence."""
    high, unit = PLAUSIBLE_MAX[name]
    mark = len(MESSAGES)
    start = {name: 1e308, "ground_contact": True}
    if any_quad.native:
        with pytest.raises(FMICallException) as failure:
            any_quad.start(**start)
        assert failure.value.status == any_quad.refused
    else:
        any_quad.start(**start)
    expected = f"invalid model setup: parameter {name}=1e+308: must be <= {high:g} {unit}"
    assert any_quad.errors_since(mark)[0] == expected
    with pytest.raises(FMICallException) as failure:
        any_quad.step(DT)
    assert failure.value.status == any_quad.refused
    any_quad.reset()
    mark = len(MESSAGES)
    any_quad.start(**{name: high, "ground_contact": True})  # the bound itself is accepted
    assert not any_quad.errors_since(mark)


# --- FMU states ---------------------------------------------------------------------------------
def _deserialize(quad: Quad, data: bytes):
    state = ctypes.c_void_p()
    buffer = (ctypes.c_char * len(data)).from_buffer_copy(data)
    status = quad.slave.fmi2DeSerializeFMUstate(quad.slave.component, buffer, len(data), ctypes.byref(state))
    return status, state


@pytest.mark.parametrize("garbage", [b"\x00\xff garbage", b"[1, 2, 3]", b'{"values": 3}', b"",
                                     b'{"format": 2, "values": {}, "phase": "stepping"}', bytes(range(256)) * 64])
def test_deserialising_garbage_is_an_error_and_the_state_is_kept(any_quad, garbage):
    any_quad.start()
    any_quad.run(0.1, DT)
    before = any_quad.get("z", "vz", "phi")
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:  # fmpy raises on any non-OK status
        _deserialize(any_quad, garbage)
    assert failure.value.status == FMI_ERROR
    errors = any_quad.errors_since(mark)
    assert errors and errors[-1].startswith("fmi2DeSerializeFMUstate refused: "), errors
    assert any_quad.get("z", "vz", "phi") == before
    any_quad.run(0.2, DT)


def test_malformed_state_inside_is_refused_whole(quad):
    """quad.fmu's JSON state, well-formed but broken inside restoring: nothing of it is kept.
    (quad_native.fmu's binary state: tests/native/test_native_state.py corrupts it at random.)"""
    quad.start()
    quad.run(0.1, DT)
    good = quad.slave.serializeFMUstate(quad.slave.getFMUstate())
    state = json.loads(bytes(good).decode())
    state["model"]["vehicle"]["state"] = "not a list"
    state["values"]["kp"] = 99.0
    before = quad.get("z", "kp")
    status, restored = _deserialize(quad, json.dumps(state).encode())
    mark = len(MESSAGES)
    quad.slave.setFMUstate(restored)
    assert any("malformed" in e for e in quad.errors_since(mark))
    assert quad.get("z", "kp") == before
    quad.run(0.2, DT)
    status, restored = _deserialize(quad, bytes(good))  # a good state still restores
    quad.slave.setFMUstate(restored)
    assert quad.get("z")[0] == pytest.approx(before[0])
