"""FMU state: get/set and serialize/deserialize roll the FMU back bit-exactly.

Covered: the PID's integral (mode 1 with a setpoint offset), RK45's step-size guess
(integrator 4, open loop, where the solver chooses its own steps), the quaternion formulation
with position hold, and restoring into another, fresh instance.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmuhost import Quad, hover_omega

W = hover_omega(extra_newton=1.0)
# name -> start values; the communication step is DT except where COMM_STEP says (RK45 open loop
# needs steps longer than its step-size guess, or the guess would not influence the result).
CASES = {
    "pid_integral": {"mode": 1, "phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0,
                     "phi_ref": 0.2, "ki": 5.5},
    "rk45_open_loop": {"mode": 0, "integrator": 4, "h": 0.05, "rtol": 1e-9, **{f"omega{i}": W for i in range(1, 5)},
                       "omega2": 1.05 * W, "dphi0": -0.3, "dtheta0": -1.2, "dpsi0": 1.5},
    "rk45_closed_loop": {"mode": 1, "integrator": 4, "h": 0.02, "rtol": 1e-11, "phi0": 0.4, "theta_ref": 0.1},
    "quaternion_position_hold": {"mode": 2, "formulation": 2, "x_ref": 1.0, "z_ref": 1.5, "psi_ref": 0.5,
                                 "efficiency3": 0.9},
}
T1, T2, DT = 0.5, 1.0, 0.01
COMM_STEP = {"rk45_open_loop": 0.1}


def _vehicle_state(blob: bytes) -> dict:
    return json.loads(blob)["model"]["vehicle"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_rollback_is_bit_exact(quad, quad_fmu, quad_dir, case):
    start = CASES[case]
    dt = COMM_STEP.get(case, DT)
    quad.start(**start)
    quad.run(T1, dt)
    state = quad.slave.getFMUstate()
    blob = quad.slave.serializeFMUstate(state)
    clock = quad.t, quad.n
    vehicle = _vehicle_state(blob)
    if case == "pid_integral":
        assert max(abs(v) for v in vehicle["integral"]) > 1e-3, vehicle["integral"]
    if case.startswith("rk45"):
        assert 0.0 < vehicle["rk45_h"] < min(start["h"], dt), "the RK45 step-size guess must matter here"

    first = quad.run(T2, dt)
    assert np.ptp(first["phi"]) + np.ptp(first["x"]) > 1e-3

    # a different continuation, so that a rollback that restored nothing would be noticed
    quad.slave.setFMUstate(state)
    quad.t, quad.n = clock
    quad.set(phi_ref=-0.3, omega1=0.5 * W, x_ref=-2.0)
    other = quad.run(T2, dt)
    assert not np.array_equal(other["phi"], first["phi"])

    quad.slave.setFMUstate(state)
    quad.t, quad.n = clock
    again = quad.run(T2, dt)
    for name in first:
        assert np.array_equal(again[name], first[name]), f"set/getFMUstate: {name} differs"

    restored = quad.slave.deSerializeFMUstate(blob)
    quad.slave.setFMUstate(restored)
    quad.t, quad.n = clock
    again = quad.run(T2, dt)
    for name in first:
        assert np.array_equal(again[name], first[name]), f"(de)serialized state: {name} differs"
    quad.slave.freeFMUstate(restored)
    quad.slave.freeFMUstate(state)

    # the serialized state carries everything: a fresh instance (default start values) continues alike
    fresh = Quad(quad_fmu, name="fresh", unzipdir=quad_dir)
    try:
        fresh.start()
        state2 = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(state2)
        fresh.slave.freeFMUstate(state2)
        fresh.t, fresh.n = clock
        assert fresh.get("integrator", "formulation") == [start.get("integrator", 3), start.get("formulation", 1)]
        continued = fresh.run(T2, dt)
        for name in first:
            assert np.array_equal(continued[name], first[name]), f"state in a fresh instance: {name} differs"
    finally:
        fresh.free()


def test_many_state_round_trips(quad):
    """500 get/serialize/deserialize/set/free cycles in a row, then the run still matches."""
    start = CASES["pid_integral"]
    quad.start(**start)
    quad.run(0.2, DT)
    clock = quad.t, quad.n
    state = quad.slave.getFMUstate()
    first = quad.run(0.4, DT)
    for _ in range(500):
        s = quad.slave.getFMUstate()
        blob = quad.slave.serializeFMUstate(s)
        quad.slave.freeFMUstate(s)
        s = quad.slave.deSerializeFMUstate(blob)
        quad.slave.setFMUstate(s)
        quad.slave.freeFMUstate(s)
    quad.slave.setFMUstate(state)
    quad.slave.freeFMUstate(state)
    quad.t, quad.n = clock
    again = quad.run(0.4, DT)
    assert all(np.array_equal(again[n], first[n]) for n in first)
