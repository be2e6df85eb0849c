"""mavlink_gateway.fmu's variable table: quad.fmu's outputs in, its inputs out, under the same names.

It travels inside the gateway FMU (the slave registers it in table order; value references are
positions), and is written out as modelDescription.xml by quadfmu's builder (build.py).
"""

from __future__ import annotations

from quadfmu.fmu.variables import QUAD_VARIABLES, Var

from ..geo import PX4_SITL_HOME


def _quad(name: str) -> Var:
    return next(v for v in QUAD_VARIABLES if v.name == name)


def _fixed(name, unit, start, description, type_="Real") -> Var:
    return Var(name, type_, "parameter", "fixed", unit, start, description)


def _out(name, description, type_) -> Var:
    return Var(name, type_, "output", "discrete", None, None, description)


def _mirror(name: str, causality: str) -> Var:
    """A gateway variable connected to quad.fmu's variable of the same name."""
    v = _quad(name)
    start = v.start if causality == "input" else None
    if causality == "input" and start is None:
        start = {"landed": True, "saturated": False, "qw": 1.0}.get(name, 0.0)
    variability = "discrete" if v.type != "Real" else "continuous"
    return Var(name, v.type, causality, variability, v.unit, start, f"quad.fmu's {name}: {v.description}")


# Gateway inputs are quad.fmu outputs, gateway outputs are quad.fmu inputs: connect by name.
GATEWAY_STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "qw", "qx", "qy", "qz",
                 "thrust", "omega1_out", "omega2_out", "omega3_out", "omega4_out", "landed", "saturated")
GATEWAY_COMMANDS = ("mode", "omega1", "omega2", "omega3", "omega4", "phi_ref", "theta_ref", "psi_ref",
                    "thrust_ref", "x_ref", "y_ref", "z_ref")

GATEWAY_VARIABLES: tuple[Var, ...] = (
    _fixed("sysid", None, 1, "MAVLink system id of the vehicle (1..255)", "Integer"),
    _fixed("links", None, "udpout:127.0.0.1:14550,udpout:127.0.0.1:14540",
           "MAVLink links, comma-separated pymavlink-style connection strings (udpout:, udpin:, tcp:, tcpin:)",
           "String"),
    _fixed("home_lat", "deg", PX4_SITL_HOME.lat, "home latitude (WGS84)"),
    _fixed("home_lon", "deg", PX4_SITL_HOME.lon, "home longitude (WGS84)"),
    _fixed("home_alt", "m", PX4_SITL_HOME.alt, "home altitude (AMSL)"),
    _fixed("signing_key", None, "", "MAVLink 2 signing key, 64 hex digits; empty: no signing", "String"),
    _fixed("io_budget", "s", 0.002, "wall-clock time doStep may spend reading sockets"),
    _fixed("m", "kg", _quad("m").start, "quad.fmu's mass (for thrust scaling; keep equal to quad.fmu's)"),
    _fixed("g", "m/s2", _quad("g").start, "quad.fmu's gravity (keep equal to quad.fmu's)"),
    _fixed("k", "N.s2", _quad("k").start, "quad.fmu's thrust coefficient (keep equal to quad.fmu's)"),
    _fixed("omega_max", "rad/s", _quad("omega_max").start,
           "quad.fmu's rotor speed limit (keep equal to quad.fmu's)"),
    *(_mirror(name, "input") for name in GATEWAY_STATE),
    *(_mirror(name, "output") for name in GATEWAY_COMMANDS),
    _out("armed", "the vehicle is armed", "Boolean"),
    _out("custom_mode", "MAVLink custom_mode of the current flight mode (see AVAILABLE_MODES)", "Integer"),
    _out("messages_received", "MAVLink messages received and accepted so far", "Integer"),
    _out("messages_rejected", "datagrams rejected so far (malformed, unsigned or replayed)", "Integer"),
)
