"""Quaternion Newton-Euler equations of motion: no gimbal lock.

State (13): x y z vx vy vz qw qx qy qz p q r (ENU; quaternion body -> inertial; FLU body rates).
    xi_ddot = (R(q) e3 T - m g e3) / m
    q_dot   = 1/2 q (x) (0, Omega)
    I Omega_dot + Omega x I Omega = tau
"""

from __future__ import annotations

from .aero import air_enabled, with_air
from .backend import SCALAR
from .frames import rotation_from_quaternion
from .params import Params

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r")
POSITION_SLOTS = (0, 1, 2, 6, 7, 8, 9)
VELOCITY_SLOTS = (3, 4, 5, 10, 11, 12)


def make_rhs(p: Params, xm=SCALAR):
    """f(state, wrench) -> d state / dt; works on floats or on arrays."""
    m, g = p.m, p.g
    Ixx, Iyy, Izz = p.Ixx, p.Iyy, p.Izz
    kx, ky, kz = (Izz - Iyy) / Ixx, (Ixx - Izz) / Iyy, (Iyy - Ixx) / Izz

    def rhs(s, wrench):
        _, _, _, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr = s
        thrust, tx, ty, tz = wrench
        a = 2.0 * thrust / m
        ax = a * (qx * qz + qw * qy)
        ay = a * (qy * qz - qw * qx)
        az = 0.5 * a * (1.0 - 2.0 * (qx * qx + qy * qy)) - g
        return (
            vx, vy, vz, ax, ay, az,
            -0.5 * (qx * wp + qy * wq + qz * wr),
            0.5 * (qw * wp + qy * wr - qz * wq),
            0.5 * (qw * wq + qz * wp - qx * wr),
            0.5 * (qw * wr + qx * wq - qy * wp),
            tx / Ixx - kx * wq * wr,
            ty / Iyy - ky * wr * wp,
            tz / Izz - kz * wp * wq,
        )

    # air: with drag or ground effect on, rhs takes u = wrench + (wind, sum of rotor speeds)
    if air_enabled(p):
        return with_air(rhs, p, _rotation, xm)
    return rhs


def _rotation(s, xm=SCALAR):
    return rotation_from_quaternion(s[6], s[7], s[8], s[9])


def normalise(s, xm=SCALAR):
    """Project the quaternion back on the unit sphere (integrators drift off it slowly)."""
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr = s
    n = xm.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return (x, y, z, vx, vy, vz, qw / n, qx / n, qy / n, qz / n, wp, wq, wr)
