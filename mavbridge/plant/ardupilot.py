"""ArduPilot's JSON physics interface: servo packets in, one compact JSON state per frame out,
over UDP (the plant listens on 9002 + 10 N and answers each packet's source address).

Lockstep by frame_count: it advances only when ArduPilot accepted a reply, so a repeated count
is a re-send (answer it again, do not step) and a smaller one is a restart of SITL (the plant
starts a new flight). ArduPilot's clock advances by the differences of our timestamps only.
"""

from __future__ import annotations

import logging
import socket
import struct

from quadfmu.core.frames import quaternion_enu_to_ned

log = logging.getLogger("mavbridge")

SERVO_16 = struct.Struct("<HHI16H")  # magic 18458
SERVO_32 = struct.Struct("<HHI32H")  # magic 29569 (SERVO_32_ENABLE = 1)
MAGIC_16, MAGIC_32 = 18458, 29569
PWM_MIN, PWM_RANGE = 1000.0, 1000.0
MIN_RATE = 720.0  # Hz: below 1.8 x the 400 Hz loop ArduCopter refuses to arm (gyro rate too low)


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


def state_json(out: dict, timestamp: float, no_time_sync: bool) -> bytes:
    """The compact JSON frame ArduPilot scans: no spaces, framed by newlines (NED/FRD, SI)."""
    q = quaternion_enu_to_ned(out["qw"], out["qx"], out["qy"], out["qz"])
    text = (
        f'\n{{"timestamp":{timestamp:.9f},'
        f'"imu":{{"gyro":[{out["gyro_x"]:.9g},{-out["gyro_y"]:.9g},{-out["gyro_z"]:.9g}],'
        f'"accel_body":[{out["acc_x"]:.9g},{-out["acc_y"]:.9g},{-out["acc_z"]:.9g}]}},'
        f'"position":[{out["y"]:.9g},{out["x"]:.9g},{-out["z"]:.9g}],'
        f'"velocity":[{out["vy"]:.9g},{out["vx"]:.9g},{-out["vz"]:.9g}],'
        f'"quaternion":[{q[0]:.9g},{q[1]:.9g},{q[2]:.9g},{q[3]:.9g}]'
        + (',"no_time_sync":1' if no_time_sync else "") + "}\n"
    )
    return text.encode()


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
        self.peer = None
        self.garbage = 0  # datagrams that were not servo packets
        self.send_errors = 0

    def filenos(self) -> list[int]:
        return [self.sock.fileno()]

    def receive(self, budget: int = 64, reads: int = 256) -> list[tuple[ServoPacket, tuple]]:
        """Up to `budget` servo packets, reading at most `reads` datagrams (garbage is counted, skipped)."""
        packets = []
        for _ in range(reads):
            if len(packets) >= budget:
                break
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable from a reply to a SITL that has gone
                continue
            packet = parse_servo_packet(data)
            if packet is None:
                self.garbage += 1
                log.debug("ardupilot link on port %d: a %d-byte datagram from %s is not a servo packet",
                          self.port, len(data), addr)
                continue
            packets.append((packet, addr))
        return packets

    def send(self, data: bytes, addr) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()
