"""Closed loop: the attitude PID (mode 1) on the paper's step condition, and position hold (mode 2)."""

import math

import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle

ATTITUDE_TOL = 0.01  # rad and rad/s, the paper's "within 5 seconds" criterion
ALTITUDE_TOL = 0.05  # m, z held during the attitude step
STEP_CONDITION = InitialConditions(position=(0.0, 0.0, 0.0), euler=(-0.8, -0.28, 0.0),
                                   euler_rates=(-0.6, -2.4, 3.0))
ATTITUDE_KEYS = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi")


@pytest.mark.parametrize("formulation", [1, 2])
def test_attitude_pid_settles_the_paper_step_within_5_s(formulation):
    v = Vehicle(Params(formulation=formulation), STEP_CONDITION)
    inputs = Inputs(mode=1)  # eta_ref = 0, thrust_ref = 0: hold the weight
    worst_after_5 = worst_z = 0.0
    initial_error = max(abs(v.outputs()[k]) for k in ATTITUDE_KEYS)
    for _ in range(800):  # 8 s in 10 ms outputs
        v.advance(inputs, 0.01)
        o = v.outputs()
        worst_z = max(worst_z, abs(o["z"]))
        if v.t >= 5.0 - 1e-9:
            worst_after_5 = max(worst_after_5, max(abs(o[k]) for k in ATTITUDE_KEYS))
    assert initial_error == pytest.approx(3.0)
    assert worst_after_5 < ATTITUDE_TOL, worst_after_5
    assert worst_z <= ALTITUDE_TOL, worst_z


def test_attitude_pid_tracks_a_nonzero_setpoint():
    ref = (0.1, -0.15, 0.5)
    v = Vehicle(Params(), InitialConditions(position=(0.0, 0.0, 5.0)))
    v.advance(Inputs(mode=1, eta_ref=ref), 8.0)
    o = v.outputs()
    for key, r in zip(("phi", "theta", "psi"), ref):
        assert abs(o[key] - r) < ATTITUDE_TOL, (key, o[key])
    assert abs(o["z"] - 5.0) < 0.1  # the thrust m g / (c_th c_ph) keeps the altitude while tilted


@pytest.mark.slow
@pytest.mark.parametrize("formulation", [1, 2])
def test_position_hold_climbs_holds_and_moves(formulation):
    v = Vehicle(Params(formulation=formulation, ground_contact=True))
    assert v.landed
    climb = Inputs(mode=2, position_ref=(0.0, 0.0, 5.0))
    reached = None
    for _ in range(150):  # 15 s
        v.advance(climb, 0.1)
        o = v.outputs()
        if reached is None and abs(o["z"] - 5.0) <= 0.3:
            reached = v.t
        if reached is not None:
            assert abs(o["z"] - 5.0) <= 0.3, (v.t, o["z"])  # and holds from then on
    assert reached is not None and reached <= 10.0, reached
    assert not v.landed
    move = Inputs(mode=2, position_ref=(3.0, -2.0, 5.0))
    start = v.t
    for _ in range(300):  # 30 s
        v.advance(move, 0.1)
    o = v.outputs()
    assert math.dist((o["x"], o["y"], o["z"]), (3.0, -2.0, 5.0)) <= 0.3
    assert v.t - start == pytest.approx(30.0)
