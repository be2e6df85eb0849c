"""Invariants of free motion and the hover equilibrium, for both formulations (RK4, h = 1 ms).

Torque-free and gravity-free (g = 0, rotors off): rotational kinetic energy 1/2 Omega.I Omega and
the inertial angular momentum B I Omega stay constant. With gravity and rotors off the total
energy (Vehicle.outputs()['energy']) stays constant. Hover speed on all rotors is an equilibrium.
"""

import math

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.frames import rotation_matrix

DRIFT_TOL = 1e-9  # relative drift of the invariants over 10 s
DURATION = 10.0
OUTPUT_STEP = 0.01
# Regular for the EL formulation: L is 25 deg off vertical, so the body z axis stays within
# ~50 deg of it and |theta| stays below ~45 deg (asserted below).
REGULAR_TUMBLE = InitialConditions(euler=(0.1, 0.2, 0.3), euler_rates=(-0.3, -1.2, 1.5))
# A harder tumble for the quaternion formulation: |theta| gets within ~5 deg of 90 deg.
HARD_TUMBLE = InitialConditions(euler=(0.1, 0.2, 0.3), euler_rates=(0.5, 3.0, -0.4))
OFF = Inputs(mode=0, omega=(0.0, 0.0, 0.0, 0.0))


def invariants(p, o):
    omega = np.array([o["p"], o["q"], o["r"]])
    inertia = np.diag([p.Ixx, p.Iyy, p.Izz])
    B = np.array(rotation_matrix(o["phi"], o["theta"], o["psi"]))
    return 0.5 * omega @ inertia @ omega, B @ inertia @ omega


@pytest.mark.parametrize(("formulation", "initial", "theta_range"), [
    (1, REGULAR_TUMBLE, (math.radians(35), math.radians(60))),
    (2, REGULAR_TUMBLE, (math.radians(35), math.radians(60))),
    (2, HARD_TUMBLE, (math.radians(80), math.radians(90))),
])
def test_torque_free_tumble_conserves_energy_and_angular_momentum(formulation, initial, theta_range):
    p = Params(g=0.0, formulation=formulation, integrator=3, h=1e-3)
    v = Vehicle(p, initial)
    e0, l0 = invariants(p, v.outputs())
    worst_e = worst_l = theta_max = 0.0
    for _ in range(round(DURATION / OUTPUT_STEP)):
        v.advance(OFF, OUTPUT_STEP)
        o = v.outputs()
        e, angular_momentum = invariants(p, o)
        worst_e = max(worst_e, abs(e - e0) / e0)
        worst_l = max(worst_l, np.linalg.norm(angular_momentum - l0) / np.linalg.norm(l0))
        theta_max = max(theta_max, abs(o["theta"]))
    # it tumbled (theta swung far) and, for EL, stayed regular
    assert theta_range[0] < theta_max < theta_range[1], math.degrees(theta_max)
    assert worst_e <= DRIFT_TOL, worst_e
    assert worst_l <= DRIFT_TOL, worst_l


@pytest.mark.parametrize("formulation", [1, 2])
def test_free_fall_with_rotation_conserves_total_energy(formulation):
    p = Params(formulation=formulation, integrator=3, h=1e-3)
    v = Vehicle(p, InitialConditions(position=(0.0, 0.0, 10.0), velocity=(3.0, -2.0, 5.0),
                                     euler=(0.1, 0.2, 0.3), euler_rates=(-0.3, -1.2, 1.5)))
    e0 = v.outputs()["energy"]
    worst = 0.0
    for _ in range(round(DURATION / OUTPUT_STEP)):
        v.advance(OFF, OUTPUT_STEP)
        o = v.outputs()
        kinetic = 0.5 * p.m * (o["vx"] ** 2 + o["vy"] ** 2 + o["vz"] ** 2)
        scale = kinetic + p.m * p.g * abs(o["z"])  # size of the terms that must cancel
        worst = max(worst, abs(o["energy"] - e0) / scale)
    assert o["z"] < -400.0  # really fell: about 430 m in 10 s
    assert worst <= DRIFT_TOL, worst


HOVER_PARAMS = [Params(), Params(m=1.234, k=3.7e-6, l=0.31, Ixx=0.011, Iyy=0.013, Izz=0.021)]


@pytest.mark.parametrize("formulation", [1, 2])
@pytest.mark.parametrize("base", HOVER_PARAMS, ids=["luukkonen", "other"])
def test_hover_speed_is_an_equilibrium(formulation, base):
    p = base.with_values(formulation=formulation, integrator=3, h=1e-3)
    v = Vehicle(p, InitialConditions(position=(1.0, -2.0, 3.0), euler=(0.0, 0.0, 0.7)))
    start = v.euler_state()
    v.advance(Inputs(mode=0, omega=(p.hover_omega,) * 4), DURATION)
    end = v.euler_state()
    d = np.abs(np.array(end) - np.array(start))
    # round-off only: the residual acceleration m g - 4 k w^2 is ~1e-16 g
    assert d[0:3].max() <= 1e-12, d  # positions (m)
    assert d[3:6].max() <= 1e-13, d  # velocities (m/s)
    assert d[6:12].max() <= 1e-13, d  # angles and rates
    assert v.outputs()["thrust"] == pytest.approx(p.m * p.g, rel=1e-14)
