"""Local NED offsets -> geodetic coordinates around the home position (flat earth, WGS-84 radius).

Good to millimetres within a few kilometres of home, which is all a simulated quadrotor needs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from quadfmu.core.sensors import SensorConfig

EARTH_RADIUS = 6378137.0  # m, WGS-84 equatorial


class Home(NamedTuple):
    lat: float  # deg
    lon: float  # deg
    alt: float  # m above mean sea level


# PX4 SITL's default home (docs/fmu.md): quad.fmu's, defined once in its sensor configuration.
PX4_SITL_HOME = Home(SensorConfig.home_lat, SensorConfig.home_lon, SensorConfig.home_alt)


def ned_to_geodetic(north: float, east: float, down: float, home: Home) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m AMSL) of a point `north, east, down` metres from home."""
    lat = home.lat + math.degrees(north / EARTH_RADIUS)
    lon = home.lon + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(home.lat))))
    return lat, lon, home.alt - down
