"""Euler-Lagrange equations of motion (paper eq. 34, corrected as docs/model.md lists).

State (12): x y z vx vy vz phi theta psi dphi dtheta dpsi (ENU, ZYX Euler angles).
    xi_ddot  = (B e3 T - m g e3) / m
    J eta_ddot + C(eta, eta_dot) eta_dot = W^T tau,   J = W^T I W
The wrench (T, tau_x, tau_y, tau_z) is held constant over a step.
"""

from __future__ import annotations

from .aero import air_enabled, with_air
from .backend import SCALAR
from .coriolis import coriolis_product
from .frames import rotation_matrix
from .params import Params

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")
# Indices whose derivative is another state (positions), for the semi-implicit Euler split.
POSITION_SLOTS = (0, 1, 2, 6, 7, 8)
VELOCITY_SLOTS = (3, 4, 5, 9, 10, 11)


def make_rhs(p: Params, xm=SCALAR):
    """f(state, wrench) -> d state / dt for one vehicle (floats) or many (arrays, xm=ARRAY)."""
    m, g = p.m, p.g
    Ixx, Iyy, Izz = p.Ixx, p.Iyy, p.Izz
    sin, cos = xm.sin, xm.cos

    def rhs(s, wrench):
        _, _, _, vx, vy, vz, ph, th, ps, dph, dth, dps = s
        thrust, tx, ty, tz = wrench
        sph, cph = sin(ph), cos(ph)
        sth, cth = sin(th), cos(th)
        sps, cps = sin(ps), cos(ps)
        a = thrust / m
        # B e3: third column of paper eq. 6
        ax = a * (sph * sps + sth * cph * cps)
        ay = a * (sth * cph * sps - sph * cps)
        az = a * (cph * cth) - g
        ce0, ce1, ce2 = coriolis_product(sph, cph, sth, cth, dph, dth, dps, dph, dth, dps, Ixx, Iyy, Izz)
        # v = W^T tau - C eta_dot: body torques as generalised forces on the Euler angles (erratum 4)
        v0 = tx - ce0
        v1 = cph * ty - sph * tz - ce1
        v2 = -sth * tx + sph * cth * ty + cph * cth * tz - ce2
        # eta_ddot = J^-1 v = W^-1 I^-1 W^-T v, exact because J = W^T I W (no general 3x3 solve)
        r = (v2 + sth * v0) / cth
        w1 = (cph * v1 + sph * r) / Iyy
        w2 = (-sph * v1 + cph * r) / Izz
        ddps = (sph * w1 + cph * w2) / cth
        return (vx, vy, vz, ax, ay, az, dph, dth, dps, v0 / Ixx + sth * ddps, cph * w1 - sph * w2, ddps)

    # air: with drag or ground effect on, rhs takes u = wrench + (wind, sum of rotor speeds)
    if air_enabled(p):
        return with_air(rhs, p, _rotation, xm)
    return rhs


def _rotation(s, xm=SCALAR):
    return rotation_matrix(s[6], s[7], s[8], xm)
