"""Rotational Euler-Lagrange terms: J = W^T I W and the appendix Coriolis matrix.

The appendix matrix (Nakano/Luukkonen) is right for the corrected W once read as docs/model.md says
erratum 3: the third row is c31, c32, c33 and c32's duplicated line counts once.
Arguments are sines and cosines so callers share them.
"""

from __future__ import annotations

from .backend import SCALAR


def coriolis_product(sph, cph, sth, cth, dphi, dtheta, dpsi, x0, x1, x2, Ixx, Iyy, Izz):
    """C(eta, eta_dot) x for the appendix Coriolis matrix; with x = eta_dot, the term C eta_dot.

    The entries are written once, here, with their shared subexpressions; c11 = 0, c21 = -c12.
    """
    a = Iyy - Izz
    cs = cph * sph
    sph2, cph2 = sph * sph, cph * cph
    cth2 = cth * cth
    diff = sph2 - cph2
    c12 = a * (dtheta * cs + dpsi * diff * cth) - Ixx * dpsi * cth
    c13 = -a * dpsi * cs * cth2
    c22 = -a * dphi * cs
    mix = Ixx - Iyy * sph2 - Izz * cph2
    c23 = -dpsi * sth * cth * mix
    c31 = -c13 - Ixx * dtheta * cth
    c32 = -a * (dtheta * cs * sth + dphi * diff * cth) - c23
    c33 = a * dphi * cs * cth2 + dtheta * cth * sth * mix
    return c12 * x1 + c13 * x2, -c12 * x0 + c22 * x1 + c23 * x2, c31 * x0 + c32 * x1 + c33 * x2


def coriolis_matrix(phi, theta, dphi, dtheta, dpsi, Ixx, Iyy, Izz, xm=SCALAR):
    """C(eta, eta_dot) as a nested tuple (its columns are C times the unit vectors)."""
    sc = (xm.sin(phi), xm.cos(phi), xm.sin(theta), xm.cos(theta))
    columns = [coriolis_product(*sc, dphi, dtheta, dpsi, *e, Ixx, Iyy, Izz)
               for e in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    return tuple(tuple(col[row] for col in columns) for row in range(3))


def inertia_matrix(phi, theta, Ixx, Iyy, Izz, xm=SCALAR):
    """J(eta) = W^T I W, the Euler-angle inertia of eq. 16."""
    sph, cph = xm.sin(phi), xm.cos(phi)
    sth, cth = xm.sin(theta), xm.cos(theta)
    j11 = Ixx
    j12 = 0.0 * sph
    j13 = -Ixx * sth
    j22 = Iyy * cph * cph + Izz * sph * sph
    j23 = (Iyy - Izz) * cph * sph * cth
    j33 = Ixx * sth * sth + Iyy * sph * sph * cth * cth + Izz * cph * cph * cth * cth
    return ((j11, j12, j13), (j12, j22, j23), (j13, j23, j33))


def torque_for_euler_acceleration(sph, cph, sth, cth, u0, u1, u2, c_eta_dot, Ixx, Iyy, Izz):
    """Body torque giving eta_ddot = u: tau = W^-T (J u + C eta_dot) (erratum 7)."""
    # J u = W^T I W u, so W^-T J u = I W u: no inverse of J needed.
    wu0 = u0 - sth * u2
    wu1 = cph * u1 + sph * cth * u2
    wu2 = -sph * u1 + cph * cth * u2
    c0, c1, c2 = c_eta_dot
    # W^-T c
    r = (c2 + sth * c0) / cth
    return (
        Ixx * wu0 + c0,
        Iyy * wu1 + cph * c1 + sph * r,
        Izz * wu2 - sph * c1 + cph * r,
    )
