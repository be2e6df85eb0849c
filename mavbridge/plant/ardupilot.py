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

import logging
import socket
import struct

from quadfmu.core.frames import quaternion_enu_to_ned

from .profiles import ARDUPILOT
from .vehicle import CONVERT, DECODE, ENCODE, RECEIVE, SEND, PlantVehicle

log = logging.getLogger("mavbridge")

SERVO_16 = struct.Struct("<HHI16H")  # magic 18458
SERVO_32 = struct.Struct("<HHI32H")  # magic 29569 (SERVO_32_ENABLE = 1)
MAGIC_16, MAGIC_32 = 18458, 29569
PWM_MIN, PWM_RANGE = 1000.0, 1000.0
MIN_RATE = 720.0  # Hz: below 1.8 x the 400 Hz loop ArduCopter refuses to arm (gyro rate too low)
RESTART_SILENCE = 1.0  # s without a frame from the served ArduPilot before another source may take over
RESTART_FRAMES = 2  # frames the other source must have sent by then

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

    @property
    def fds(self) -> frozenset[int]:
        return self.link.fds

    def service(self, ready, now: float) -> float:
        times = self.times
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
