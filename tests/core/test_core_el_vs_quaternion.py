"""The corrected Euler-Lagrange equations agree with quaternion Newton-Euler (docs/model.md's errata).

Pointwise: at random regular states the derivatives agree after converting the state; the Euler
angle accelerations are compared as body-rate derivatives, Omega_dot = W eta_ddot + W_dot eta_dot.
Along a trajectory: a 4 s tumble under a constant collective thrust gives the same Euler angles.
"""

import math

import numpy as np

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle, dynamics_el, dynamics_quat, states
from quadfmu.core.backend import ARRAY
from quadfmu.core.coriolis import coriolis_matrix, inertia_matrix
from quadfmu.core.frames import euler_rate_matrix, quaternion_from_euler

N_STATES = 1000
REL_TOL = 1e-9  # relative agreement of the derivatives at one state
TRAJ_TOL = 1e-8  # rad, Euler angles after 4 s
THETA_MAX = math.radians(75.0)  # random states stay this far from theta = +-90 deg


def random_states(rng, n=N_STATES):
    """(EL state, wrench) pairs: any position/velocity, angles off the singularity, any rates."""
    out = []
    for _ in range(n):
        s = (*rng.uniform(-10, 10, 6), rng.uniform(-math.pi, math.pi), rng.uniform(-THETA_MAX, THETA_MAX),
             rng.uniform(-math.pi, math.pi), *rng.uniform(-6, 6, 3))
        wrench = (rng.uniform(0.0, 12.0), *rng.uniform(-0.7, 0.7, 2), rng.uniform(-0.25, 0.25))
        out.append((s, wrench))
    return out


def w_dot(phi, theta, dphi, dtheta):
    """d/dt of the corrected W = [[1,0,-s_th],[0,c_ph,s_ph c_th],[0,-s_ph,c_ph c_th]]."""
    sph, cph, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array([
        [0.0, 0.0, -cth * dtheta],
        [0.0, -sph * dphi, cph * cth * dphi - sph * sth * dtheta],
        [0.0, -cph * dphi, -sph * cth * dphi - cph * sth * dtheta],
    ])


def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300)


def test_state_derivatives_agree_at_random_states():
    p = Params()
    f_el, f_q = dynamics_el.make_rhs(p), dynamics_quat.make_rhs(p)
    rng = np.random.default_rng(20240601)
    worst_trans = worst_rot = 0.0
    for s, wrench in random_states(rng):
        d_el = f_el(s, wrench)
        d_q = f_q(states.el_to_quaternion_state(s), wrench)
        # positions: both derivatives are the velocity itself
        assert d_el[0:3] == d_q[0:3] == s[3:6]
        worst_trans = max(worst_trans, rel_err(d_el[3:6], d_q[3:6]))
        phi, theta = s[6], s[7]
        W = np.array(euler_rate_matrix(phi, theta))
        omega_dot = W @ np.array(d_el[9:12]) + w_dot(phi, theta, s[9], s[10]) @ np.array(s[9:12])
        worst_rot = max(worst_rot, rel_err(omega_dot, d_q[10:13]))
    assert worst_trans <= REL_TOL, worst_trans
    assert worst_rot <= REL_TOL, worst_rot


def test_round_trip_of_state_conversion():
    rng = np.random.default_rng(7)
    for s, _ in random_states(rng, 200):
        back = states.quaternion_to_el_state(states.el_to_quaternion_state(s))
        d = np.array(back) - np.array(s)
        d[6:9] = np.arctan2(np.sin(d[6:9]), np.cos(d[6:9]))  # angles agree modulo 2 pi
        assert np.abs(d).max() <= 1e-12 * (1 + np.abs(s).max()), d


def test_quaternion_kinematics_match_euler_rates():
    """q_dot = 1/2 q (x) (0, Omega) with Omega = W eta_dot equals d/dt q(eta(t)) (complex step)."""
    p = Params()
    f_q = dynamics_quat.make_rhs(p)
    rng = np.random.default_rng(3)
    hc = 1e-30
    for s, wrench in random_states(rng, 300):
        eta, eta_dot = np.array(s[6:9]), np.array(s[9:12])
        q_c = quaternion_from_euler(*(eta + 1j * hc * eta_dot), xm=ARRAY)
        dq_exact = np.imag(np.array(q_c)) / hc
        dq = f_q(states.el_to_quaternion_state(s), wrench)[6:10]
        assert rel_err(dq, dq_exact) <= 1e-12


def test_paper_printed_torque_term_disagrees_with_newton_euler():
    """Erratum 4 is real: J eta_ddot + C eta_dot = tau (as printed) is not Newton-Euler."""
    p = Params()
    f_q = dynamics_quat.make_rhs(p)
    rng = np.random.default_rng(11)
    errors = []
    for s, wrench in random_states(rng, 200):
        phi, theta = s[6], s[7]
        eta_dot = np.array(s[9:12])
        J = np.array(inertia_matrix(phi, theta, p.Ixx, p.Iyy, p.Izz))
        C = np.array(coriolis_matrix(phi, theta, *eta_dot, p.Ixx, p.Iyy, p.Izz))
        eta_ddot = np.linalg.solve(J, np.array(wrench[1:]) - C @ eta_dot)  # the paper's "= tau"
        W = np.array(euler_rate_matrix(phi, theta))
        omega_dot = W @ eta_ddot + w_dot(phi, theta, s[9], s[10]) @ eta_dot
        errors.append(rel_err(omega_dot, f_q(states.el_to_quaternion_state(s), wrench)[10:13]))
    assert np.median(errors) > 1e-2, np.median(errors)


def test_trajectories_agree_for_4_s_tumble():
    p = Params(h=1e-3, integrator=3)
    omega = math.sqrt((p.m * p.g + 1.0) / (4.0 * p.k))  # (m g + 1)/4 N per rotor
    inputs = Inputs(mode=0, omega=(omega,) * 4)
    initial = InitialConditions(position=(0.0, 0.0, 10.0), euler=(0.3, -0.2, 0.5), euler_rates=(-0.6, -2.4, 3.0))
    angles = {}
    for formulation in (1, 2):
        v = Vehicle(p.with_values(formulation=formulation), initial)
        rows = []
        for _ in range(400):
            v.advance(inputs, 0.01)
            o = v.outputs()
            rows.append((o["phi"], o["theta"], o["psi"]))
        assert abs(v.t - 4.0) <= 1e-12
        angles[formulation] = np.array(rows)
    # the tumble is real and stays regular: theta swings widely but never near +-90 deg
    theta = angles[1][:, 1]
    assert theta.max() - theta.min() > 1.0
    assert np.abs(theta).max() < math.radians(60)
    d = angles[1] - angles[2]
    d = np.arctan2(np.sin(d), np.cos(d))  # psi of the EL state is not wrapped
    assert np.abs(d).max() <= TRAJ_TOL, np.abs(d).max()
