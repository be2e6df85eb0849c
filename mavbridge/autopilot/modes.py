"""Flight modes: names, custom_mode numbers, standard modes and the HEARTBEAT base_mode flags.

custom_mode uses PX4's encoding (main mode << 16 | sub mode << 24), so clients that speak PX4's
modes (MAVSDK's offboard and hold, `DO_SET_MODE` with PX4 main/sub mode numbers) work with this
generic autopilot unchanged. Standard-modes clients find every mode in AVAILABLE_MODES.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..wire.dialect import mavlink as M

# PX4 main modes and AUTO sub modes (px4_custom_mode.h)
PX4_POSCTL, PX4_AUTO, PX4_OFFBOARD, PX4_STABILIZED = 3, 4, 6, 7
PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER, PX4_AUTO_LAND = 2, 3, 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 main/sub mode."""
    return (main << 16) | (sub << 24)


class FlightMode(NamedTuple):
    name: str
    custom_mode: int
    standard_mode: int
    base_flags: int  # MAV_MODE_FLAG bits besides CUSTOM_MODE_ENABLED and SAFETY_ARMED
    properties: int  # MAV_MODE_PROPERTY bits for AVAILABLE_MODES


_MANUAL = M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
_STAB = M.MAV_MODE_FLAG_STABILIZE_ENABLED
_GUIDED = M.MAV_MODE_FLAG_GUIDED_ENABLED
_AUTO = M.MAV_MODE_FLAG_AUTO_ENABLED

STABILIZED = FlightMode("STABILIZED", px4_custom_mode(PX4_STABILIZED), M.MAV_STANDARD_MODE_NON_STANDARD,
                  _MANUAL | _STAB, 0)
POSITION = FlightMode("POSITION", px4_custom_mode(PX4_POSCTL), M.MAV_STANDARD_MODE_POSITION_HOLD,
                _MANUAL | _STAB | _GUIDED, 0)
OFFBOARD = FlightMode("OFFBOARD", px4_custom_mode(PX4_OFFBOARD), M.MAV_STANDARD_MODE_NON_STANDARD,
                _AUTO | _STAB | _GUIDED, M.MAV_MODE_PROPERTY_ADVANCED)
TAKEOFF = FlightMode("TAKEOFF", px4_custom_mode(PX4_AUTO, PX4_AUTO_TAKEOFF), M.MAV_STANDARD_MODE_TAKEOFF,
               _AUTO | _STAB | _GUIDED, 0)
LAND = FlightMode("LAND", px4_custom_mode(PX4_AUTO, PX4_AUTO_LAND), M.MAV_STANDARD_MODE_LAND,
            _AUTO | _STAB | _GUIDED, 0)

MODES: tuple[FlightMode, ...] = (STABILIZED, POSITION, OFFBOARD, TAKEOFF, LAND)
BY_NAME = {m.name: m for m in MODES}
BY_CUSTOM_MODE = {m.custom_mode: m for m in MODES}
# PX4's AUTO_LOITER ("Hold", MAVSDK action.hold()) is our POSITION hold.
BY_CUSTOM_MODE.setdefault(px4_custom_mode(PX4_AUTO, PX4_AUTO_LOITER), POSITION)
BY_STANDARD_MODE = {m.standard_mode: m for m in MODES if m.standard_mode != M.MAV_STANDARD_MODE_NON_STANDARD}


def from_custom_mode(custom_mode: int) -> FlightMode | None:
    return BY_CUSTOM_MODE.get(int(custom_mode))


def from_standard_mode(standard_mode: float) -> FlightMode | None:
    if not math.isfinite(standard_mode) or standard_mode != int(standard_mode):
        return None
    return BY_STANDARD_MODE.get(int(standard_mode))


def from_do_set_mode(param1: float, param2: float, param3: float) -> FlightMode | None:
    """The mode MAV_CMD_DO_SET_MODE asks for, or None.

    param1 must carry MAV_MODE_FLAG_CUSTOM_MODE_ENABLED. param2 is either a mode's custom_mode
    (as HEARTBEAT and AVAILABLE_MODES show it) or, PX4 style, a main mode with param3 its sub mode.
    """
    for v in (param1, param2):
        if not math.isfinite(v) or v < 0 or v != int(v):
            return None
    if not int(param1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    main = int(param2)
    mode = BY_CUSTOM_MODE.get(main)
    if mode is not None:
        return mode
    sub = 0 if not math.isfinite(param3) or param3 < 0 or param3 != int(param3) else int(param3)
    if 0 < main < 256 and sub < 256:
        return BY_CUSTOM_MODE.get(px4_custom_mode(main, sub))
    return None


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT.base_mode for a mode and arming state."""
    flags = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mode.base_flags
    return flags | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
