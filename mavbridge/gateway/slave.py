"""mavlink_gateway.fmu's slave: mavbridge's MAVLink services as an FMI 2.0 Co-Simulation FMU.

Its inputs are quad.fmu's outputs and its outputs quad.fmu's inputs (same names), so any FMI
host that wires the two flies the quad from a ground station. A thin adapter: the Autopilot and
Station are mavbridge's own. Each doStep reads what the links hold (non-blocking, at most
`io_budget` of wall time), lets the autopilot turn the vehicle state into quad.fmu's inputs and
sends the telemetry that is due; all of it on simulation time.

FMU state: the MAVLink side is the outside world. A rollback (fmi2SetFMUstate) restores the
gateway's variables, never the autopilot's session: commands a ground station had acknowledged
stay in effect and nothing is sent twice.
"""

from __future__ import annotations

import socket

from quadfmu.fmu.adapter import TableSlave

from ..autopilot.core import Autopilot, AutopilotConfig
from ..autopilot.station import Station
from ..contract import FmuParameter, ParamResult
from ..geo import Home
from ..wire.codec import parse_signing_key
from ..wire.link import parse_endpoint
from .variables import GATEWAY_COMMANDS, GATEWAY_STATE, GATEWAY_VARIABLES

# quad.fmu parameters the gateway mirrors, read-only: FMI cannot tune another FMU's parameters.
MIRRORED = ("m", "g", "k", "omega_max")
PREFLIGHT_TIMEOUT = 0.5  # s to reach a tcp server at initialisation


class GatewaySlave(TableSlave):
    """MAVLink gateway: a ground station flies quad.fmu inside any FMI co-simulation."""

    VARIABLES = GATEWAY_VARIABLES
    MODEL_NAME = "mavlink_gateway"
    description = "MAVLink 2 gateway: quad.fmu's outputs in, its inputs out, ground stations on UDP/TCP"
    author = "quadfmu"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.start_time = 0.0
        self.station: Station | None = None
        self.fault = ""

    # --- lifecycle ----------------------------------------------------------------------
    def initialise(self) -> None:
        self.close()  # a host that initialises twice must not leave the first sockets open
        try:
            self.station = self._open()
            self.fault = ""
            self._publish(self.station.autopilot.update(self._state(), self.start_time).inputs)
            self.station.flush()
        except (ValueError, OSError) as error:
            self.station = None
            self.fault = f"invalid gateway setup: {error}"
            self.log_error(self.fault)

    def _open(self) -> Station:
        v = self.values
        sysid = int(v["sysid"])
        if not 1 <= sysid <= 255:
            raise ValueError(f"sysid {sysid} out of range 1..255")
        key = parse_signing_key(v["signing_key"]) if str(v["signing_key"]).strip() else None
        endpoints = [parse_endpoint(text) for text in str(v["links"]).split(",") if text.strip()]
        if not endpoints:
            raise ValueError(f"links {v['links']!r}: no connection string")
        for endpoint in endpoints:
            preflight(endpoint)
        if not v["io_budget"] >= 0.0:
            raise ValueError(f"io_budget {v['io_budget']!r} must be >= 0")
        config = AutopilotConfig(sysid=sysid, home=Home(float(v["home_lat"]), float(v["home_lon"]),
                                                        float(v["home_alt"])),
                                 uid=0x4741_5445_0000_0000 | sysid)
        parameters = [FmuParameter(name, "Real", False, float(v[name]), self.table[name].unit,
                                   self.table[name].description) for name in MIRRORED]
        autopilot = Autopilot(config, parameters, self._state())
        return Station(autopilot, [(e, None) for e in endpoints], key, link_id=sysid % 256)

    def step(self, current_time: float, step_size: float) -> bool:
        if self.station is None:
            self.log_error(self.fault or "doStep before initialisation")
            return False
        station = self.station
        autopilot = station.autopilot
        station.receive_all(current_time, current_time, float(self.values["io_budget"]))
        command = autopilot.update(self._state(), current_time)
        if command.parameters:
            autopilot.parameters_applied([
                ParamResult(name, False, float(self.values.get(name, value)),
                            "quad.fmu's parameters cannot be set through an FMI connection")
                for name, value in command.parameters])
        self._publish(command.inputs)
        station.flush()
        return True

    def close(self) -> None:
        if self.station is not None:
            self.station.close()
            self.station = None

    # --- variables ----------------------------------------------------------------------
    def _state(self) -> dict:
        return {name: self.values[name] for name in GATEWAY_STATE}

    def _publish(self, inputs: dict) -> None:
        for name in GATEWAY_COMMANDS:
            value = inputs[name]
            self.values[name] = int(value) if name == "mode" else float(value)
        autopilot = self.station.autopilot
        counters = self.station.rx_counters()
        self.values["armed"] = bool(autopilot.armed)
        self.values["custom_mode"] = int(autopilot.mode.custom_mode)
        self.values["messages_received"] = int(counters.messages)
        self.values["messages_rejected"] = int(counters.rejected)

    # --- FMU state: variables only (see the module docstring) -----------------------------
    def model_state(self):
        return {"fault": self.fault, "start_time": self.start_time}

    def restore_model_state(self, state) -> None:
        self.fault = state["fault"]
        self.start_time = state["start_time"]


def preflight(endpoint) -> None:
    """Refuse what cannot work: non-network links, tcp servers that refuse, unroutable udp peers.

    Nothing is sent: a UDP connect() only asks the kernel for a route.
    """
    if endpoint.scheme == "mavutil":
        raise ValueError(f"link {endpoint.text!r}: the gateway speaks udpin/udpout/udpbcast/tcp/tcpin only")
    if endpoint.scheme == "tcp":
        try:
            socket.create_connection((endpoint.host, endpoint.port), timeout=PREFLIGHT_TIMEOUT).close()
        except OSError as error:
            raise OSError(f"link {endpoint.text!r}: cannot reach {endpoint.host}:{endpoint.port}: {error}") from None
    elif endpoint.scheme in ("udpout", "udpbcast"):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            if endpoint.scheme == "udpbcast":
                probe.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            try:
                probe.connect((endpoint.host, endpoint.port))
            except OSError as error:
                raise OSError(f"link {endpoint.text!r}: no route to {endpoint.host}: {error}") from None
