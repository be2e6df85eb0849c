"""Rotor model, plus layout (physics.md): rotor i at body angle i*90 deg from +x.

Rotor 1 at (0, +l, 0), 2 at (-l, 0, 0), 3 at (0, -l, 0), 4 at (+l, 0, 0); rotors 1 and 3 spin
clockwise seen from above (reaction torque +z). Thrust f_i = k w_i^2 along body +z (eq. 1).
"""

from __future__ import annotations

from .backend import SCALAR

# Hub positions in the body frame, in units of the arm length l.
ROTOR_DIRECTIONS = ((0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0))


def clamp_rotor_speeds(w1, w2, w3, w4, omega_max, xm=SCALAR):
    """Clamp commanded speeds to [0, omega_max]; returns (w1..w4, saturated)."""
    c1 = xm.clip(w1, 0.0, omega_max)
    c2 = xm.clip(w2, 0.0, omega_max)
    c3 = xm.clip(w3, 0.0, omega_max)
    c4 = xm.clip(w4, 0.0, omega_max)
    saturated = (c1 != w1) | (c2 != w2) | (c3 != w3) | (c4 != w4)
    return c1, c2, c3, c4, saturated


def wrench_from_squared_speeds(g1, g2, g3, g4, k, l, b):  # noqa: E741
    """Collective thrust T and body torques of paper eq. 2, from gamma_i = w_i^2."""
    return (
        k * (g1 + g2 + g3 + g4),
        k * l * (g1 - g3),
        k * l * (g2 - g4),
        b * (g1 - g2 + g3 - g4),
    )


def rotor_wrench(w1, w2, w3, w4, e1, e2, e3, e4, k, l, b):  # noqa: E741
    """(T, tau_x, tau_y, tau_z) from rotor speeds; e_i scales rotor i's thrust and drag."""
    return wrench_from_squared_speeds(e1 * w1 * w1, e2 * w2 * w2, e3 * w3 * w3, e4 * w4 * w4, k, l, b)


def rotor_thrusts(w1, w2, w3, w4, e1, e2, e3, e4, k):
    """Thrust of each rotor, f_i = e_i k w_i^2 (N)."""
    return e1 * k * w1 * w1, e2 * k * w2 * w2, e3 * k * w3 * w3, e4 * k * w4 * w4


def rotor_hub_positions(x, y, z, rotation, l):  # noqa: E741
    """Inertial positions of the four hubs: xi + B r_i (the paper's rotor traces)."""
    (b00, b01, _), (b10, b11, _), (b20, b21, _) = rotation
    hubs = []
    for dx, dy in ROTOR_DIRECTIONS:
        rx, ry = dx * l, dy * l
        hubs.append((x + b00 * rx + b01 * ry, y + b10 * rx + b11 * ry, z + b20 * rx + b21 * ry))
    return tuple(hubs)
