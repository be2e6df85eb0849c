"""Rotational Euler-Lagrange terms: J = W^T I W, the appendix Coriolis matrix, W^T tau.

The appendix matrix (Nakano/Luukkonen) is right for the corrected W once read as in physics.md
erratum 3: the third row is c31, c32, c33 and c32's duplicated line counts once.
Arguments are sines and cosines so callers share them.
"""

from __future__ import annotations

from .backend import SCALAR


def coriolis_entries(sph, cph, sth, cth, dphi, dtheta, dpsi, Ixx, Iyy, Izz):
    """The nine entries (c11, c12, ..., c33) of the appendix C(eta, eta_dot)."""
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
    return 0.0, c12, c13, -c12, c22, c23, c31, c32, c33


def coriolis_matrix(phi, theta, dphi, dtheta, dpsi, Ixx, Iyy, Izz, xm=SCALAR):
    """C(eta, eta_dot) as a nested tuple."""
    c = coriolis_entries(xm.sin(phi), xm.cos(phi), xm.sin(theta), xm.cos(theta),
                         dphi, dtheta, dpsi, Ixx, Iyy, Izz)
    return (c[0:3], c[3:6], c[6:9])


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


def generalised_torque(sph, cph, sth, cth, tau_x, tau_y, tau_z):
    """W^T tau: body torques acting on the Euler-angle coordinates (erratum 4)."""
    return tau_x, cph * tau_y - sph * tau_z, -sth * tau_x + sph * cth * tau_y + cph * cth * tau_z


def solve_inertia(sph, cph, sth, cth, v0, v1, v2, Ixx, Iyy, Izz):
    """J^-1 v using J = W^T I W: W^-1 I^-1 W^-T v, exact and without a general 3x3 solve."""
    # y = W^-T v
    r = (v2 + sth * v0) / cth
    y1 = cph * v1 + sph * r
    y2 = -sph * v1 + cph * r
    # w = I^-1 y, then W^-1 w
    w0, w1, w2 = v0 / Ixx, y1 / Iyy, y2 / Izz
    dd_psi = (sph * w1 + cph * w2) / cth
    return w0 + sth * dd_psi, cph * w1 - sph * w2, dd_psi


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


def coriolis_times_rates(c, dphi, dtheta, dpsi):
    """C eta_dot from the entries of coriolis_entries."""
    return (
        c[1] * dtheta + c[2] * dpsi,
        c[3] * dphi + c[4] * dtheta + c[5] * dpsi,
        c[6] * dphi + c[7] * dtheta + c[8] * dpsi,
    )
