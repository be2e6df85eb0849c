"""Rotor layout, rotor wrench and the corrected mixer (eq. 40, erratum 6), with physical meaning.

Plus layout (docs/model.md): rotor 1 at (0, +l), 2 at (-l, 0), 3 at (0, -l), 4 at (+l, 0); rotors 1
and 3 spin clockwise seen from above, so their reaction torque on the body is +z.
"""

import math

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.frames import rotation_matrix
from quadfmu.core.mixer import rotor_speeds_for_wrench, squared_speeds_for_wrench
from quadfmu.core.rotors import (
    clamp_rotor_speeds,
    rotor_hub_positions,
    rotor_thrusts,
    rotor_wrench,
    wrench_from_squared_speeds,
)

P = Params()
HUBS = np.array([(0.0, P.l, 0.0), (-P.l, 0.0, 0.0), (0.0, -P.l, 0.0), (P.l, 0.0, 0.0)])
SPIN = np.array([1.0, -1.0, 1.0, -1.0])  # +1: clockwise from above, reaction torque along +z
ROUND_TRIP_TOL = 1e-12


def test_mixer_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(1000):
        wrench = np.array([rng.uniform(0.0, 12.0), *rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.1, 0.1)])
        gammas = squared_speeds_for_wrench(*wrench, P.k, P.l, P.b)
        back = np.array(wrench_from_squared_speeds(*gammas, P.k, P.l, P.b))
        assert np.linalg.norm(back - wrench) <= ROUND_TRIP_TOL * np.linalg.norm(wrench)


def test_mixer_solves_eq_39_from_squared_speeds():
    """The other way round: any gammas -> wrench -> the same gammas."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        gammas = rng.uniform(0.0, P.omega_max**2, 4)
        wrench = wrench_from_squared_speeds(*gammas, P.k, P.l, P.b)
        back = np.array(squared_speeds_for_wrench(*wrench, P.k, P.l, P.b))
        assert np.linalg.norm(back - gammas) <= 1e-10 * np.linalg.norm(gammas)


def test_mixer_never_takes_the_root_of_a_negative_square():
    # a torque no rotor set can give: some gamma < 0 and some > omega_max^2
    w1, w2, w3, w4, saturated = rotor_speeds_for_wrench(1.0, 2.0, 0.0, 0.0, P.k, P.l, P.b, P.omega_max)
    assert saturated
    assert w3 == 0.0 and w1 == P.omega_max
    assert all(0.0 <= w <= P.omega_max for w in (w1, w2, w3, w4))
    *_, saturated = rotor_speeds_for_wrench(P.m * P.g, 0.01, -0.01, 0.001, P.k, P.l, P.b, P.omega_max)
    assert not saturated
    c = clamp_rotor_speeds(-5.0, 10.0, 2000.0, 3.0, P.omega_max)
    assert c == (0.0, 10.0, P.omega_max, 3.0, True)


def test_torque_is_sum_of_r_cross_f_plus_reaction_torques():
    rng = np.random.default_rng(2)
    for _ in range(200):
        w = rng.uniform(0.0, P.omega_max, 4)
        e = rng.uniform(0.5, 1.0, 4)
        thrust, tx, ty, tz = rotor_wrench(*w, *e, P.k, P.l, P.b)
        f = np.array(rotor_thrusts(*w, *e, P.k))
        forces = np.zeros((4, 3))
        forces[:, 2] = f
        tau = np.cross(HUBS, forces).sum(axis=0)
        tau[2] += (SPIN * e * P.b * w**2).sum()  # rotor drag, not a lever-arm torque
        assert thrust == pytest.approx(f.sum(), rel=1e-14)
        assert np.allclose((tx, ty, tz), tau, rtol=0, atol=1e-14 * np.abs(tau).max())


def test_hub_positions_at_zero_and_at_any_attitude():
    hubs = np.array(rotor_hub_positions(0.0, 0.0, 0.0, rotation_matrix(0.0, 0.0, 0.0), P.l))
    expected = [(0.0, P.l, 0.0), (-P.l, 0.0, 0.0), (0.0, -P.l, 0.0), (P.l, 0.0, 0.0)]
    assert np.allclose(hubs, expected, rtol=0, atol=1e-15)
    B = np.array(rotation_matrix(0.3, -0.4, 1.2))
    xi = np.array([1.0, 2.0, 3.0])
    hubs = np.array(rotor_hub_positions(*xi, rotation_matrix(0.3, -0.4, 1.2), P.l))
    assert np.allclose(hubs, xi + HUBS @ B.T, rtol=0, atol=1e-15)


def run(omega, duration=0.2):
    v = Vehicle(P.with_values(formulation=1), InitialConditions(position=(0.0, 0.0, 10.0)))
    v.advance(Inputs(mode=0, omega=omega), duration)
    return v.outputs()


def test_rotor_1_alone_rolls_positive():
    thrust, tx, ty, tz = rotor_wrench(500.0, 0.0, 0.0, 0.0, 1, 1, 1, 1, P.k, P.l, P.b)
    assert tx > 0 and ty == 0.0 and tz > 0  # rotor 1 at +y lifts the left side; CW: +z reaction
    w = P.hover_omega
    o = run((w * 1.05, w, w, w))
    assert o["phi"] > 1e-3 and o["dphi"] > 0  # rolls right-side down: phi increases
    assert o["dpsi"] > 0  # its reaction torque also yaws the body positive
    assert abs(o["theta"]) < 1e-2 * o["phi"]  # cross-coupling through the yaw only


def test_rotor_2_alone_pitches_positive():
    thrust, tx, ty, tz = rotor_wrench(0.0, 500.0, 0.0, 0.0, 1, 1, 1, 1, P.k, P.l, P.b)
    assert ty > 0 and tx == 0.0 and tz < 0  # rotor 2 at -x lifts the tail; CCW: -z reaction
    w = P.hover_omega
    o = run((w, w * 1.05, w, w))
    assert o["theta"] > 1e-3 and o["dtheta"] > 0  # nose goes down: theta increases (FLU)
    assert o["dpsi"] < 0
    assert abs(o["phi"]) < 1e-2 * o["theta"]
    # nose down means the body x axis points below the horizon
    assert rotation_matrix(o["phi"], o["theta"], o["psi"])[2][0] < 0


def test_rotors_1_and_3_faster_yaw_positive():
    w = P.hover_omega
    thrust, tx, ty, tz = rotor_wrench(w * 1.05, w, w * 1.05, w, 1, 1, 1, 1, P.k, P.l, P.b)
    assert tz > 0 and tx == 0.0 and ty == 0.0
    o = run((w * 1.05, w, w * 1.05, w))
    assert o["psi"] > 1e-3 and o["dpsi"] > 0  # counter-clockwise from above: psi increases
    assert max(abs(o["phi"]), abs(o["theta"])) < 1e-12
    o = run((w, w * 1.05, w, w * 1.05))
    assert o["psi"] < -1e-3  # and 2 + 4 faster the other way


def test_efficiency_scales_one_rotor():
    w = P.hover_omega
    full = rotor_wrench(w, w, w, w, 1.0, 1.0, 1.0, 1.0, P.k, P.l, P.b)
    half = rotor_wrench(w, w, w, w, 0.5, 1.0, 1.0, 1.0, P.k, P.l, P.b)
    assert half[0] == pytest.approx(full[0] * 7 / 8, rel=1e-14)
    assert half[1] < 0 and half[3] < 0  # rotor 1 weaker: rolls negative, yaws negative
    assert math.isclose(half[2], 0.0, abs_tol=1e-15)
