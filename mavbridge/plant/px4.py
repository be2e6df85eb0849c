"""PX4's MAVLink simulator interface: HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION out,
HIL_ACTUATOR_CONTROLS in, over one TCP connection that PX4 opens to the plant (port 4560 + N).

Lockstep (PX4's simulator_mavlink): PX4's clock is the time_usec of the last HIL_SENSOR; for each
one it answers with HIL_ACTUATOR_CONTROLS stamped with its clock, once its control chain is up.
Until that first answer the plant paces sensors by the wall clock and does not wait, or the boot
would deadlock; after it, the plant steps only when the answer to its last sensor message has come.

Whoever connects first is not taken on trust: every connection is accepted at once and put on
probation, and the first one that speaks MAVLink as PX4 does (a HEARTBEAT, or actuator outputs)
is served. One that says nothing valid within PROBATION seconds is closed, so a client holding
the port with half a frame, or many of them, cannot keep PX4 out.
"""

from __future__ import annotations

import logging
import math
import socket

from quadfmu.core.frames import quaternion_enu_to_ned
from quadfmu.core.sensors import ISA_EXPONENT, ISA_LAPSE, ISA_P0, ISA_T0

from ..clock import Pacer
from ..wire.codec import Decoder
from ..wire.dialect import mavlink as M
from .mavframe import HIL_GPS, HIL_SENSOR, HIL_STATE_QUATERNION, FrameWriter, actuator_frames
from .profiles import PX4
from .vehicle import CONVERT, DECODE, ENCODE, RECEIVE, SEND, PlantVehicle

log = logging.getLogger("mavbridge")

# HIL_SENSOR.fields_updated groups (a group counts only with all its bits set).
ACCEL_BITS, GYRO_BITS, MAG_BITS, BARO_BITS = 0x7, 0x38, 0x1C0, 0x1A00
MAG_BARO_RATE = 50.0  # Hz
GPS_RATE = 10.0  # Hz
ARMED_FLAG = 0x80  # HIL_ACTUATOR_CONTROLS.mode: MAV_MODE_FLAG_SAFETY_ARMED
LOCKSTEP_FLAG = 0x1  # HIL_ACTUATOR_CONTROLS.flags
TESLA_TO_GAUSS = 1e4
MILLI_G = 9.80665e-3  # m/s2
COMPONENT = 51  # the plant's component id on the simulator link (PX4 does not check it)
BOOT_PACE = 1.0  # PX4's boot (before its first answer) runs at real time whatever the speed
PROBATION = 3.0  # s a new connection has to send valid MAVLink before it is closed
MAX_CANDIDATES = 32  # connections on probation at once; beyond, the oldest silent one is closed
SEND_TIMEOUT = 5.0  # s a send may block: a PX4 that stops reading is a lost link
PX4_SPEAKS = {"HEARTBEAT", "HIL_ACTUATOR_CONTROLS"}  # what makes a connection PX4's
MAX_KEPT = 64  # messages kept of a connection on probation

# Positions of PX4.outputs in a vehicle's output values (PlantVehicle.values).
(ACC_X, ACC_Y, ACC_Z, GYRO_X, GYRO_Y, GYRO_Z, MAG_X, MAG_Y, MAG_Z, BARO_P, BARO_T, GPS_LAT, GPS_LON, GPS_ALT,
 GPS_VN, GPS_VE, GPS_VD, VX, VY, VZ, QW, QX, QY, QZ, P, Q, R) = (PX4.outputs.index(n) for n in (
    "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "baro_pressure",
    "baro_temperature", "gps_lat", "gps_lon", "gps_alt", "gps_vn", "gps_ve", "gps_vd", "vx", "vy", "vz",
    "qw", "qx", "qy", "qz", "p", "q", "r"))


def pressure_altitude(pressure: float) -> float:
    """ISA altitude (m) of a static pressure (Pa): the inverse of quadfmu.core.sensors.barometer."""
    return ISA_T0 / ISA_LAPSE * (1.0 - (pressure / ISA_P0) ** (1.0 / ISA_EXPONENT))


def hil_sensor(v, time_usec: int, with_mag_baro: bool) -> tuple:
    """HIL_SENSOR fields (wire order) from the FMU's sensor outputs `v` (PX4.outputs order; FLU,
    SI) in PX4's units (FRD, gauss, hPa, degC)."""
    fields = ACCEL_BITS | GYRO_BITS | ((MAG_BITS | BARO_BITS) if with_mag_baro else 0)
    pressure = v[BARO_P]
    return (time_usec, v[ACC_X], -v[ACC_Y], -v[ACC_Z], v[GYRO_X], -v[GYRO_Y], -v[GYRO_Z],
            v[MAG_X] * TESLA_TO_GAUSS, -v[MAG_Y] * TESLA_TO_GAUSS, -v[MAG_Z] * TESLA_TO_GAUSS,
            pressure / 100.0, 0.0, pressure_altitude(pressure), v[BARO_T] - 273.15, fields, 0)


def hil_gps(v, time_usec: int, eph_m: float, epv_m: float) -> tuple:
    """HIL_GPS fields (wire order): a 3D fix at the FMU's GPS output (degE7, mm, cm/s, cdeg)."""
    vn, ve, vd = v[GPS_VN], v[GPS_VE], v[GPS_VD]
    ground = math.hypot(vn, ve)
    cog = 65535 if ground < 0.05 else int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000
    return (time_usec, int(round(v[GPS_LAT] * 1e7)), int(round(v[GPS_LON] * 1e7)), int(round(v[GPS_ALT] * 1000.0)),
            max(1, int(eph_m * 100)), max(1, int(epv_m * 100)), int(round(ground * 100.0)), _cm(vn), _cm(ve), _cm(vd),
            cog, 3, 12, 0, 0)


def hil_state_quaternion(v, time_usec: int) -> tuple:
    """HIL_STATE_QUATERNION fields (wire order): the true state (NED/FRD), PX4's ground truth."""
    q = quaternion_enu_to_ned(v[QW], v[QX], v[QY], v[QZ])
    vn, ve, vd = v[VY], v[VX], -v[VZ]
    speed = min(int(round(math.sqrt(vn * vn + ve * ve + vd * vd) * 100.0)), 65535)
    return (time_usec, *q, v[P], -v[Q], -v[R], int(round(v[GPS_LAT] * 1e7)), int(round(v[GPS_LON] * 1e7)),
            int(round(v[GPS_ALT] * 1000.0)), _cm(vn), _cm(ve), _cm(vd), speed, speed, _clamp16(v[ACC_X] / MILLI_G),
            _clamp16(-v[ACC_Y] / MILLI_G), _clamp16(-v[ACC_Z] / MILLI_G))


def _speaks_px4(c) -> bool:
    return any(m.get_type() in PX4_SPEAKS for m in c.messages)


def _cm(v: float) -> int:
    return _clamp16(v * 100.0)


def _clamp16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


class StreamDecoder(Decoder):
    """mavbridge's decoder, telling whether a partial packet waits for the next bytes."""

    def has_remainder(self) -> bool:
        return bool(self._remainder)


class _Candidate:
    """A connection on probation: what it sent so far, decoded."""

    __slots__ = ("sock", "since", "decoder", "messages")

    def __init__(self, sock: socket.socket, since: float) -> None:
        self.sock = sock
        self.since = since
        self.decoder = StreamDecoder()
        self.messages: list = []  # the last MAX_KEPT


class Px4Link:
    """The TCP server PX4 connects to: one connection served, others on probation."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.port = port
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((host, port))
        except OSError:
            self.server.close()
            raise
        self.server.listen(64)
        self.server.setblocking(False)
        self.conn: socket.socket | None = None
        self.candidates: dict[int, _Candidate] = {}
        self.writer = FrameWriter(1, COMPONENT)
        self.decoder = StreamDecoder()
        self._old_garbage = 0
        self.connections = 0  # connections served (PX4 boots)
        self.refused = 0  # connections closed on probation (never spoke MAVLink)
        self.disconnects = 0
        self.ground_truth_interval: float | None = None  # s; PX4 asks with SET_MESSAGE_INTERVAL
        self.fds: frozenset[int] = frozenset((self.server.fileno(),))

    def _update_fds(self) -> None:
        fds = {self.server.fileno(), *self.candidates}
        if self.conn is not None:
            fds.add(self.conn.fileno())
        self.fds = frozenset(fds)

    def admit(self, ready, now: float) -> list | None:
        """Accept waiting connections, read those on probation, close the silent ones. When no
        connection is served and one has spoken as PX4, it is served from now on: returns the
        messages it sent so far (else None)."""
        for fd, c in self.candidates.items():
            if fd in ready:
                self._read_candidate(c)
        if self.server.fileno() in ready:
            self._accept(now)
        chosen = None
        for fd, c in list(self.candidates.items()):
            if c.sock is None:
                del self.candidates[fd]
            elif chosen is None and self.conn is None and _speaks_px4(c):
                chosen = c
                del self.candidates[fd]
            elif now - c.since > PROBATION and not _speaks_px4(c):
                log.warning("px4 link on port %d: a connection did not speak as PX4 within %g s: closed",
                            self.port, PROBATION)
                self._close_candidate(c)
                del self.candidates[fd]
        if chosen is not None:
            self._serve(chosen)
        self._update_fds()
        return chosen.messages if chosen is not None else None

    def _accept(self, now: float) -> None:
        while True:
            try:
                sock, _ = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:  # out of descriptors, say: the rest wait in the backlog
                log.warning("px4 link on port %d: accept failed (%s)", self.port, error)
                return
            sock.setblocking(False)
            silent = [fd for fd, c in self.candidates.items() if c.sock is not None and not _speaks_px4(c)]
            if len(self.candidates) >= MAX_CANDIDATES and silent:  # the oldest that has not spoken goes
                self._close_candidate(self.candidates.pop(silent[0]))
            if len(self.candidates) >= MAX_CANDIDATES:
                sock.close()
                self.refused += 1
                continue
            self.candidates[sock.fileno()] = _Candidate(sock, now)

    def _read_candidate(self, c: _Candidate) -> None:
        try:
            data = c.sock.recv(1 << 16)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._close_candidate(c)
            return
        c.messages = (c.messages + c.decoder.stream(data))[-MAX_KEPT:]

    def _close_candidate(self, c: _Candidate) -> None:
        self._old_garbage += c.decoder.counters.bad + c.decoder.counters.unknown
        if not _speaks_px4(c):
            self.refused += 1
        c.sock.close()
        c.sock = None

    def _serve(self, c: _Candidate) -> None:
        sock = c.sock
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(SEND_TIMEOUT)
        self.conn = sock
        self._old_garbage = self.garbage
        self.decoder = c.decoder  # its remainder (a partial packet) carries on
        self.connections += 1
        self.ground_truth_interval = None
        for m in c.messages:
            self._note(m)

    def drop(self, why: str) -> None:
        if self.conn is not None:
            log.warning("px4 link on port %d: %s; waiting for PX4 to connect again", self.port, why)
            self._old_garbage = self.garbage
            self.decoder = StreamDecoder()
            self.conn.close()
            self.conn = None
            self.disconnects += 1
            self._update_fds()

    def send(self, data: bytes) -> bool:
        if self.conn is None:
            return False
        try:
            self.conn.sendall(data)
            return True
        except OSError as error:
            self.drop(f"send failed ({error})")
            return False

    def read(self) -> bytes:
        """What PX4 has sent (b"" if nothing yet); a closed connection is dropped."""
        conn = self.conn
        if conn is None:
            return b""
        try:
            data = conn.recv(1 << 16, socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as error:
            self.drop(f"receive failed ({error})")
            return b""
        if not data:
            self.drop("PX4 closed the connection")
        return data

    def actuators(self, data: bytes) -> list[tuple]:
        """The HIL_ACTUATOR_CONTROLS payloads in `data` (time_usec, flags, controls x16, mode);
        everything else PX4 sends is decoded and handled here, garbage counted and skipped."""
        if not self.decoder.has_remainder():
            found = actuator_frames(data)
            if found is not None:
                return found
        before = self.garbage
        found = []
        for m in self.decoder.stream(data):
            if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                found.append((m.time_usec, m.flags, *m.controls, m.mode))
            else:
                self._note(m)
        if self.garbage != before:
            log.debug("px4 link on port %d: %d chunk(s) of bytes that are not MAVLink skipped", self.port,
                      self.garbage - before)
        return found

    def _note(self, m) -> None:
        if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_SET_MESSAGE_INTERVAL \
                and int(m.param1) == M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
            self.ground_truth_interval = m.param2 * 1e-6 if m.param2 > 0 else None

    @property
    def garbage(self) -> int:
        """Bytes that were not MAVLink, and unknown messages, over all connections."""
        return self._old_garbage + self.decoder.counters.bad + self.decoder.counters.unknown

    def close(self) -> None:
        for c in self.candidates.values():
            c.sock.close()
        self.candidates = {}
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        self.server.close()


class Px4Plant(PlantVehicle):
    """PX4: sensors every step, GPS at 10 Hz, mag and baro at 50 Hz, ground truth when asked."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.link = Px4Link(self.port())
        self.lockstep = False  # PX4 has answered once: from now on, wait for its answers
        self.owed: int | None = None  # time_usec of the sensor message PX4 still has to answer
        self.pacer = Pacer(self.step_size, BOOT_PACE)
        self.answers = 0
        self.unawaited = 0  # answers stamped with a time no sensor message was waiting for
        self._gt_next = 0.0
        noise = self.host.param_values
        self._eph, self._epv = max(noise["gps_noise_h"], 0.3), max(noise["gps_noise_v"], 0.5)
        self._baro_every = max(1, int(round(self.rate / MAG_BARO_RATE)))
        self._gps_every = max(1, int(round(self.rate / GPS_RATE)))

    def service(self, ready, now: float) -> float:
        """Do what can be done now; returns the wall time by which it wants to be called again."""
        link = self.link
        times = self.times
        times.start()
        if link.conn is None or link.candidates or link.server.fileno() in ready:
            first = link.admit(ready, now)
            if first is not None:
                log.info("instance %d: PX4 connected on TCP port %d", self.instance, link.port)
                if self.steps:
                    self.new_flight("PX4 connected again")
                self.steps, self.lockstep, self.owed = 0, False, None
                self.pacer = Pacer(self.step_size, BOOT_PACE)
                self._send_sensors()
                return now
            if link.conn is None:
                return now + 0.5
        conn = link.conn
        if conn.fileno() in ready:
            data = link.read()
            times.lap(RECEIVE)
            if data:
                for a in link.actuators(data):
                    self._actuators(a)
            times.lap(DECODE)
            if link.conn is None:
                return now + 0.5
        if self.owed is not None and self.lockstep:
            self.waiting(now)
            return now + 0.5
        if self.finished:
            return now + 0.5
        wait = self.due(now)
        if wait is not None:
            return wait
        self.step(self.motors)
        self.pacer.stepped(now)
        self._send_sensors()
        return now if not self.lockstep else now + 0.5

    def _actuators(self, a: tuple) -> None:
        """One HIL_ACTUATOR_CONTROLS: (time_usec, flags, controls x16, mode)."""
        if a[0] == self.owed:
            self.owed = None
        elif self.lockstep:
            self.unawaited += 1
            return  # an answer to an earlier message, or a second one to the same: it releases nothing
        # else: PX4's first answers, to sensor messages sent while it booted: lockstep from now on
        mode = a[18]
        self.armed = bool(mode & ARMED_FLAG)
        motors = [0.0, 0.0, 0.0, 0.0]
        for output, rotor in enumerate(self.motor_map):
            v = a[2 + output]
            motors[rotor - 1] = min(1.0, max(0.0, v)) if math.isfinite(v) else 0.0
        self.motors = motors
        if not self.lockstep:  # booted: from now on at the chosen speed
            self.lockstep = True
            self.pacer = Pacer(self.step_size, self.options.speed)
        self.answers += 1
        self.answered()

    @property
    def fds(self) -> frozenset[int]:
        return self.link.fds

    def _send_sensors(self) -> None:
        times = self.times
        v, t = self.values, self.time
        usec = int(round(t * 1e6))
        n = self.steps
        writer = self.link.writer
        sensor = hil_sensor(v, usec, n % self._baro_every == 0)
        times.lap(CONVERT)
        data = writer.frame(HIL_SENSOR, sensor)
        times.lap(ENCODE)
        if n % self._gps_every == 0:
            data += writer.frame(HIL_GPS, hil_gps(v, usec, self._eph, self._epv))
        interval = self.link.ground_truth_interval
        if interval is not None and t >= self._gt_next - 1e-9:
            data += writer.frame(HIL_STATE_QUATERNION, hil_state_quaternion(v, usec))
            self._gt_next = t + interval
        times.lap(CONVERT)
        if self.link.send(data):
            self.owed = usec
        times.lap(SEND)

    def counters(self) -> dict:
        return {"answers": self.answers, "unawaited_answers": self.unawaited, "connections": self.link.connections,
                "refused_connections": self.link.refused, "disconnects": self.link.disconnects,
                "garbage": self.link.garbage}

    def close(self) -> None:
        self.link.close()
        super().close()
