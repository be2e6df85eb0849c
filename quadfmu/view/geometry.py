"""The vehicle as the page draws it, from its FMU parameters (a preset or a scenario's start values).

Positions are body FLU in metres; `spin` is +1 for a rotor turning clockwise seen from above.
"""

from __future__ import annotations

from quadfmu.core.params import Params
from quadfmu.core.rotors import FRAMES, ROTOR_DIRECTIONS, ROTOR_DIRECTIONS_X, X

DEFAULTS = Params()
# Without a rotor radius in the parameters: half the arm (neighbouring hubs are l * sqrt(2) apart in
# either frame, so the discs keep clear of each other and of the body).
ROTOR_RADIUS_SHARE = 0.5


def vehicle_geometry(parameters: dict | None = None, name: str = "") -> dict:
    """What the page needs to draw one vehicle: arm length, frame, rotors, speed scale."""
    p = parameters or {}
    arm = float(p.get("l", DEFAULTS.l))
    frame = int(p.get("frame", DEFAULTS.frame))
    spin = int(p.get("spin_direction", DEFAULTS.spin_direction))
    radius = float(p.get("rotor_radius", 0.0)) or ROTOR_RADIUS_SHARE * arm
    directions = ROTOR_DIRECTIONS_X if frame == X else ROTOR_DIRECTIONS
    rotors = [{"x": arm * dx, "y": arm * dy, "spin": spin if i % 2 == 0 else -spin}
              for i, (dx, dy) in enumerate(directions)]
    return {"name": name, "arm": arm, "frame": FRAMES.get(frame, "plus"), "rotor_radius": radius, "rotors": rotors,
            "omega_max": float(p.get("omega_max", DEFAULTS.omega_max))}


def preset_geometry(preset: str) -> dict:
    """The geometry of a shipped vehicle preset (quadfmu.vehicles)."""
    from quadfmu.vehicles import preset as preset_values

    return vehicle_geometry(preset_values(preset), preset)
