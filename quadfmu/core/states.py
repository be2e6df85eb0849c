"""State layouts (named slices) and conversions between the Euler-Lagrange and quaternion ones."""

from __future__ import annotations

from .backend import SCALAR
from .frames import body_rates, euler_from_quaternion, euler_rates, quaternion_from_euler

# Both layouts: position and velocity (ENU) first.
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
# Euler-Lagrange layout (12): ZYX Euler angles and their rates.
EULER = slice(6, 9)
EULER_RATES = slice(9, 12)
# Quaternion layout (13): qw qx qy qz (body -> inertial) and body rates p q r (FLU).
QUATERNION = slice(6, 10)
BODY_RATES = slice(10, 13)


def el_to_quaternion_state(s, xm=SCALAR):
    """(x..vz, phi, theta, psi, dphi, dtheta, dpsi) -> (x..vz, qw, qx, qy, qz, p, q, r)."""
    x, y, z, vx, vy, vz, ph, th, ps, dph, dth, dps = s
    qw, qx, qy, qz = quaternion_from_euler(ph, th, ps, xm)
    wp, wq, wr = body_rates(ph, th, dph, dth, dps, xm)
    return (x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr)


def quaternion_to_el_state(s, xm=SCALAR):
    """Inverse of el_to_quaternion_state (singular where cos(theta) = 0)."""
    x, y, z, vx, vy, vz, qw, qx, qy, qz, wp, wq, wr = s
    ph, th, ps = euler_from_quaternion(qw, qx, qy, qz, xm)
    dph, dth, dps = euler_rates(ph, th, wp, wq, wr, xm)
    return (x, y, z, vx, vy, vz, ph, th, ps, dph, dth, dps)
