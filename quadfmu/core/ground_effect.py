"""Ground effect: more thrust from a rotor close to the ground (Cheeseman and Bennett 1955).

A rotor at height z over a ground plane, in the method of images, gives
    T_IGE / T_OGE = 1 / (1 - (R / (4 z))^2)
with R the rotor radius. The closed form diverges at z = R/4 and was compared with experiment
down to about z = R/2, so below z/R = 0.5 the gain is held at its value there, 4/3.
"""

from __future__ import annotations

from .backend import SCALAR

MIN_HEIGHT_RATIO = 0.5  # z/R below which the gain is held (Cheeseman-Bennett's range of validity)


def ground_effect_gain(rotor_height, rotor_radius, xm=SCALAR):
    """Thrust gain of a rotor of radius R whose plane is rotor_height above the ground (floats or arrays)."""
    ratio = xm.maximum(rotor_height / rotor_radius, MIN_HEIGHT_RATIO)
    return 1.0 / (1.0 - 1.0 / (16.0 * ratio * ratio))
