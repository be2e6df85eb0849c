"""quad_native.fmu rolls back bit-exactly: get/set and serialize/deserialize of the FMU state,
into the same or a fresh instance, for quad.fmu's rollback cases (PID integral, RK45's step
guess open and closed loop, quaternion position hold); and a foreign state is refused."""

from __future__ import annotations

import numpy as np
import pytest
from borrowed import borrow
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_ERROR, Quad

state_cases = borrow("test_fmu_state")
CASES, T1, T2, DT, COMM_STEP = (state_cases.CASES, state_cases.T1, state_cases.T2, state_cases.DT,
                                state_cases.COMM_STEP)


def same(a: dict, b: dict, what: str) -> None:
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), f"{what}: {name} differs"


@pytest.mark.parametrize("case", sorted(CASES))
def test_rollback_is_bit_exact(native, native_fmu, native_dir, quad_fmu, case):
    start, dt = CASES[case], COMM_STEP.get(case, DT)
    native.start(**start)
    native.run(T1, dt)
    state = native.slave.getFMUstate()
    blob = native.slave.serializeFMUstate(state)
    clock = native.t, native.n
    first = native.run(T2, dt)
    assert np.ptp(first["phi"]) + np.ptp(first["x"]) > 1e-3

    native.slave.setFMUstate(state)  # a different continuation: a rollback that restored nothing shows
    native.t, native.n = clock
    native.set(phi_ref=-0.3, omega1=0.5 * state_cases.W, x_ref=-2.0)
    other = native.run(T2, dt)
    assert not np.array_equal(other["phi"], first["phi"])

    native.slave.setFMUstate(state)  # the inputs are part of the state too
    native.t, native.n = clock
    same(native.run(T2, dt), first, "set/getFMUstate")

    restored = native.slave.deSerializeFMUstate(blob)
    native.slave.setFMUstate(restored)
    native.slave.freeFMUstate(restored)
    native.slave.freeFMUstate(state)
    native.t, native.n = clock
    same(native.run(T2, dt), first, "(de)serialized state")

    fresh = Quad(native_fmu, name="fresh", unzipdir=native_dir)
    try:
        fresh.start()
        s = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(s)
        fresh.slave.freeFMUstate(s)
        fresh.t, fresh.n = clock
        assert fresh.get("integrator", "formulation") == [start.get("integrator", 3), start.get("formulation", 1)]
        same(fresh.run(T2, dt), first, "state in a fresh instance")
    finally:
        fresh.free()

    # and the continuation is quad.fmu's
    python = Quad(quad_fmu, name="python_reference")
    try:
        python.start(**start)
        python.run(T1, dt)
        same(python.run(T2, dt), first, "quad.fmu")
    finally:
        python.free()


def test_a_foreign_or_truncated_state_is_refused(native):
    native.start(phi0=0.2)
    native.run(0.1, DT)
    state = native.slave.getFMUstate()
    blob = bytearray(native.slave.serializeFMUstate(state))
    for broken in (bytes(blob[:-8]), bytes(b"\0" * len(blob))):
        with pytest.raises(FMICallException) as failure:
            native.slave.deSerializeFMUstate(broken)
        assert failure.value.status == FMI_ERROR
    assert "not a state of this build" in native.messages()[-1].text or "bytes" in native.messages()[-1].text
    native.slave.freeFMUstate(state)


@pytest.fixture
def quad(native):
    """quad.fmu's state tests below take `quad`: here it is quad_native.fmu."""
    return native


# 500 get/serialize/deserialize/set/free cycles, then the run still matches
test_many_state_round_trips = state_cases.test_many_state_round_trips
