"""The Euler-Lagrange building blocks: W (erratum 1), the appendix Coriolis matrix (errata 2-3),
J = W^T I W and the generalised torque W^T tau (erratum 4), checked with sympy and numerically.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import sympy as sp

from quadfmu.core import Params
from quadfmu.core.backend import ARRAY
from quadfmu.core.coriolis import (
    coriolis_matrix,
    coriolis_product,
    inertia_matrix,
    torque_for_euler_acceleration,
)
from quadfmu.core.dynamics_el import make_rhs
from quadfmu.core.frames import body_rates, euler_rate_matrix, euler_rates, rotation_matrix

SYM = SimpleNamespace(sin=sp.sin, cos=sp.cos)  # lets the core's formulas run on sympy symbols
SKEW_TOL = 1e-12  # relative, J_dot - 2C + (J_dot - 2C)^T
NUM_TOL = 1e-12  # relative, numerical identities
HC = 1e-30  # complex-step size: derivatives exact to round-off


def w_paper(phi, theta):
    """W as printed in the paper, eq. 10 (wrong for B = Rz Ry Rx, erratum 1)."""
    sph, cph, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array([[1.0, 0.0, sth], [0.0, cph, -cth * sph], [0.0, sph, cth * cph]])


def random_points(rng, n):
    for _ in range(n):
        eta = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(-1.3, 1.3), rng.uniform(-math.pi, math.pi)])
        yield eta, rng.uniform(-5, 5, 3)


def complex_step(fun, eta, eta_dot):
    """d/dt fun(eta(t)) along eta_dot, for a core function taking (phi, theta, psi, xm)."""
    value = fun(*(eta + 1j * HC * eta_dot), xm=ARRAY)
    return np.imag(np.array(value, dtype=complex)) / HC


@pytest.fixture(scope="module")
def symbolic():
    ph, th, ps, dph, dth, dps = sp.symbols("phi theta psi dphi dtheta dpsi", real=True)
    Ixx, Iyy, Izz = sp.symbols("I_xx I_yy I_zz", positive=True)
    eta, eta_dot = sp.Matrix([ph, th, ps]), sp.Matrix([dph, dth, dps])
    W = sp.Matrix([[1, 0, -sp.sin(th)],
                   [0, sp.cos(ph), sp.sin(ph) * sp.cos(th)],
                   [0, -sp.sin(ph), sp.cos(ph) * sp.cos(th)]])  # the corrected W (docs/model.md)
    J = W.T * sp.diag(Ixx, Iyy, Izz) * W
    J_dot = sp.zeros(3, 3)
    for q, qd in zip(eta, eta_dot):
        J_dot += J.diff(q) * qd
    quad = (eta_dot.T * J * eta_dot)[0]
    c_eta_dot = J_dot * eta_dot - sp.Rational(1, 2) * sp.Matrix([quad.diff(q) for q in eta])  # erratum 2
    C = sp.Matrix(coriolis_matrix(ph, th, dph, dth, dps, Ixx, Iyy, Izz, xm=SYM))
    return SimpleNamespace(J=J, J_dot=J_dot, c_eta_dot=c_eta_dot, C=C, eta_dot=eta_dot,
                           args=(ph, th, Ixx, Iyy, Izz))


def test_appendix_coriolis_matrix_equals_symbolic_coriolis_term(symbolic):
    diff = symbolic.C * symbolic.eta_dot - symbolic.c_eta_dot
    assert [sp.simplify(sp.expand(d)) for d in diff] == [0, 0, 0]


def test_inertia_matrix_is_w_transpose_i_w(symbolic):
    ph, th, Ixx, Iyy, Izz = symbolic.args
    J = sp.Matrix(inertia_matrix(ph, th, Ixx, Iyy, Izz, xm=SYM))
    assert sp.simplify(J - symbolic.J) == sp.zeros(3, 3)


def test_j_dot_minus_2c_is_skew_symbolically(symbolic):
    N = symbolic.J_dot - 2 * symbolic.C
    assert sp.simplify(N + N.T) == sp.zeros(3, 3)


def test_j_dot_minus_2c_is_skew_numerically():
    p = Params()
    rng = np.random.default_rng(1)
    for eta, eta_dot in random_points(rng, 500):
        J_dot = complex_step(lambda ph, th, ps, xm: inertia_matrix(ph, th, p.Ixx, p.Iyy, p.Izz, xm),
                             eta, eta_dot)
        C = np.array(coriolis_matrix(eta[0], eta[1], *eta_dot, p.Ixx, p.Iyy, p.Izz))
        N = J_dot - 2.0 * C
        assert np.abs(N + N.T).max() <= SKEW_TOL * np.abs(N).max()
        # and the product form the kernels use is the matrix product
        c_eta_dot = coriolis_product(math.sin(eta[0]), math.cos(eta[0]), math.sin(eta[1]), math.cos(eta[1]),
                                     *eta_dot, *eta_dot, p.Ixx, p.Iyy, p.Izz)
        assert np.allclose(c_eta_dot, C @ eta_dot, rtol=NUM_TOL, atol=0)


def test_corrected_w_gives_body_rates_of_b_and_paper_w_does_not():
    rng = np.random.default_rng(2)
    paper_errors = []
    for eta, eta_dot in random_points(rng, 300):
        B = np.array(rotation_matrix(*eta))
        B_dot = complex_step(rotation_matrix, eta, eta_dot)
        S = B.T @ B_dot  # skew(Omega) for body rates Omega
        assert np.abs(S + S.T).max() <= 1e-12 * np.abs(S).max()
        omega_b = np.array([S[2, 1], S[0, 2], S[1, 0]])
        W = np.array(euler_rate_matrix(eta[0], eta[1]))
        assert np.linalg.norm(W @ eta_dot - omega_b) <= NUM_TOL * np.linalg.norm(omega_b)
        assert np.allclose(body_rates(*eta[:2], *eta_dot), omega_b, rtol=0, atol=NUM_TOL * np.abs(omega_b).max())
        assert np.allclose(euler_rates(*eta[:2], *omega_b), eta_dot, rtol=0, atol=1e-11 * np.abs(eta_dot).max())
        paper = w_paper(eta[0], eta[1]) @ eta_dot
        paper_errors.append(np.linalg.norm(paper - omega_b) / np.linalg.norm(omega_b))
    # the printed W is wrong almost everywhere: typically tens of percent off
    assert np.median(paper_errors) > 0.1, np.median(paper_errors)
    assert min(paper_errors) > 1e-6


def test_generalised_torque_does_the_same_virtual_work():
    """tau . Omega == (W^T tau) . eta_dot: W^T tau is the generalised torque (erratum 4)."""
    rng = np.random.default_rng(4)
    for eta, eta_dot in random_points(rng, 500):
        tau = rng.uniform(-1, 1, 3)
        omega = np.array(body_rates(*eta[:2], *eta_dot))
        W = np.array(euler_rate_matrix(eta[0], eta[1]))
        power = tau @ omega
        assert abs(power - (W.T @ tau) @ eta_dot) <= NUM_TOL * np.abs(tau).max() * np.abs(omega).max() * 3


def test_kernel_solves_j_eta_ddot_plus_c_eta_dot_equals_w_transpose_tau():
    """The Euler-Lagrange kernel's eta_ddot satisfies J eta_ddot + C eta_dot = W^T tau exactly."""
    p = Params()
    rhs = make_rhs(p)
    rng = np.random.default_rng(6)
    for eta, eta_dot in random_points(rng, 300):
        tau = rng.uniform(-0.1, 0.1, 3)
        state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *eta, *eta_dot)
        eta_ddot = np.array(rhs(state, (4.0, *tau))[9:12])
        J = np.array(inertia_matrix(eta[0], eta[1], p.Ixx, p.Iyy, p.Izz))
        C = np.array(coriolis_matrix(eta[0], eta[1], *eta_dot, p.Ixx, p.Iyy, p.Izz))
        W = np.array(euler_rate_matrix(eta[0], eta[1]))
        lhs = J @ eta_ddot + C @ eta_dot
        assert np.linalg.norm(lhs - W.T @ tau) <= 1e-11 * (np.linalg.norm(W.T @ tau) + np.linalg.norm(C @ eta_dot))


def test_torque_for_acceleration_is_an_exact_inverse():
    """torque_for_euler_acceleration gives W^T tau = J u + C eta_dot, and the kernel then gives u."""
    p = Params()
    rhs = make_rhs(p)
    rng = np.random.default_rng(5)
    for eta, eta_dot in random_points(rng, 300):
        sc = (math.sin(eta[0]), math.cos(eta[0]), math.sin(eta[1]), math.cos(eta[1]))
        J = np.array(inertia_matrix(eta[0], eta[1], p.Ixx, p.Iyy, p.Izz))
        u = rng.uniform(-10, 10, 3)
        C = np.array(coriolis_matrix(eta[0], eta[1], *eta_dot, p.Ixx, p.Iyy, p.Izz))
        tau = np.array(torque_for_euler_acceleration(*sc, *u, tuple(C @ eta_dot), p.Ixx, p.Iyy, p.Izz))
        W = np.array(euler_rate_matrix(eta[0], eta[1]))
        rhs_side = J @ u + C @ eta_dot
        assert np.linalg.norm(W.T @ tau - rhs_side) <= 1e-12 * np.linalg.norm(rhs_side)
        state = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *eta, *eta_dot)
        assert np.allclose(rhs(state, (4.0, *tau))[9:12], u, rtol=0, atol=1e-10 * np.abs(u).max())
