"""Missions: QGroundControl `.plan` files, or the same items written inline in a campaign file.

A plan's `mission.items` are SimpleItems: `command` (22 takeoff, 16 waypoint, 19 loiter time,
21 land, 20 return to launch, 178 change speed), `params` [p1..p7] with latitude, longitude and
altitude in p5..p7, and `frame` (3: altitude relative to home, 0: above mean sea level, 2: no
position). `plannedHomePosition` [lat, lon, alt AMSL] is where the vehicle starts. Positions an
item leaves empty (null or 0, as QGroundControl writes for a takeoff "here") are the previous
item's: an autopilot flies a takeoff item with latitude 0 towards 0 N 0 E.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pymap3d

TAKEOFF, WAYPOINT, LOITER_TIME, RTL, LAND, CHANGE_SPEED = 22, 16, 19, 20, 21, 178
COMMANDS = {TAKEOFF: "takeoff", WAYPOINT: "waypoint", LOITER_TIME: "loiter time", RTL: "return to launch",
            LAND: "land", CHANGE_SPEED: "change speed"}
POSITIONED = (TAKEOFF, WAYPOINT, LOITER_TIME, LAND)
FRAME_AMSL, FRAME_MISSION, FRAME_RELATIVE = 0, 2, 3


class PlanError(ValueError):
    """A mission that cannot be flown as given; the message names the bad value."""


@dataclass(frozen=True)
class Item:
    command: int
    params: tuple[float, float, float, float]  # p1..p4 (NaN: the autopilot's default)
    lat: float
    lon: float
    alt: float  # m above home (relative frame); 0 for items without a position


@dataclass(frozen=True)
class Mission:
    home: tuple[float, float, float]  # lat, lon (deg), alt (m AMSL)
    items: tuple[Item, ...]

    def to_dict(self) -> dict:
        return {"home": list(self.home), "items": [{"command": i.command, "params": list(i.params), "lat": i.lat,
                                                    "lon": i.lon, "alt": i.alt} for i in self.items]}

    @staticmethod
    def from_dict(data: dict) -> Mission:
        return Mission(tuple(data["home"]), tuple(Item(d["command"], tuple(d["params"]), d["lat"], d["lon"], d["alt"])
                                                  for d in data["items"]))

    def local(self, lat: float, lon: float) -> tuple[float, float]:
        """(north, east) in m from home."""
        n, e, _ = pymap3d.geodetic2ned(lat, lon, self.home[2], *self.home)
        return float(n), float(e)

    def path(self) -> list[tuple[float, float, float]]:
        """The planned path (north, east, up) from home through each positioned item; RTL goes home."""
        points = [(0.0, 0.0, 0.0)]
        for item in self.items:
            if item.command in POSITIONED:
                n, e = self.local(item.lat, item.lon)
                points.append((n, e, 0.0 if item.command == LAND else item.alt))
            elif item.command == RTL:
                points.append((0.0, 0.0, 0.0))
        return points

    def landing_point(self) -> tuple[float, float]:
        """(north, east) where the mission ends on the ground: its last land item, or home after RTL."""
        for item in reversed(self.items):
            if item.command == LAND:
                return self.local(item.lat, item.lon)
            if item.command == RTL:
                return 0.0, 0.0
        raise PlanError("the mission neither lands nor returns to launch: it has no item with command 21 or 20")


def _number(value, where: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PlanError(f"{where}: {value!r} is not a number")
    return float(value)


def _home(value, where: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise PlanError(f"{where}: expected [lat, lon, alt], got {value!r}")
    lat, lon, alt = (_number(v, where) for v in value)
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and -1000 <= alt <= 11000):
        raise PlanError(f"{where}: {list(value)!r} is not a position (lat -90..90, lon -180..180, alt -1000..11000 m)")
    return lat, lon, alt


def mission_from_items(home, raw_items: list, where: str) -> Mission:
    """A mission from plan-style items (dicts with command, params, frame) and a home [lat, lon, alt]."""
    home = _home(home, f"{where}: home")
    if not isinstance(raw_items, list) or not raw_items:
        raise PlanError(f"{where}: the mission has no items")
    items = []
    lat, lon = home[0], home[1]
    for number, raw in enumerate(raw_items):
        at = f"{where}: item {number}"
        if not isinstance(raw, dict):
            raise PlanError(f"{at}: expected a table/object, got {raw!r}")
        if raw.get("type", "SimpleItem") != "SimpleItem":
            raise PlanError(f"{at}: {raw.get('type')!r} items (surveys, corridor scans) are not supported; "
                            f"only SimpleItem")
        command = raw.get("command")
        if command not in COMMANDS:
            raise PlanError(f"{at}: command {command!r} is not supported (known: "
                            f"{', '.join(f'{c} {n}' for c, n in COMMANDS.items())})")
        params = raw.get("params", [])
        if not isinstance(params, list) or len(params) != 7:
            raise PlanError(f"{at}: params must be a list of 7 numbers, got {params!r}")
        p = [_number(v, f"{at}: params") for v in params]
        frame = raw.get("frame", FRAME_RELATIVE if command in POSITIONED else FRAME_MISSION)
        alt = 0.0
        if command in POSITIONED:
            if frame not in (FRAME_RELATIVE, FRAME_AMSL):
                raise PlanError(f"{at}: frame {frame!r} is not supported for a {COMMANDS[command]} item "
                                f"(3: relative altitude, 0: AMSL)")
            if math.isfinite(p[4]) and math.isfinite(p[5]) and (p[4], p[5]) != (0.0, 0.0):
                lat, lon = p[4], p[5]
                if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                    raise PlanError(f"{at}: latitude/longitude {lat!r}, {lon!r} out of range")
            alt = p[6] if math.isfinite(p[6]) else 0.0
            if frame == FRAME_AMSL:
                alt -= home[2]
            if command == LAND:
                alt = 0.0
            elif not 0.0 < alt <= 1000.0:
                raise PlanError(f"{at}: altitude {alt!r} m above home must be in (0, 1000]")
        items.append(Item(command, tuple(p[:4]), lat, lon, alt))
    mission = Mission(home, tuple(items))
    if items[0].command != TAKEOFF:
        raise PlanError(f"{where}: the first item must be a takeoff (command 22), not command {items[0].command}")
    mission.landing_point()
    return mission


def read_plan(path: Path | str) -> Mission:
    """The mission of a QGroundControl .plan file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise PlanError(f"plan {str(path)!r}: {error}") from None
    except json.JSONDecodeError as error:
        raise PlanError(f"plan {str(path)!r} is not JSON: {error}") from None
    mission = data.get("mission") if isinstance(data, dict) else None
    if not isinstance(mission, dict) or "items" not in mission:
        raise PlanError(f"plan {str(path)!r} has no mission.items (is it a QGroundControl .plan?)")
    if "plannedHomePosition" not in mission:
        raise PlanError(f"plan {str(path)!r} has no mission.plannedHomePosition")
    return mission_from_items(mission["plannedHomePosition"], mission["items"], f"plan {str(path)!r}")
