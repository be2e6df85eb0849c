"""FMI 2.0 call-sequence and state rules, each refused with a logged reason.

pythonfmu 0.7.0 can only return fmi2OK, fmi2Discard (doStep) or fmi2Fatal (any exception; see
quadfmu/fmu/adapter.py), and fmi2Error from fmi2DeSerializeFMUstate in the binary the builder
repairs. So a refused doStep answers fmi2Discard, refused bytes to deserialize fmi2Error, a refused
setter or state fmi2OK with an fmi2Error message logged, and the request has no effect. Never
fmi2Fatal.
"""

from __future__ import annotations

import ctypes
import math

import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_DISCARD, FMI_ERROR, MESSAGES, Quad

DT = 0.01


def errors_since(mark: int, quad: Quad) -> list[str]:
    return [m.text for m in MESSAGES[mark:] if m.instance == quad.name and m.status == FMI_ERROR
            and m.category == "logStatusError"]


def refused_step(quad: Quad, t: float, dt: float, reason: str) -> None:
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:
        quad.slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
    assert failure.value.status == FMI_DISCARD
    errors = errors_since(mark, quad)
    assert errors and reason in errors[-1], errors


def test_do_step_after_terminate_is_refused_and_reset_revives(quad):
    quad.start()
    quad.run(0.1, DT)
    quad.slave.terminate()
    refused_step(quad, quad.t, DT, "terminated")
    quad.reset()
    quad.start()
    quad.run(0.05, DT)  # usable again


def test_do_step_before_initialisation_is_refused(quad):
    quad.slave.setupExperiment(startTime=0.0)
    refused_step(quad, 0.0, DT, "not initialised")


def test_communication_point_must_continue(quad):
    quad.start()
    quad.run(0.1, DT)
    x = quad.get("z")
    refused_step(quad, 0.5, DT, "does not continue from the last one, t = 0.1")
    refused_step(quad, 0.05, DT, "does not continue")  # backwards
    assert quad.get("z") == x
    quad.run(0.2, DT)  # the right point still works
    assert quad.t == pytest.approx(0.2)


def test_stop_time_before_start_time_is_refused(quad):
    mark = len(MESSAGES)
    quad.slave.setupExperiment(startTime=1.0, stopTime=0.5)
    assert any("stop time 0.5 is before the start time 1" in e for e in errors_since(mark, quad))
    quad.slave.enterInitializationMode()
    quad.slave.exitInitializationMode()
    refused_step(quad, 1.0, DT, "stop time 0.5 is before the start time 1")


def test_stepping_past_the_stop_time_is_refused(quad):
    quad.slave.setupExperiment(startTime=0.0, stopTime=0.05)
    quad.slave.enterInitializationMode()
    quad.slave.exitInitializationMode()
    for n in range(5):
        quad.slave.doStep(currentCommunicationPoint=n * DT, communicationStepSize=DT)
    refused_step(quad, 0.05, DT, "after the stop time 0.05")


@pytest.mark.parametrize("name, value", [("h", 0.01), ("integrator", 1), ("formulation", 2),
                                         ("ground_contact", True), ("theta0", 0.3)])
def test_fixed_parameter_after_initialisation_is_refused_at_the_setter(quad, name, value):
    quad.start()
    quad.run(0.1, DT)
    old = quad.get(name)
    mark = len(MESSAGES)
    quad.set(**{name: value})  # fmi2OK is all pythonfmu allows; the refusal is logged as an error
    errors = errors_since(mark, quad)
    assert errors and f"{name} = " in errors[-1] and "fixed after initialisation" in errors[-1], errors
    assert quad.get(name) == old  # reads back the value it runs with
    quad.run(0.2, DT)  # the next steps are not discarded


def test_outputs_cannot_be_set(quad):
    quad.start()
    mark = len(MESSAGES)
    quad.set(z=5.0)
    assert any("outputs cannot be set" in e for e in errors_since(mark, quad))
    assert quad.get("z") == [0.0]


def _deserialize(quad: Quad, data: bytes):
    state = ctypes.c_void_p()
    buffer = (ctypes.c_char * len(data)).from_buffer_copy(data)
    status = quad.slave.fmi2DeSerializeFMUstate(quad.slave.component, buffer, len(data), ctypes.byref(state))
    return status, state


@pytest.mark.parametrize("garbage", [b"\x00\xff garbage", b"[1, 2, 3]", b'{"values": 3}', b"",
                                     b'{"format": 2, "values": {}, "phase": "stepping"}'])
def test_deserialising_garbage_is_an_error_and_the_state_is_kept(quad, garbage):
    quad.start()
    quad.run(0.1, DT)
    before = quad.get("z", "vz", "phi")
    mark = len(MESSAGES)
    with pytest.raises(FMICallException) as failure:  # fmpy raises on any non-OK status
        _deserialize(quad, garbage)
    assert failure.value.status == FMI_ERROR
    errors = errors_since(mark, quad)
    assert errors and "fmi2DeSerializeFMUstate refused" in errors[-1], errors
    assert quad.get("z", "vz", "phi") == before
    quad.run(0.2, DT)


def test_malformed_state_inside_is_refused_whole(quad):
    """A state that passes the shape check but breaks inside restoring: nothing of it is kept."""
    import json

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
    assert any("malformed" in e for e in errors_since(mark, quad))
    assert quad.get("z", "kp") == before
    quad.run(0.2, DT)
    status, restored = _deserialize(quad, bytes(good))  # a good state still restores
    quad.slave.setFMUstate(restored)
    assert quad.get("z")[0] == pytest.approx(before[0])


def test_too_much_work_in_one_step_is_refused(quad):
    """Class 1: h = 1e-12 would make one doStep of 0.01 s take 1e10 internal steps."""
    quad.start(h=1e-12)
    refused_step(quad, 0.0, DT, "needs more than 1000000 internal steps")
    quad.reset()
    quad.start()
    refused_step(quad, 0.0, 1e6, "needs more than 1000000 internal steps")
    assert math.isfinite(quad.get("z")[0])
