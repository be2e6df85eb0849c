"""ArduPilot's JSON physics interface: servo packets in, one compact JSON state per frame out,
over UDP (the plant listens on 9002 + 10 N and answers each packet's source address).

Lockstep by frame_count: it advances only when ArduPilot accepted a reply, so a repeated count
is a re-send (answer it again, do not step) and a smaller one from the same source is a restart
of SITL (the plant starts a new flight). ArduPilot's clock advances by the differences of our
timestamps only.

The plant serves one source address at a time. A restarted SITL sends from a new port, so frames
from another address are taken as a restart only when that is unmistakable: the served
ArduPilot has been silent for RESTART_SILENCE and the new source has sent RESTART_FRAMES frames
(a SITL that waits for its first reply re-sends every ~1.1 s). Until then they are counted and
not answered: one stray or forged packet does not send a flying vehicle home.
"""

from __future__ import annotations

import ctypes
import logging
import socket
import struct
import time

from fmpy.logging import addLoggerProxy

from quadfmu.core.frames import quaternion_enu_to_ned

from ..clock import MAX_LAG
from . import frameloop
from .fmuframe import GET_FAILED, SET_REFUSED
from .profiles import ARDUPILOT
from .vehicle import (
    CONVERT,
    DECODE,
    ENCODE,
    MAX_BLOCK,
    PACE_SLACK,
    PHASES,
    POLL_BEFORE_BLOCKING,
    RECEIVE,
    SEND,
    PlantVehicle,
)

log = logging.getLogger("mavbridge")

SERVO_16 = struct.Struct("<HHI16H")  # magic 18458
SERVO_32 = struct.Struct("<HHI32H")  # magic 29569 (SERVO_32_ENABLE = 1)
MAGIC_16, MAGIC_32 = 18458, 29569
PWM_MIN, PWM_RANGE = 1000.0, 1000.0
MIN_RATE = 720.0  # Hz: below 1.8 x the 400 Hz loop ArduCopter refuses to arm (gyro rate too low)
RESTART_SILENCE = 1.0  # s without a frame from the served ArduPilot before another source may take over
RESTART_FRAMES = 2  # frames the other source must have sent by then
# The compiled loop hands its account (time, steps, outputs, counters) to this object at least this
# often: what other threads read of the vehicle is never older.
SERVE_SLICE = 0.02  # s of wall time

# Positions of ARDUPILOT.outputs in a vehicle's output values (PlantVehicle.values).
ACC_X, ACC_Y, ACC_Z, GYRO_X, GYRO_Y, GYRO_Z, X, Y, Z, VX, VY, VZ, QW, QX, QY, QZ = (
    ARDUPILOT.outputs.index(n) for n in ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "x", "y", "z",
                                         "vx", "vy", "vz", "qw", "qx", "qy", "qz"))

# The compact JSON frame ArduPilot scans (it does not parse JSON): no spaces, newline framed.
_STATE = (b'\n{"timestamp":%.9f,"imu":{"gyro":[%.9g,%.9g,%.9g],"accel_body":[%.9g,%.9g,%.9g]},'
          b'"position":[%.9g,%.9g,%.9g],"velocity":[%.9g,%.9g,%.9g],"quaternion":[%.9g,%.9g,%.9g,%.9g]%s}\n')
_NO_TIME_SYNC = b',"no_time_sync":1'


class ServoPacket:
    __slots__ = ("frame_rate", "frame_count", "pwm")

    def __init__(self, frame_rate: int, frame_count: int, pwm: tuple) -> None:
        self.frame_rate = frame_rate
        self.frame_count = frame_count
        self.pwm = pwm


def parse_servo_packet(data: bytes) -> ServoPacket | None:
    """A servo packet, or None if the datagram is not one (wrong size or magic)."""
    for layout, magic in ((SERVO_16, MAGIC_16), (SERVO_32, MAGIC_32)):
        if len(data) == layout.size:
            fields = layout.unpack(data)
            if fields[0] == magic and fields[1] > 0:
                return ServoPacket(fields[1], fields[2], fields[3:])
    return None


def motor_commands(pwm: tuple, motor_map: tuple) -> list[float]:
    """FMU motor1..4 commands: output i's (pwm - 1000) / 1000 goes to FMU rotor motor_map[i]."""
    commands = [0.0, 0.0, 0.0, 0.0]
    for output, rotor in enumerate(motor_map):
        commands[rotor - 1] = min(1.0, max(0.0, (pwm[output] - PWM_MIN) / PWM_RANGE))
    return commands


def state_fields(v, timestamp: float) -> tuple:
    """The JSON frame's numbers (NED/FRD, SI) from the FMU's outputs `v` (ARDUPILOT.outputs order)."""
    qw, qx, qy, qz = quaternion_enu_to_ned(v[QW], v[QX], v[QY], v[QZ])
    return (timestamp, v[GYRO_X], -v[GYRO_Y], -v[GYRO_Z], v[ACC_X], -v[ACC_Y], -v[ACC_Z], v[Y], v[X], -v[Z],
            v[VY], v[VX], -v[VZ], qw, qx, qy, qz)


def state_json(fields: tuple, no_time_sync: bool) -> bytes:
    """The compact JSON frame ArduPilot scans: no spaces, framed by newlines."""
    return _STATE % (*fields, _NO_TIME_SYNC if no_time_sync else b"")


class ArduPilotLink:
    """The UDP socket ArduPilot's servo packets arrive on; replies go to their source."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.fds = frozenset((self.sock.fileno(),))
        self.garbage = 0  # datagrams that were not servo packets
        self.send_errors = 0

    def receive(self, reads: int = 256) -> tuple[ServoPacket, tuple] | None:
        """The next servo packet and its source, reading at most `reads` datagrams (garbage is
        counted and skipped); None if none is waiting."""
        for _ in range(reads):
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return None
            except OSError:  # e.g. ICMP port unreachable from a reply to a SITL that has gone
                continue
            taken = self.take(data, addr)
            if taken is not None:
                return taken
        return None

    def take(self, data: bytes, addr) -> tuple[ServoPacket, tuple] | None:
        """A datagram received: the servo packet and its source, or None (garbage, counted)."""
        packet = parse_servo_packet(data)
        if packet is not None:
            return packet, addr
        self.garbage += 1
        log.debug("ardupilot link on port %d: a %d-byte datagram from %s is not a servo packet",
                  self.port, len(data), addr)
        return None

    def send(self, data: bytes, addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()


class ArduPilotPlant(PlantVehicle):
    """ArduPilot: one JSON frame per servo frame; re-sends answered again, restarts followed."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        serve = self._compiled_serve()  # before the port is taken: asked for and not there is an error
        self.link = ArduPilotLink(self.port())
        self.last_count: int | None = None
        self.last_reply = b""
        self.pending = None  # (packet, addr) waiting for the pacing deadline
        self.peer = None  # the source address of the ArduPilot served
        self.last_heard = 0.0  # wall time of its last frame
        self._newcomer = None  # (address, frames) of another source while the peer is served
        self.resends = 0
        self.missed = 0
        self.foreign = 0  # frames from another source than the served ArduPilot, not answered
        self._rate_warned = False
        self._serve = serve
        self.loop = None if serve is None else self._loop_state()  # None: the Python loop serves
        self._pushed_reply = b""

    def _compiled_serve(self):
        """The compiled loop's entry point, or None for the Python loop (options.frame_loop: auto,
        compiled or python)."""
        choice = self.options.frame_loop
        if choice == "python":
            return None
        try:
            return frameloop.load().ardupilot_serve
        except frameloop.FrameLoopUnavailable as error:
            if choice == "compiled":
                raise frameloop.FrameLoopUnavailable(f"the compiled frame loop is not available: {error}") from None
            log.info("instance %d: the Python frame loop serves ArduPilot (the compiled one is not available: %s)",
                     self.instance, error)
            return None

    def _loop_state(self) -> frameloop.LoopState:
        """The compiled loop's state for this vehicle: its socket, its FMU's functions and values."""
        fmu, state = self.fmu, frameloop.LoopState()
        state.fd = self.link.sock.fileno()
        state.component = self.host.slave.component
        for name, function in (("set_real", fmu._set_real), ("do_step", fmu._do_step), ("get_real", fmu._get_real)):
            setattr(state, name, ctypes.cast(function, ctypes.c_void_p).value)
        state.in_refs[:] = list(fmu._in_refs)
        state.n_out = len(fmu._out_refs)
        state.out_refs[:state.n_out] = list(fmu._out_refs)
        state.motor_map[:] = list(self.motor_map)
        state.json_index[:] = [ACC_X, ACC_Y, ACC_Z, GYRO_X, GYRO_Y, GYRO_Z, X, Y, Z, VX, VY, VZ, QW, QX, QY, QZ]
        state.step_size = self.host.step_size
        state.poll_before_blocking = POLL_BEFORE_BLOCKING if self.options.speed == 0 else 0.0
        # One vehicle: the loop may block for it. With others, it serves what has come and returns.
        state.block = int(self.options.instances == 1)
        state.slack, state.max_lag = PACE_SLACK, MAX_LAG
        self._unpack_out = struct.Struct(f"{len(self.names)}d").unpack_from
        self._state_ref = ctypes.byref(state)
        return state

    @property
    def fds(self) -> frozenset[int]:
        return self.link.fds

    def service(self, ready, now: float) -> float:
        times = self.times
        if self.loop is not None and self.pending is None and not self.finished:
            wake = self._serve_compiled(now)
            if wake is not None:
                return wake
            now = time.monotonic()  # a datagram it handed back is in self.pending (or was garbage)
        times.start()
        while self.pending is None and self.link.sock.fileno() in ready:
            received = self.link.receive()  # one at a time: the rest waits until this frame is answered
            times.lap(RECEIVE)
            if received is None:
                break
            self._frame(*received, now)
            times.lap(DECODE)
        if self.pending is not None:
            wait = self.due(now)
            if wait is not None:
                return wait
            packet, addr = self.pending
            self.pending = None
            self._answer(packet, addr, now)
        return now + 0.5

    def _serve_compiled(self, now: float) -> float | None:
        """Frames served by the compiled loop until it needs this class: the wall time to be served
        again, or None once a datagram it handed back has been taken (self.pending, if a frame)."""
        s = self.loop
        self._push(s, now)
        addLoggerProxy(self.fmu._logger)
        outcome = self._serve(self._state_ref)
        self._pull(s)
        if outcome == frameloop.HELD:
            return s.due_at
        if outcome == frameloop.YIELDED:
            return time.monotonic() if s.block else time.monotonic() + MAX_BLOCK
        if outcome == frameloop.HANDED_BACK:
            addr = (socket.inet_ntoa(struct.pack("=I", s.from_addr)), socket.ntohs(s.from_port))
            taken = self.link.take(ctypes.string_at(s.datagram, s.datagram_len), addr)
            if taken is not None:
                self._frame(*taken, time.monotonic())
            return None
        if outcome == frameloop.SET_FAILED:
            raise self.fmu.failure(SET_REFUSED)
        if outcome == frameloop.GET_FAILED:
            raise self.fmu.failure(GET_FAILED)
        error = self.fmu.step_refused()
        self.step_failed(error)
        raise error

    def _push(self, s: frameloop.LoopState, now: float) -> None:
        """This vehicle's state into the compiled loop's, as the Python path left it."""
        host, pacer = self.host, self.pacer
        s.component, s.origin, s.n = host.slave.component, host.origin, host.n
        s.last_count = -1 if self.last_count is None else self.last_count
        s.has_peer = self.peer is not None
        if self.peer is not None:
            s.peer_addr = struct.unpack("=I", socket.inet_aton(self.peer[0]))[0]
            s.peer_port = socket.htons(self.peer[1])
        s.min_rate = 0.0 if self._rate_warned else MIN_RATE
        s.applied[:] = self._applied
        if self.last_reply is not self._pushed_reply:
            ctypes.memmove(s.reply, self.last_reply, len(self.last_reply))
            s.reply_len = len(self.last_reply)
            self._pushed_reply = self.last_reply
        s.pace_start, s.pace_n, s.period = pacer.start, pacer.n, pacer.period
        # Back to Python after the step that ends the flight or makes a tap due (a tap whose wall
        # interval has not passed yet is due no earlier than that), else within SERVE_SLICE.
        until_sim, until_wall = self.end_time, now + SERVE_SLICE
        for tap, _ in self.taps:
            if tap.next_wall <= now:
                until_sim = min(until_sim, tap.next_sim)
            else:
                until_wall = min(until_wall, tap.next_wall)
        s.yield_sim, s.yield_wall = until_sim, until_wall

    def _pull(self, s: frameloop.LoopState) -> None:
        """What the compiled loop did, into this vehicle's state, counters and frame costs."""
        pacer, frames = self.pacer, s.frames
        seconds = self.times.seconds
        for phase in range(len(PHASES)):
            seconds[phase] += s.phase[phase]
        self.waited += s.waited
        self.resends += s.resends
        self.missed += s.missed
        self.link.send_errors += s.send_errors
        if s.resends or frames:
            self.last_heard, self._newcomer = s.last_heard, None
        self.last_count = None if s.last_count < 0 else s.last_count
        self.armed = bool(s.armed)
        self.motors, self._applied = list(s.motors), list(s.applied)
        pacer.start, pacer.n = s.pace_start, s.pace_n
        pacer.resyncs += s.resyncs
        for k in range(s.n_lateness):
            pacer.note_lateness(s.lateness[k])
        if not frames:
            return
        self.fmu.stepped_to(s.n)
        self.values = self._unpack_out(s.out)
        self.last_reply = self._pushed_reply = ctypes.string_at(s.reply, s.reply_len)
        self.answered()
        self.stepped(frames)

    def _from_peer(self, addr, now: float) -> bool:
        """Whether a frame from `addr` is the served ArduPilot's (or, unmistakably, its restart's)."""
        if self.peer is None or addr == self.peer:
            self.peer, self.last_heard, self._newcomer = addr, now, None
            return True
        frames = self._newcomer[1] + 1 if self._newcomer and self._newcomer[0] == addr else 1
        self._newcomer = (addr, frames)
        if now - self.last_heard < RESTART_SILENCE or frames < RESTART_FRAMES:
            self.foreign += 1
            if self.foreign == 1 or self.foreign % 1000 == 0:
                log.warning("instance %d: servo frames from %s while ArduPilot at %s is served: not answered "
                            "(%d so far)", self.instance, addr, self.peer, self.foreign)
            return False
        self.new_flight(f"ArduPilot restarted (frames now come from {addr[0]}:{addr[1]})")
        self.last_count = None
        self.peer, self.last_heard, self._newcomer = addr, now, None
        return True

    def _frame(self, packet, addr, now: float) -> None:
        if not self._from_peer(addr, now):
            return
        if self.last_count is not None and packet.frame_count < self.last_count:
            self.new_flight("ArduPilot restarted (frame_count went back)")
            self.last_count = None
        if self.last_count is not None and packet.frame_count == self.last_count:
            self.resends += 1  # ArduPilot did not take the reply (or is waiting): the same answer again
            self.link.send(self.last_reply, addr)
            return
        if self.last_count is not None and packet.frame_count > self.last_count + 1:
            self.missed += packet.frame_count - self.last_count - 1
        if packet.frame_rate < MIN_RATE and not self._rate_warned:
            self._rate_warned = True
            log.warning("instance %d: ArduPilot asks for %d Hz physics; below %g Hz it refuses to arm",
                        self.instance, packet.frame_rate, MIN_RATE)
        self.pending = (packet, addr)
        if self.last_count is None:
            self.pacer.restart()  # a new flight: pacing starts from this frame

    def _answer(self, packet, addr, now: float) -> None:
        times = self.times
        self.last_count = packet.frame_count
        pwm = packet.pwm
        self.armed = pwm[0] > 1000 or pwm[1] > 1000 or pwm[2] > 1000 or pwm[3] > 1000
        motors = motor_commands(pwm, self.motor_map)
        times.lap(DECODE)
        if not self.finished:
            self.step(motors)
        fields = state_fields(self.values, self.time)
        times.lap(CONVERT)
        # no_time_sync: ArduPilot must not pace itself as well; the plant's --speed is the one clock.
        self.last_reply = state_json(fields, no_time_sync=True)
        times.lap(ENCODE)
        self.link.send(self.last_reply, addr)
        self.pacer.stepped(now)
        self.answered()
        times.lap(SEND)

    def counters(self) -> dict:
        return {"resends": self.resends, "missed": self.missed, "foreign_frames": self.foreign,
                "garbage": self.link.garbage}

    def close(self) -> None:
        self.link.close()
        super().close()
