"""The mixer: collective thrust and body torques -> squared rotor speeds (paper eq. 39-40).

Corrected eq. 40 (erratum 6): gamma = T/(4k) + (j1, j2, -j1, -j2)/(2kl) + (j3, -j3, j3, -j3)/(4b).
"""

from __future__ import annotations

import math

from .backend import SCALAR
from .rotors import X


def squared_speeds_for_wrench(thrust, tau_x, tau_y, tau_z, k, l, b, frame=1, spin=1):  # noqa: E741
    """Solve eq. 39 exactly for gamma_i = w_i^2 (may be negative: see rotor_speeds_for_wrench).

    The inverse of rotors.wrench_from_squared_speeds for the frame and spin direction.
    """
    base = thrust / (4.0 * k)
    yaw = spin * tau_z / (4.0 * b)
    if frame == X:
        # The X columns (1, 1, -1, -1) and (-1, 1, 1, -1) are orthogonal: each inverts alone.
        roll = tau_x / (4.0 * k * l * math.sqrt(0.5))
        pitch = tau_y / (4.0 * k * l * math.sqrt(0.5))
        return (base + roll - pitch + yaw, base + roll + pitch - yaw,
                base - roll + pitch + yaw, base - roll - pitch - yaw)
    roll = tau_x / (2.0 * k * l)
    pitch = tau_y / (2.0 * k * l)
    return base + roll + yaw, base + pitch - yaw, base - roll + yaw, base - pitch - yaw


def rotor_speeds_for_wrench(thrust, tau_x, tau_y, tau_z, k, l, b, omega_max, xm=SCALAR, frame=1, spin=1):  # noqa: E741
    """Rotor speeds realising the wrench, each clamped to [0, omega_max] before the root.

    Returns (w1, w2, w3, w4, saturated): a negative gamma never reaches sqrt.
    """
    g1, g2, g3, g4 = squared_speeds_for_wrench(thrust, tau_x, tau_y, tau_z, k, l, b, frame, spin)
    gmax = omega_max * omega_max
    clip = xm.clip
    c1, c2, c3, c4 = clip(g1, 0.0, gmax), clip(g2, 0.0, gmax), clip(g3, 0.0, gmax), clip(g4, 0.0, gmax)
    saturated = (c1 != g1) | (c2 != g2) | (c3 != g3) | (c4 != g4)
    return xm.sqrt(c1), xm.sqrt(c2), xm.sqrt(c3), xm.sqrt(c4), saturated
