"""Rotor model: where the rotors sit, which way they spin, and the wrench their thrust makes.

Plus layout (frame 1, docs/model.md, the paper's): rotor i at body angle i*90 deg from +x, i.e.
rotor 1 at (0, +l, 0), 2 at (-l, 0, 0), 3 at (0, -l, 0), 4 at (+l, 0, 0).
X layout (frame 2): the plus layout turned by -45 deg, rotor i at i*90 - 45 deg: 1 front-left,
2 rear-left, 3 rear-right, 4 front-right, each at distance l from the centre.
With spin_direction 1 (the paper's) rotors 1 and 3 spin clockwise seen from above (reaction
torque +z), 2 and 4 counter-clockwise; spin_direction -1 mirrors the propeller set, which is
how ArduPilot's plus frame spins. Thrust f_i = k w_i^2 along body +z (eq. 1).
"""

from __future__ import annotations

import math

from .backend import SCALAR

PLUS = 1
X = 2
FRAMES = {PLUS: "plus", X: "x"}
_HALF_SQRT2 = math.sqrt(0.5)
# Hub positions in the body frame, in units of the arm length l, per frame.
ROTOR_DIRECTIONS = ((0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0))
ROTOR_DIRECTIONS_X = ((_HALF_SQRT2, _HALF_SQRT2), (-_HALF_SQRT2, _HALF_SQRT2), (-_HALF_SQRT2, -_HALF_SQRT2),
                      (_HALF_SQRT2, -_HALF_SQRT2))


def clamp_rotor_speeds(w1, w2, w3, w4, omega_max, xm=SCALAR):
    """Clamp commanded speeds to [0, omega_max]; returns (w1..w4, saturated)."""
    c1 = xm.clip(w1, 0.0, omega_max)
    c2 = xm.clip(w2, 0.0, omega_max)
    c3 = xm.clip(w3, 0.0, omega_max)
    c4 = xm.clip(w4, 0.0, omega_max)
    saturated = (c1 != w1) | (c2 != w2) | (c3 != w3) | (c4 != w4)
    return c1, c2, c3, c4, saturated


def wrench_from_squared_speeds(g1, g2, g3, g4, k, l, b, frame=PLUS, spin=1):  # noqa: E741
    """Collective thrust T and body torques (sum of r_i x f_i and the drag torques) from gamma_i = w_i^2.

    Plus frame: paper eq. 2. X frame: each rotor acts on both roll and pitch with arm l/sqrt(2).
    """
    if frame == X:
        a = k * l * _HALF_SQRT2
        return (
            k * (g1 + g2 + g3 + g4),
            a * (g1 + g2 - g3 - g4),
            a * (g2 + g3 - g1 - g4),
            spin * b * (g1 - g2 + g3 - g4),
        )
    return (
        k * (g1 + g2 + g3 + g4),
        k * l * (g1 - g3),
        k * l * (g2 - g4),
        spin * b * (g1 - g2 + g3 - g4),
    )


def rotor_wrench(w1, w2, w3, w4, e1, e2, e3, e4, k, l, b, frame=PLUS, spin=1):  # noqa: E741
    """(T, tau_x, tau_y, tau_z) from rotor speeds; e_i scales rotor i's thrust and drag."""
    return wrench_from_squared_speeds(e1 * w1 * w1, e2 * w2 * w2, e3 * w3 * w3, e4 * w4 * w4, k, l, b, frame, spin)


def rotor_thrusts(w1, w2, w3, w4, e1, e2, e3, e4, k):
    """Thrust of each rotor, f_i = e_i k w_i^2 (N)."""
    return e1 * k * w1 * w1, e2 * k * w2 * w2, e3 * k * w3 * w3, e4 * k * w4 * w4


def rotor_hub_positions(x, y, z, rotation, l, frame=PLUS):  # noqa: E741
    """Inertial positions of the four hubs: xi + B r_i (the paper's rotor traces)."""
    (b00, b01, _), (b10, b11, _), (b20, b21, _) = rotation
    hubs = []
    for dx, dy in ROTOR_DIRECTIONS_X if frame == X else ROTOR_DIRECTIONS:
        rx, ry = dx * l, dy * l
        hubs.append((x + b00 * rx + b01 * ry, y + b10 * rx + b11 * ry, z + b20 * rx + b21 * ry))
    return tuple(hubs)
