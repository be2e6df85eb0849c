"""`--wind` and `--turbulence`: the air quad.fmu flies in, as FMU start values (docs/air.md).

MAVLink speaks NED, so `--wind N,E,D` is the air's velocity in m/s north, east, down (a wind
*from* the west at 5 m/s is `--wind 0,5,0`); quad.fmu takes it in ENU as wind_x = E,
wind_y = N, wind_z = -D. `--turbulence SIGMA[,SIGMA_Z]` adds Dryden turbulence (m/s); SIGMA_Z
defaults to SIGMA * 0.53, MIL-F-8785C's low-altitude ratio sigma_w / sigma_u at 10 m. The
frozen turbulence travels with the mean wind (turbulence_airspeed = horizontal wind speed, at
least 1 m/s). Wind acts through drag only, so either option switches on the drag of a small
quadrotor (DRAG, the values of scenarios/air/wind_hover.toml); the FMU parameters stay tunable
from the ground station (PARAM_SET).
"""

from __future__ import annotations

import argparse
import math

DRAG = {"rotor_drag": 8e-5, "drag_area_x": 0.012, "drag_area_y": 0.012, "drag_area_z": 0.03}
SIGMA_Z_RATIO = 0.53  # MIL-F-8785C: sigma_w / sigma_u = (0.177 + 0.000823 h)^0.4 at h = 33 ft
MAX_WIND = 50.0  # m/s per axis: beyond any quadrotor's flight envelope


def _numbers(text: str, what: str, count: tuple[int, ...]) -> list[float]:
    parts = text.split(",")
    if len(parts) not in count:
        shape = {(3,): "N,E,D", (1, 2): "SIGMA or SIGMA,SIGMA_Z"}[count]
        raise argparse.ArgumentTypeError(f"{what} {text!r} must be {shape} (m/s)")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} {text!r}: comma-separated numbers expected") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} {text!r}: every number must be finite")
    return values


def parse_wind(text: str) -> tuple[float, float, float]:
    """N,E,D in m/s (the air's velocity, NED)."""
    north, east, down = _numbers(text, "wind", (3,))
    if max(abs(north), abs(east), abs(down)) > MAX_WIND:
        raise argparse.ArgumentTypeError(f"wind {text!r}: each component must be within +-{MAX_WIND:g} m/s")
    return north, east, down


def parse_turbulence(text: str) -> tuple[float, float]:
    """SIGMA[,SIGMA_Z] in m/s, both >= 0."""
    values = _numbers(text, "turbulence", (1, 2))
    sigma = values[0]
    sigma_z = values[1] if len(values) == 2 else SIGMA_Z_RATIO * sigma
    if sigma < 0 or sigma_z < 0 or max(sigma, sigma_z) > MAX_WIND:
        raise argparse.ArgumentTypeError(f"turbulence {text!r}: intensities must be in [0, {MAX_WIND:g}] m/s")
    return sigma, sigma_z


def air_start_values(wind: tuple[float, float, float] | None, turbulence: tuple[float, float] | None) -> dict:
    """quad.fmu start values for the options (empty without them: the vacuum, as before)."""
    if wind is None and turbulence is None:
        return {}
    north, east, down = wind or (0.0, 0.0, 0.0)
    values = {**DRAG, "wind_x": east, "wind_y": north, "wind_z": -down}
    if turbulence is not None:
        values.update(turbulence_intensity=turbulence[0], turbulence_intensity_z=turbulence[1],
                      turbulence_airspeed=max(1.0, math.hypot(north, east)))
    return values
