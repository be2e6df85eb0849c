"""Gimbal lock: the Euler-Lagrange formulation refuses theta = +-90 deg with a SingularityError;
the quaternion formulation flies the same manoeuvre."""

import math

import pytest

from quadfmu.core import InitialConditions, InputError, Inputs, Params, SingularityError, Vehicle

P = Params()
W_H = P.hover_omega
# Rotor 2 up, rotor 4 down with w2^2 + w4^2 = 2 w_h^2: a pure pitch torque (no roll, no yaw).
PITCH_UP = Inputs(mode=0, omega=(W_H, W_H * math.sqrt(1.2), W_H, W_H * math.sqrt(0.8)))
ALPHA = P.k * P.l * W_H**2 * 0.4 / P.Iyy  # rad/s^2: theta = ALPHA t^2 / 2, 90 deg at t = 0.38 s
TILTED = InitialConditions(position=(0.0, 0.0, 10.0), euler=(1e-6, 0.0, 0.0))  # a hair of roll


@pytest.mark.parametrize("initial", [InitialConditions(position=(0.0, 0.0, 10.0)), TILTED], ids=["pure", "tilted"])
def test_euler_lagrange_raises_at_90_deg(initial):
    v = Vehicle(P, initial)
    with pytest.raises(SingularityError, match=r"Euler singularity.*theta.*quaternion") as info:
        for _ in range(100):
            v.advance(PITCH_UP, 0.01)
    assert "90" in str(info.value)
    # the failing call left the state as it was before it
    assert abs(math.cos(v.state[7])) > 0.0 and v.state[7] < math.pi / 2
    assert 0.37 <= v.t <= math.sqrt(math.pi / ALPHA) + 1e-9


def test_euler_lagrange_refuses_to_start_at_90_deg():
    with pytest.raises(SingularityError, match="quaternion"):
        Vehicle(P, InitialConditions(euler=(0.0, math.pi / 2, 0.0)))


@pytest.mark.parametrize(("initial", "tol"), [(InitialConditions(position=(0.0, 0.0, 10.0)), 1e-8),
                                             (TILTED, 2e-6)],  # 1e-6 rad of roll tilts the pitch axis
                         ids=["pure", "tilted"])
def test_quaternion_flies_through(initial, tol):
    v = Vehicle(P.with_values(formulation=2), initial)
    for _ in range(100):  # 1 s: pitches through 90 deg at 0.38 s and on to 10.6 rad
        v.advance(PITCH_UP, 0.01)
    s = v.state
    assert all(math.isfinite(x) for x in s)
    assert abs(math.hypot(*s[6:10]) - 1.0) <= 1e-12
    # a rotation about the body y axis only: q = (cos(theta/2), 0, sin(theta/2), 0)
    theta = 0.5 * ALPHA * v.t**2
    assert theta > 3 * math.pi
    expected = (math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0)
    assert max(abs(a - b) for a, b in zip(s[6:10], expected)) <= tol
    assert all(math.isfinite(x) for x in v.outputs().values())


def test_euler_lagrange_is_fine_close_to_the_pole():
    # a pitch setpoint of 0.7 rad overshoots to ~54 deg: large but regular, no error. (At 0.9 rad
    # the overshoot needs more thrust than omega_max gives; the rotors saturate and it tips over.)
    v = Vehicle(P, InitialConditions(position=(0.0, 0.0, 10.0)))
    v.advance(Inputs(mode=1, eta_ref=(0.0, 0.7, 0.0)), 6.0)
    assert abs(v.outputs()["theta"] - 0.7) < 0.01
    assert not v.saturated


def test_bad_step_size_is_an_input_error():
    v = Vehicle(P)
    for bad in (math.nan, math.inf, -0.1):
        with pytest.raises(InputError, match="step size"):
            v.advance(PITCH_UP, bad)
