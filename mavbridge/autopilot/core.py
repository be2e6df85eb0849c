"""The autopilot: MAVLink messages in, quad.fmu inputs and MAVLink messages out.

It owns no sockets and no FMU, and keeps no clock of its own: every call passes the simulation
time (and optionally a link time for the failsafe timeouts). The bridge feeds it decoded
messages with `handle`, calls `update` once per FMU step with the FMU's outputs and applies the
returned inputs and parameter changes, answers those with `parameters_applied`, and sends what
`take_outgoing` returns. mavlink_gateway.fmu (gateway/) reuses it unchanged.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from quadfmu.core.params import Params

from ..contract import FmuParameter, ParamResult
from ..geo import PX4_SITL_HOME, Home
from ..wire.dialect import mavlink as M
from . import failsafe, modes, telemetry
from .command_service import ACCEPTED, DENIED, CommandService, Outcome
from .flight import Guidance, Limits, Target
from .missions import MissionService
from .param_service import ParamService, lift_problem
from .setpoints import (
    PositionSetpoint,
    SetpointError,
    attitude_setpoint,
    position_setpoint,
    rotor_setpoint,
    sticks_from_manual_control,
    sticks_from_rc_override,
)

log = logging.getLogger(__name__)
DEFAULTS = Params()  # quad.fmu's defaults, for parameters the FMU does not report

CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
SW_VERSION = (0, 1, 0)
NOTICE_INTERVAL = 2.0  # s between STATUSTEXTs about rejected setpoints
FTP_ACK, FTP_NAK = 128, 129
FTP_ERR_UNKNOWN_COMMAND, FTP_ERR_FILE_NOT_FOUND = 7, 10
FTP_OPENS = (3, 4, 6, 11)  # ListDirectory, OpenFileRO, CreateFile, OpenFileWO
FTP_SESSION_END = (1, 2)  # TerminateSession, ResetSessions

# Outputs a state dict must hold (quad.fmu output names); ZERO_STATE stands in before the first step.
ZERO_STATE = {n: 0.0 for n in ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
                               "qx", "qy", "qz", "thrust", "omega1_out", "omega2_out", "omega3_out", "omega4_out")}
ZERO_STATE.update(qw=1.0, landed=True, saturated=False)


@dataclass
class AutopilotConfig:
    sysid: int = 1
    compid: int = M.MAV_COMP_ID_AUTOPILOT1
    home: Home = PX4_SITL_HOME
    uid: int = 0  # AUTOPILOT_VERSION.uid, unique per vehicle
    uid2: bytes = bytes(18)
    rates: dict | None = None  # message name -> Hz (telemetry.DEFAULT_RATES)
    initial_mode: modes.FlightMode = modes.POSITION


@dataclass
class FmuCommand:
    """What to apply to quad.fmu before its next step."""

    inputs: dict  # quad.fmu input name -> value
    parameters: list = field(default_factory=list)  # [(FMU parameter name, value)], host validates


class Autopilot:
    def __init__(self, config: AutopilotConfig, fmu_parameters: Iterable[FmuParameter],
                 state: dict | None = None) -> None:
        """`state`: the FMU's outputs before its first step, if known (so commands work at once)."""
        self.config = config
        self.sysid, self.compid, self.home = config.sysid, config.compid, config.home
        self._out: list = []
        self._statustext_id = 0  # of the last STATUSTEXT sent in chunks
        self.params = ParamService(fmu_parameters, self._send, self.notify)
        self.commands = CommandService(self, self._send, self.notify)
        self.missions = MissionService(self._send)
        self.schedule = telemetry.Schedule(config.rates)
        self.guidance = Guidance()
        self.watch = failsafe.LinkWatch()
        self.armed = False
        self.mode = self.intended_mode = config.initial_mode
        self.state: dict | None = state
        self.now_sim = 0.0
        self.now_link = 0.0
        self._last_update: float | None = None
        self._prev_velocity: tuple | None = None
        self.accel = (0.0, 0.0, 0.0)
        self.sticks = None
        self.setpoint = None
        self.fault = ""  # why the FMU state is invalid; "" when it is fine
        self.reboot_requested = False
        self.load = 0.0
        self.link_stats: dict = {}
        self.counters = {"setpoints_rejected": 0, "handler_errors": 0, "ignored": 0}
        self._last_notice = -math.inf
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "PARAM_REQUEST_LIST": self.params.handle,
            "PARAM_REQUEST_READ": self.params.handle,
            "PARAM_SET": self.params.handle,
            "MISSION_REQUEST_LIST": self.missions.handle,
            "MISSION_COUNT": self.missions.handle,
            "MISSION_CLEAR_ALL": self.missions.handle,
            "MISSION_REQUEST_INT": self.missions.handle,
            "MISSION_REQUEST": self.missions.handle,
            "MISSION_ITEM_INT": self.missions.handle,
            "MISSION_ITEM": self.missions.handle,
            "SET_MODE": self._on_set_mode,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "SET_ACTUATOR_CONTROL_TARGET": self._on_actuator_target,
            "MANUAL_CONTROL": self._on_manual_control,
            "RC_CHANNELS_OVERRIDE": self._on_rc_override,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
        }

    # ===== the interface the bridge (or the gateway FMU) uses ==================================
    def handle(self, msg, now_sim: float, now_link: float | None = None) -> None:
        """Consume one decoded message."""
        self.now_sim = now_sim
        self.now_link = now_sim if now_link is None else now_link
        if not self._addressed_to_us(msg):
            self.counters["ignored"] += 1
            return
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return
        try:
            handler(msg)
        except SetpointError as error:
            self.counters["setpoints_rejected"] += 1
            if self.now_link - self._last_notice >= NOTICE_INTERVAL:
                self._last_notice = self.now_link
                self.notify(M.MAV_SEVERITY_WARNING, f"setpoint rejected: {error}")
        except Exception:
            self.counters["handler_errors"] += 1
            log.debug("%s handler failed; message dropped and counted", msg.get_type(), exc_info=True)

    def update(self, state: dict, now_sim: float, now_link: float | None = None) -> FmuCommand:
        """The FMU outputs at `now_sim` -> the inputs for the step from `now_sim` on."""
        self.now_sim = now_sim
        self.now_link = now_sim if now_link is None else now_link
        dt = 0.0 if self._last_update is None else max(now_sim - self._last_update, 0.0)
        self._last_update = now_sim
        self.state = state
        self._estimate_acceleration(state, dt)
        flying = self.armed and not state["landed"]
        action = failsafe.check(self.mode, flying, self.watch, self.now_link, self.params.value("COM_OF_LOSS_T"),
                                self.params.value("COM_DL_LOSS_T"), self.params.value("COM_RC_LOSS_T"))
        if action is not None:
            mode, reason = action
            self.notify(M.MAV_SEVERITY_CRITICAL, f"Failsafe: {reason}")
            self._switch(mode, failsafe=True)
        limits = self.limits()
        sticks = self.sticks if self.watch.fresh(self.watch.sticks, self.now_link,
                                                 self.params.value("COM_RC_LOSS_T")) else None
        inputs, events = self.guidance.inputs(self.mode, self.armed, state, now_sim, dt, sticks, self.setpoint,
                                              limits)
        if "takeoff_done" in events:
            t = self.guidance.takeoff
            self.notify(M.MAV_SEVERITY_INFO, f"Takeoff complete at {t.z:.1f} m: POSITION")
            self._switch(modes.POSITION, hold=Target(t.x, t.y, t.z, t.psi))
        if "landed" in events:
            self.notify(M.MAV_SEVERITY_INFO, "Landed: disarmed")
            self._switch(modes.POSITION)
            self._set_armed(False)
        if events:
            inputs, _ = self.guidance.inputs(self.mode, self.armed, state, now_sim, 0.0, sticks, self.setpoint, limits)
        self.params.pump()
        ctx = self._context()
        for name in self.schedule.due(now_sim):
            try:
                self._out.append(telemetry.build(name, state, ctx))
            except Exception:
                self.counters["handler_errors"] += 1
                log.debug("telemetry %s not built; skipped and counted", name, exc_info=True)
        return FmuCommand(inputs, self.params.take_fmu_changes())

    def parameters_applied(self, results: Iterable[ParamResult]) -> None:
        self.params.applied(results)

    def take_outgoing(self) -> list:
        out, self._out = self._out, []
        return out

    def fmu_fault(self, reason: str) -> None:
        """The FMU could not step: disarm, refuse arming until a reboot."""
        first = not self.fault
        self.fault = reason or "FMU step failed"
        if self.armed:
            self._set_armed(False)
        if first:
            self.notify(M.MAV_SEVERITY_CRITICAL, f"FMU: {self.fault}")
            self._announce()

    def fmu_reset(self) -> None:
        """The host has re-created the FMU instance (after a reboot request)."""
        self.fault = ""
        self.reboot_requested = False
        self.guidance = Guidance()
        self.setpoint = None
        self._switch(self.config.initial_mode)
        self.notify(M.MAV_SEVERITY_INFO, "FMU reset: vehicle back at home")
        self._announce()

    def notify(self, severity: int, text: str) -> None:
        """One STATUSTEXT, or several chunks of one (the MAVLink way: same id, chunk_seq 0, 1, ...)."""
        chunks = telemetry.statustext_chunks(text)
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % 65535 + 1
        for seq, chunk in enumerate(chunks):
            self._send(M.MAVLink_statustext_message(severity, chunk, self._statustext_id if len(chunks) > 1 else 0,
                                                    seq))

    # ===== actions (the command handlers call these) ===========================================
    def arm(self, force: bool = False) -> Outcome:
        if self.armed:
            return Outcome(ACCEPTED)
        if self.fault:
            return Outcome(DENIED, text=f"Arming denied: FMU {self.fault}")
        if self.state is None or not self.state["landed"]:
            return Outcome(DENIED, text="Arming denied: not landed")
        lift = lift_problem(*(self.params.fmu_value(n, d) for n, d in (("m", 0.0), ("g", 0.0), ("k", 1.0),
                                                                         ("omega_max", 1.0))))
        if lift:
            return Outcome(DENIED, text=f"Arming denied: {lift}")
        if not all(math.isfinite(float(self.state[k])) for k in ("x", "y", "z", "phi", "theta", "psi")):
            return Outcome(DENIED, text="Arming denied: FMU state not finite")
        self._set_armed(True)
        if self.mode is modes.TAKEOFF:
            self._switch(modes.TAKEOFF, altitude=self.params.value("MIS_TAKEOFF_ALT"))
        else:
            self._switch(self.mode)
        return Outcome(ACCEPTED)

    def disarm(self, force: bool = False) -> Outcome:
        if not self.armed:
            return Outcome(ACCEPTED)
        if not force and self.state is not None and not self.state["landed"]:
            return Outcome(DENIED, text="Disarm denied: flying (force: param2 21196)")
        self._set_armed(False)
        return Outcome(ACCEPTED)

    def set_mode(self, mode: modes.FlightMode) -> Outcome:
        if mode is modes.TAKEOFF:
            return self.takeoff(None, None)
        if mode is modes.LAND:
            return self.land(None)
        if mode is modes.OFFBOARD and not self.watch.fresh(self.watch.setpoint, self.now_link,
                                                           self.params.value("COM_OF_LOSS_T")):
            return Outcome(DENIED, text="OFFBOARD denied: no setpoints")
        if (mode is modes.STABILIZED and self.armed and self.state is not None and not self.state["landed"]
                and not self.watch.fresh(self.watch.sticks, self.now_link, self.params.value("COM_RC_LOSS_T"))):
            return Outcome(DENIED, text="STABILIZED denied: no sticks")
        self._switch(mode)
        return Outcome(ACCEPTED)

    def takeoff(self, altitude: float | None, yaw: float | None) -> Outcome:
        alt = self.params.value("MIS_TAKEOFF_ALT") if altitude is None else altitude
        lo, hi = 0.5, 100.0
        if not math.isfinite(alt) or not lo <= alt <= hi:
            return Outcome(DENIED, text=f"Takeoff denied: altitude {alt:g} m not in [{lo:g}, {hi:g}]")
        if yaw is not None and not math.isfinite(yaw):
            return Outcome(DENIED, text="Takeoff denied: yaw not finite")
        if self.fault:
            return Outcome(DENIED, text=f"Takeoff denied: FMU {self.fault}")
        if not self.armed:
            return Outcome(DENIED, text="Takeoff denied: disarmed")
        psi = None if yaw is None else 0.5 * math.pi - yaw  # NED yaw -> ENU
        self._switch(modes.TAKEOFF, altitude=alt, yaw=psi)
        return Outcome(ACCEPTED)

    def land(self, yaw: float | None) -> Outcome:
        if not self.armed:
            return Outcome(DENIED, text="Land denied: disarmed")
        psi = None if yaw is None or not math.isfinite(yaw) else 0.5 * math.pi - yaw
        self._switch(modes.LAND, yaw=psi)
        return Outcome(ACCEPTED)

    def reboot(self) -> Outcome:
        if self.armed:
            return Outcome(DENIED, text="Reboot denied: armed")
        self.reboot_requested = True
        return Outcome(ACCEPTED)

    def message(self, msg_id: int):
        """One message by id (REQUEST_MESSAGE), or None if it is not one we can send."""
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.autopilot_version()
        name = telemetry.MESSAGE_IDS.get(msg_id)
        if name is None:
            return None
        return telemetry.build(name, self.state or ZERO_STATE, self._context())

    def autopilot_version(self):
        major, minor, patch = SW_VERSION
        version = (major << 24) | (minor << 16) | (patch << 8) | M.FIRMWARE_VERSION_TYPE_DEV
        return M.MAVLink_autopilot_version_message(
            CAPABILITIES, version, 0, 0, 0, list(b"quadfmu\0"), [0] * 8, [0] * 8, 0, 0, self.config.uid,
            list(self.config.uid2[:18].ljust(18, b"\0")))

    # ===== status ==============================================================================
    def limits(self) -> Limits:
        pv = self.params.fmu_value
        max_thrust = 4.0 * pv("k", DEFAULTS.k) * pv("omega_max", DEFAULTS.omega_max) ** 2
        weight = pv("m", DEFAULTS.m) * pv("g", DEFAULTS.g)
        v = self.params.value
        return Limits(max_thrust=max_thrust, hover_fraction=min(weight / max_thrust, 1.0),
                      tilt_max=math.radians(v("MPC_MAN_TILT_MAX")), yaw_rate_max=math.radians(v("MPC_MAN_Y_MAX")),
                      vel_manual=v("MPC_VEL_MANUAL"), climb_max=v("MPC_Z_VEL_MAX_UP"),
                      takeoff_speed=v("MPC_TKO_SPEED"), land_speed=v("MPC_LAND_SPEED"))

    def landed_state(self) -> int:
        s = self.state or ZERO_STATE
        if not self.armed:
            return M.MAV_LANDED_STATE_ON_GROUND if s["landed"] else M.MAV_LANDED_STATE_IN_AIR
        if self.mode is modes.TAKEOFF:
            return M.MAV_LANDED_STATE_TAKEOFF
        if s["landed"]:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.mode is modes.LAND:
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

    def system_status(self) -> int:
        if self.fault:
            return M.MAV_STATE_CRITICAL
        return M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY

    def _context(self) -> telemetry.Context:
        pv = self.params.fmu_value
        s = self.state or ZERO_STATE
        target = self.guidance.target
        link = dict(self.link_stats)
        link["setpoints_rejected"] = self.counters["setpoints_rejected"]
        return telemetry.Context(
            time=self.now_sim, home=self.home, armed=self.armed, mode=self.mode, intended_mode=self.intended_mode,
            landed_state=self.landed_state(), system_status=self.system_status(), healthy=not self.fault,
            armable=not self.fault and bool(s["landed"]),
            max_thrust=4.0 * pv("k", DEFAULTS.k) * pv("omega_max", DEFAULTS.omega_max) ** 2,
            omega_max=pv("omega_max", DEFAULTS.omega_max),
            accel=self.accel, target=None if target is None else (target.x, target.y, target.z, target.psi),
            load=self.load, link=link)

    # ===== internals ===========================================================================
    def _send(self, msg) -> None:
        self._out.append(msg)

    def _announce(self) -> None:
        """HEARTBEAT and CURRENT_MODE at once when mode or arming changes."""
        ctx = self._context()
        s = self.state or ZERO_STATE
        self._out.append(telemetry.heartbeat(s, ctx))
        self._out.append(telemetry.current_mode(s, ctx))

    def _set_armed(self, armed: bool) -> None:
        if armed != self.armed:
            self.armed = armed
            self.notify(M.MAV_SEVERITY_INFO, "Armed" if armed else "Disarmed")
            self._announce()

    def _switch(self, mode: modes.FlightMode, failsafe: bool = False, **kwargs) -> None:
        self.guidance.enter(mode, self.state or ZERO_STATE, **kwargs)
        changed = mode is not self.mode
        self.mode = mode
        if not failsafe:
            self.intended_mode = mode
        if changed:
            self._announce()

    def _estimate_acceleration(self, state: dict, dt: float) -> None:
        v = (state["vx"], state["vy"], state["vz"])
        if self._prev_velocity is not None and dt > 0.0:
            self.accel = tuple((a - b) / dt for a, b in zip(v, self._prev_velocity))
        self._prev_velocity = v

    def _addressed_to_us(self, msg) -> bool:
        if (msg.get_srcSystem(), msg.get_srcComponent()) == (self.sysid, self.compid):
            return False  # our own packets, echoed
        target = getattr(msg, "target", None) if msg.get_type() == "MANUAL_CONTROL" else getattr(
            msg, "target_system", None)
        if target is not None and target not in (0, self.sysid):
            return False
        component = getattr(msg, "target_component", None)
        return component is None or component in (0, self.compid)

    # --- message handlers ------------------------------------------------------------------------
    def _on_heartbeat(self, msg) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.watch.gcs = self.now_link

    def _on_command(self, msg) -> None:
        self.commands.handle(msg, self.now_sim, self.now_link)

    def _on_set_mode(self, msg) -> None:
        mode = modes.from_custom_mode(msg.custom_mode) if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
        outcome = Outcome(DENIED, text=f"no mode {msg.custom_mode}") if mode is None else self.set_mode(mode)
        # as ArduPilot does: COMMAND_ACK with the message id of SET_MODE
        self._send(M.MAVLink_command_ack_message(M.MAVLINK_MSG_ID_SET_MODE, outcome.result, 0, 0,
                                                 msg.get_srcSystem(), msg.get_srcComponent()))
        if outcome.text and outcome.result != ACCEPTED:
            self.notify(M.MAV_SEVERITY_WARNING, outcome.text)

    def _accept_setpoint(self, sp) -> None:
        if isinstance(sp, PositionSetpoint) and not isinstance(self.setpoint, PositionSetpoint):
            self.guidance.offboard_setpoint_changed_kind(self.state or ZERO_STATE)
        self.setpoint = sp
        self.watch.setpoint = self.now_link

    def _on_attitude_target(self, msg) -> None:
        self._accept_setpoint(attitude_setpoint(msg))

    def _on_position_target(self, msg) -> None:
        self._accept_setpoint(position_setpoint(msg, self.state or ZERO_STATE))

    def _on_actuator_target(self, msg) -> None:
        self._accept_setpoint(rotor_setpoint(msg, self.params.fmu_value("omega_max", DEFAULTS.omega_max)))

    def _on_manual_control(self, msg) -> None:
        self.sticks = sticks_from_manual_control(msg, self.sticks)
        self.watch.sticks = self.now_link

    def _on_rc_override(self, msg) -> None:
        self.sticks = sticks_from_rc_override(msg, self.sticks)
        self.watch.sticks = self.now_link

    def _on_ftp(self, msg) -> None:
        """No files here: NAK every request, so clients (MAVProxy's param FTP) fall back at once."""
        p = list(msg.payload)
        opcode = p[3]
        if opcode in (FTP_ACK, FTP_NAK):
            return
        seq = (p[0] | (p[1] << 8)) + 1
        out = [0] * 251
        out[0], out[1], out[2] = seq & 0xFF, (seq >> 8) & 0xFF, p[2]
        out[5] = opcode
        if opcode in FTP_SESSION_END:
            out[3] = FTP_ACK
        else:
            out[3], out[4] = FTP_NAK, 1
            out[12] = FTP_ERR_FILE_NOT_FOUND if opcode in FTP_OPENS else FTP_ERR_UNKNOWN_COMMAND
        self._send(M.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), out))
