"""Optional ground plane at z = 0 (the paper has none; mavbridge turns it on).

A vehicle that reaches z <= 0 rests: no penetration, no sliding, roll and pitch level, rates
zero, yaw kept. It lifts off as soon as its thrust carries it above the plane again.
"""

from __future__ import annotations

from .backend import SCALAR
from .frames import quaternion_from_euler


def rest_on_ground_el(s, xm=SCALAR):
    """Project an Euler-Lagrange state onto the ground plane; returns (state, landed)."""
    x, y, z, vx, vy, vz, ph, th, ps, dph, dth, dps = s
    w = xm.where
    on = z <= 0.0
    zero = 0.0 * z
    return (
        x, y, w(on, zero, z), w(on, zero, vx), w(on, zero, vy), w(on, zero, vz),
        w(on, zero, ph), w(on, zero, th), ps, w(on, zero, dph), w(on, zero, dth), w(on, zero, dps),
    ), on


def rest_on_ground_quaternion(s, xm=SCALAR):
    """Project a quaternion state onto the ground plane; returns (state, landed)."""
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr = s
    w = xm.where
    on = z <= 0.0
    zero = 0.0 * z
    yaw = xm.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    lw, lx, ly, lz = quaternion_from_euler(zero, zero, yaw, xm)
    return (
        x, y, w(on, zero, z), w(on, zero, vx), w(on, zero, vy), w(on, zero, vz),
        w(on, lw, qw), w(on, lx, qx), w(on, ly, qy), w(on, lz, qz),
        w(on, zero, wp), w(on, zero, wq), w(on, zero, wr),
    ), on
