"""The command protocol: COMMAND_LONG and COMMAND_INT, each answered by exactly one COMMAND_ACK.

A COMMAND_LONG repeated with a higher `confirmation` (a retry) and the same parameters within
RETRY_WINDOW is not acted on again: it gets the first answer again. Unknown commands answer
UNSUPPORTED, and so do requests for a message this vehicle does not produce; invalid parameters
DENIED; a failure while acting FAILED. NaN parameters mean
"default" where a command has one. The handlers call the autopilot's actions.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

from ..wire.dialect import mavlink as M
from . import modes, telemetry

log = logging.getLogger(__name__)

RETRY_WINDOW = 3.0  # s (link time)
MAX_REMEMBERED = 64
FORCE_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: force
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_FAILED,
                                         M.MAV_RESULT_UNSUPPORTED)
TEMPORARILY_REJECTED = M.MAV_RESULT_TEMPORARILY_REJECTED


@dataclass
class Command:
    """A COMMAND_LONG or COMMAND_INT, normalised: params[0..6] are param1..param7."""

    command: int
    params: list
    source: tuple  # (system, component)
    frame: int | None = None  # COMMAND_INT only
    confirmation: int = 0
    is_int: bool = False

    def param(self, n: int) -> float:
        return self.params[n - 1]


@dataclass
class Outcome:
    result: int
    after: list = field(default_factory=list)  # messages to send after the ACK
    text: str = ""  # why, for a STATUSTEXT when not accepted


def command_from_msg(msg) -> Command:
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    if msg.get_type() == "COMMAND_INT":
        # x, y carry degrees * 1e7 for global frames; left as numbers, handlers interpret them
        p = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
             float(msg.x), float(msg.y), float(msg.z)]
        return Command(int(msg.command), p, src, frame=int(msg.frame), is_int=True)
    p = [float(getattr(msg, f"param{i}")) for i in range(1, 8)]
    return Command(int(msg.command), p, src, confirmation=int(msg.confirmation))


def _same(a: list, b: list) -> bool:
    return all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


class CommandService:
    """Dispatches commands to handlers and sends exactly one COMMAND_ACK per command message."""

    def __init__(self, autopilot, send: Callable, notify: Callable) -> None:
        self.ap = autopilot
        self.send = send
        self.notify = notify
        self._recent: OrderedDict = OrderedDict()  # (src, command) -> (time, params, outcome)
        self.handlers: dict[int, Callable[[Command, float], Outcome]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: self._land,
            M.MAV_CMD_DO_LAND_START: self._land_start,
            M.MAV_CMD_DO_SET_MODE: self._set_mode,
            M.MAV_CMD_DO_SET_STANDARD_MODE: self._set_standard_mode,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._autopilot_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._home_position,
            M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
        }
        self.acted = 0  # commands acted on (retries excluded)

    def handle(self, msg, now_sim: float, now_link: float) -> None:
        try:
            cmd = command_from_msg(msg)
        except (TypeError, ValueError):
            return
        key = (cmd.source, cmd.command)
        remembered = self._recent.get(key)
        if (not cmd.is_int and cmd.confirmation > 0 and remembered is not None
                and now_link - remembered[0] <= RETRY_WINDOW and _same(remembered[1], cmd.params)):
            self._ack(cmd, remembered[2].result)  # a retry: answered again, not acted on again
            return
        handler = self.handlers.get(cmd.command)
        if handler is None:
            outcome = Outcome(UNSUPPORTED)
        else:
            try:
                outcome = handler(cmd, now_sim)
            except Exception as error:
                log.debug("command %d handler failed; answered MAV_RESULT_FAILED", cmd.command, exc_info=True)
                outcome = Outcome(FAILED, text=f"command {cmd.command} failed: {error}")
            self.acted += 1
        self._ack(cmd, outcome.result)
        for m in outcome.after:
            self.send(m)
        if outcome.text and outcome.result != ACCEPTED:
            self.notify(M.MAV_SEVERITY_WARNING, outcome.text)
        self._recent[key] = (now_link, list(cmd.params), outcome)
        self._recent.move_to_end(key)
        while len(self._recent) > MAX_REMEMBERED:
            self._recent.popitem(last=False)

    def _ack(self, cmd: Command, result: int) -> None:
        self.send(M.MAVLink_command_ack_message(cmd.command, result, 0, 0, cmd.source[0], cmd.source[1]))

    # --- handlers -----------------------------------------------------------------------------
    def _arm_disarm(self, cmd: Command, now: float) -> Outcome:
        p1, p2 = cmd.param(1), cmd.param(2)
        force = p2 == FORCE_MAGIC
        if p1 == 1.0:
            return self.ap.arm(force=force)
        if p1 == 0.0:
            return self.ap.disarm(force=force)
        return Outcome(DENIED, text=f"arm: param1 must be 0 or 1, got {p1}")

    def _takeoff(self, cmd: Command, now: float) -> Outcome:
        alt = cmd.param(7)
        if cmd.is_int and cmd.frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT) and math.isfinite(alt):
            alt -= self.ap.home.alt  # AMSL -> above home
        yaw = cmd.param(4)
        return self.ap.takeoff(None if math.isnan(alt) else alt, None if math.isnan(yaw) else math.radians(yaw))

    def _land(self, cmd: Command, now: float) -> Outcome:
        yaw = cmd.param(4)
        return self.ap.land(None if math.isnan(yaw) else math.radians(yaw))

    def _land_start(self, cmd: Command, now: float) -> Outcome:
        """There is no mission, so its landing sequence is landing where the vehicle is (MAVProxy's `land`)."""
        return self.ap.land(None)

    def _set_mode(self, cmd: Command, now: float) -> Outcome:
        mode = modes.from_do_set_mode(cmd.param(1), cmd.param(2), cmd.param(3))
        if mode is None:
            return Outcome(DENIED, text=f"no mode {cmd.param(2):g}/{cmd.param(3):g}")
        return self.ap.set_mode(mode)

    def _set_standard_mode(self, cmd: Command, now: float) -> Outcome:
        mode = modes.from_standard_mode(cmd.param(1))
        if mode is None:  # the standard says FAILED for a mode the vehicle does not have
            return Outcome(FAILED, text=f"no standard mode {cmd.param(1):g}")
        return self.ap.set_mode(mode)

    def _message_id(self, value: float) -> int | None:
        if not math.isfinite(value) or value < 0 or value != int(value) or value >= 1 << 24:
            return None
        return int(value)

    def _set_message_interval(self, cmd: Command, now: float) -> Outcome:
        msg_id = self._message_id(cmd.param(1))
        interval = cmd.param(2)
        if math.isnan(interval):
            interval = 0.0  # NaN: back to the default
        if msg_id is not None and msg_id not in telemetry.MESSAGE_IDS:
            return Outcome(UNSUPPORTED)  # a message this vehicle does not stream
        if msg_id is None or not self.ap.schedule.set_interval_us(msg_id, interval, now):
            return Outcome(DENIED, text=f"cannot stream message {cmd.param(1):g} at {interval:g} us")
        return Outcome(ACCEPTED)

    def _get_message_interval(self, cmd: Command, now: float) -> Outcome:
        msg_id = self._message_id(cmd.param(1))
        interval = None if msg_id is None else self.ap.schedule.interval_us(msg_id)
        if interval is None:
            return Outcome(DENIED, text=f"no message {cmd.param(1):g}")
        return Outcome(ACCEPTED, [M.MAVLink_message_interval_message(msg_id, interval)])

    def _request_message(self, cmd: Command, now: float) -> Outcome:
        msg_id = self._message_id(cmd.param(1))
        if msg_id == M.MAVLINK_MSG_ID_AVAILABLE_MODES:
            index = cmd.param(2)
            n = len(modes.MODES)
            if math.isnan(index) or index == 0:
                return Outcome(ACCEPTED, [telemetry.available_modes(i) for i in range(1, n + 1)])
            if index == int(index) and 1 <= index <= n:
                return Outcome(ACCEPTED, [telemetry.available_modes(int(index))])
            return Outcome(DENIED, text=f"no mode index {index:g}")
        if msg_id is None:
            return Outcome(DENIED, text=f"no message id {cmd.param(1):g}")
        msg = self.ap.message(msg_id)
        if msg is None:  # a message this vehicle does not produce
            return Outcome(UNSUPPORTED)
        return Outcome(ACCEPTED, [msg])

    def _autopilot_capabilities(self, cmd: Command, now: float) -> Outcome:
        return Outcome(ACCEPTED, [self.ap.message(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)])

    def _home_position(self, cmd: Command, now: float) -> Outcome:
        return Outcome(ACCEPTED, [self.ap.message(M.MAVLINK_MSG_ID_HOME_POSITION)])

    def _reboot(self, cmd: Command, now: float) -> Outcome:
        p1 = cmd.param(1)
        if p1 == 0.0 or math.isnan(p1):
            return Outcome(ACCEPTED)  # "do nothing for the autopilot"
        if p1 != 1.0:
            return Outcome(DENIED, text="only reboot (param1 = 1) is supported")
        return self.ap.reboot()
