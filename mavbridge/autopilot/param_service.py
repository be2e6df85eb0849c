"""The MAVLink parameter protocol over quad.fmu's parameters plus a few of the bridge's own.

Every FMU parameter is a MAVLink parameter named QUAD_ + its FMU name in capitals (QUAD_KP,
QUAD_IXX, QUAD_OMEGA_MAX; two long ones are shortened, see SHORT_NAMES), sent as REAL32.
Capitals because ground stations assume them (MAVProxy upper-cases what you type). Setting a tunable FMU parameter
is handed to the host, which validates it and applies it to the running FMU; only then is the
PARAM_VALUE answer sent, with the new value or, when rejected, the old one. Fixed parameters are
read-only. The bridge's own parameters (upper case, PX4's names) shape the flight modes.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from ..contract import FmuParameter, ParamResult
from ..wire.dialect import mavlink as M

MAX_NAME = 16
FMU_PREFIX = "QUAD_"
SHORT_NAMES = {"control_start_time": "CTRL_START", "ground_contact": "GND_CONTACT"}
LIST_BURST = 16  # PARAM_VALUEs of a list sent per update

# What a PARAM_SET may make of an FMU parameter (docs/robustness.md): the FMU accepts any positive
# mass, the bridge only masses a quadcopter can have. Ranges are generous (toy to heavy-lift);
# a parameter not listed only needs a finite value the FMU accepts.
PLAUSIBLE = {
    "m": (0.01, 100.0), "g": (0.0, 30.0), "l": (0.01, 5.0), "k": (1e-10, 1e-2), "b": (1e-12, 1e-3),
    "Ixx": (1e-7, 10.0), "Iyy": (1e-7, 10.0), "Izz": (1e-7, 10.0), "omega_max": (10.0, 1e5),
    "kp": (0.0, 1e3), "ki": (0.0, 1e3), "kd": (0.0, 1e3), "i_limit": (0.0, 100.0),
    "kp_xy": (0.0, 100.0), "kd_xy": (0.0, 100.0), "kp_z": (0.0, 100.0), "kd_z": (0.0, 100.0),
    "max_tilt": (0.01, 1.5), "control_start_time": (0.0, 1e6),
}
INT32 = (-(2**31), 2**31 - 1)


def lift_problem(m: float, g: float, k: float, omega_max: float) -> str:
    """Why the rotors cannot carry the weight ("" if they can)."""
    weight, thrust = m * g, 4.0 * k * omega_max**2
    return f"cannot lift: weight {weight:.3g} N > max thrust {thrust:.3g} N" if weight >= thrust else ""


@dataclass(frozen=True)
class BridgeParameter:
    name: str
    default: float
    minimum: float
    maximum: float
    unit: str
    description: str


BRIDGE_PARAMETERS = (
    BridgeParameter("MIS_TAKEOFF_ALT", 2.5, 0.5, 100.0, "m", "NAV_TAKEOFF altitude above home when param7 is NaN"),
    BridgeParameter("MPC_TKO_SPEED", 1.5, 0.1, 5.0, "m/s", "climb rate of TAKEOFF"),
    BridgeParameter("MPC_LAND_SPEED", 0.7, 0.1, 3.0, "m/s", "descent rate of LAND"),
    BridgeParameter("COM_OF_LOSS_T", 0.5, 0.1, 60.0, "s", "offboard setpoints older than this -> POSITION hold"),
    BridgeParameter("COM_DL_LOSS_T", 5.0, 1.0, 300.0, "s", "no GCS heartbeat for this long while flying -> LAND"),
    BridgeParameter("COM_RC_LOSS_T", 0.5, 0.1, 60.0, "s", "sticks older than this: centred; in STABILIZED -> POSITION"),
    BridgeParameter("MPC_MAN_TILT_MAX", 35.0, 5.0, 60.0, "deg", "STABILIZED: tilt at full stick"),
    BridgeParameter("MPC_VEL_MANUAL", 5.0, 0.5, 20.0, "m/s", "POSITION: horizontal speed at full stick"),
    BridgeParameter("MPC_Z_VEL_MAX_UP", 2.0, 0.1, 10.0, "m/s", "POSITION: vertical speed at full stick"),
    BridgeParameter("MPC_MAN_Y_MAX", 150.0, 10.0, 400.0, "deg/s", "STABILIZED/POSITION: yaw rate at full stick"),
)


def mavlink_name(fmu_name: str) -> str:
    """The MAVLink param_id of an FMU parameter (cut to 16 characters if no short name is known)."""
    return (FMU_PREFIX + SHORT_NAMES.get(fmu_name, fmu_name).upper())[:MAX_NAME]


def _unique(names: list[str]) -> list[str]:
    """Make cut names unique by replacing their tail with a number."""
    out, seen = [], set()
    for name in names:
        candidate, n = name, 1
        while candidate in seen:
            tail = str(n)
            candidate, n = name[:MAX_NAME - len(tail)] + tail, n + 1
        seen.add(candidate)
        out.append(candidate)
    return out


@dataclass
class _Entry:
    name: str  # MAVLink param_id
    fmu_name: str | None  # None: a bridge parameter
    value: float
    tunable: bool
    minimum: float = -math.inf
    maximum: float = math.inf
    type: str = "Real"  # the FMU variable's type (Integer, Boolean: sent as REAL32 too)


class ParamService:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET, answered through `send`."""

    def __init__(self, fmu_parameters: Iterable[FmuParameter], send: Callable, notify: Callable,
                 bridge_parameters: Iterable[BridgeParameter] = BRIDGE_PARAMETERS) -> None:
        self.send = send  # send(message)
        self.notify = notify  # notify(severity, text)
        self.entries: list[_Entry] = []
        fmu_parameters = list(fmu_parameters)
        names = _unique([mavlink_name(p.name) for p in fmu_parameters])
        for name, p in zip(names, fmu_parameters):
            low, high = PLAUSIBLE.get(p.name, (-math.inf, math.inf))
            self.entries.append(_Entry(name, p.name, float(p.value), p.tunable, low, high, p.type))
        for b in bridge_parameters:
            self.entries.append(_Entry(b.name, None, float(b.default), True, b.minimum, b.maximum))
        self.index = {e.name: i for i, e in enumerate(self.entries)}
        self.fmu_index = {e.fmu_name: i for i, e in enumerate(self.entries) if e.fmu_name}
        if len(self.index) != len(self.entries):
            raise ValueError("duplicate MAVLink parameter names")
        self._list: deque[int] = deque()
        self._changes: dict[str, float] = {}  # FMU name -> value, for the host

    # --- values -------------------------------------------------------------------------
    def value(self, name: str) -> float:
        """A parameter's current value by MAVLink or FMU name."""
        i = self.index.get(name, self.fmu_index.get(name))
        if i is None:
            raise KeyError(name)
        return self.entries[i].value

    def fmu_value(self, fmu_name: str, default: float) -> float:
        i = self.fmu_index.get(fmu_name)
        return default if i is None else self.entries[i].value

    # --- protocol -----------------------------------------------------------------------
    def handle(self, msg) -> None:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            self._list = deque(range(len(self.entries)))
        elif t == "PARAM_REQUEST_READ":
            self._read(msg)
        elif t == "PARAM_SET":
            self._set(msg)

    def pump(self, burst: int = LIST_BURST) -> None:
        """Send the next few PARAM_VALUEs of a list in progress."""
        for _ in range(min(burst, len(self._list))):
            self._send_value(self._list.popleft())

    def take_fmu_changes(self) -> list[tuple[str, float]]:
        changes = list(self._changes.items())
        self._changes.clear()
        return changes

    def applied(self, results: Iterable[ParamResult]) -> None:
        """The host's answer to take_fmu_changes(): answer each PARAM_SET."""
        for r in results:
            i = self.fmu_index.get(r.name)
            if i is None:
                continue
            self.entries[i].value = float(r.value)
            if not r.accepted:
                self.notify(M.MAV_SEVERITY_WARNING, f"{self.entries[i].name} rejected: {r.reason}")
            self._send_value(i)

    # --- internals ----------------------------------------------------------------------
    def _send_value(self, i: int) -> None:
        e = self.entries[i]
        self.send(M.MAVLink_param_value_message(e.name.encode(), e.value, M.MAV_PARAM_TYPE_REAL32,
                                                len(self.entries), i))

    def _error(self, msg, index: int, error: int) -> None:
        self.send(M.MAVLink_param_error_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                str(msg.param_id).encode()[:MAX_NAME], index, error))

    def _lookup(self, param_id) -> int | None:
        return self.index.get(str(param_id).rstrip("\x00"))

    def _read(self, msg) -> None:
        index = int(msg.param_index)
        i = index if 0 <= index < len(self.entries) else (self._lookup(msg.param_id) if index < 0 else None)
        if i is None:
            self._error(msg, index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        self._send_value(i)

    def _set(self, msg) -> None:
        i = self._lookup(msg.param_id)
        if i is None:
            self._error(msg, -1, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        e = self.entries[i]
        value = float(msg.param_value)
        reason = self._refusal(e, value, int(msg.param_type))
        if reason:
            self.notify(M.MAV_SEVERITY_WARNING, f"{e.name} rejected: {reason}")
            self._send_value(i)  # the old value
            return
        if e.fmu_name is None:
            e.value = value
            self._send_value(i)
        else:
            self._changes[e.fmu_name] = value  # answered once the host has applied it

    def _refusal(self, e: _Entry, value: float, param_type: int) -> str:
        """Why PARAM_SET `e = value` is refused ("" if it is not)."""
        if param_type not in (0, M.MAV_PARAM_TYPE_REAL32):  # 0: a client that leaves it unset
            return f"type {param_type}, this parameter is REAL32"
        if not math.isfinite(value):
            return f"value {value} is not finite"
        if not e.tunable:
            return "fixed after initialisation"
        if e.type == "Integer" and not (value == int(value) and INT32[0] <= value <= INT32[1]):
            return f"{value:g} is not a 32-bit integer"
        if e.type == "Boolean" and value not in (0.0, 1.0):
            return f"{value:g} is not 0 or 1"
        if not e.minimum <= value <= e.maximum:
            return f"{value:g} outside [{e.minimum:g}, {e.maximum:g}]"
        if e.fmu_name in ("m", "g", "k", "omega_max"):
            now = {n: self.fmu_value(n, math.nan) for n in ("m", "g", "k", "omega_max")}
            return lift_problem(**{**now, e.fmu_name: value}) if all(map(math.isfinite, now.values())) else ""
        return ""
