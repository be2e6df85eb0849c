"""PX4's MAVLink simulator interface: HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION out,
HIL_ACTUATOR_CONTROLS in, over one TCP connection that PX4 opens to the plant (port 4560 + N).

Lockstep (PX4's simulator_mavlink): PX4's clock is the time_usec of the last HIL_SENSOR; for each
one it answers with exactly one HIL_ACTUATOR_CONTROLS carrying the same time_usec, once its
control chain is up. Until that first answer the plant paces sensors by the wall clock and does
not wait, or the boot would deadlock; after it, the plant steps only when the answer to its last
sensor message has come.
"""

from __future__ import annotations

import logging
import math
import socket

from quadfmu.core.frames import quaternion_enu_to_ned
from quadfmu.core.sensors import ISA_EXPONENT, ISA_LAPSE, ISA_P0, ISA_T0

from ..wire.codec import Decoder, Encoder
from ..wire.dialect import mavlink as M

log = logging.getLogger("mavbridge")

# HIL_SENSOR.fields_updated groups (a group counts only with all its bits set).
ACCEL_BITS, GYRO_BITS, MAG_BITS, BARO_BITS = 0x7, 0x38, 0x1C0, 0x1A00
MAG_BARO_RATE = 50.0  # Hz
GPS_RATE = 10.0  # Hz
ARMED_FLAG = 0x80  # HIL_ACTUATOR_CONTROLS.mode: MAV_MODE_FLAG_SAFETY_ARMED
LOCKSTEP_FLAG = 0x1  # HIL_ACTUATOR_CONTROLS.flags
TESLA_TO_GAUSS = 1e4
COMPONENT = 51  # the plant's component id on the simulator link (PX4 does not check it)


def pressure_altitude(pressure: float) -> float:
    """ISA altitude (m) of a static pressure (Pa): the inverse of quadfmu.core.sensors.barometer."""
    return ISA_T0 / ISA_LAPSE * (1.0 - (pressure / ISA_P0) ** (1.0 / ISA_EXPONENT))


def hil_sensor(out: dict, time_usec: int, with_mag_baro: bool):
    """HIL_SENSOR from the FMU's sensor outputs (FLU, SI) in PX4's units (FRD, gauss, hPa, degC)."""
    fields = ACCEL_BITS | GYRO_BITS | ((MAG_BITS | BARO_BITS) if with_mag_baro else 0)
    pressure = out["baro_pressure"]
    return M.MAVLink_hil_sensor_message(
        time_usec, out["acc_x"], -out["acc_y"], -out["acc_z"], out["gyro_x"], -out["gyro_y"], -out["gyro_z"],
        out["mag_x"] * TESLA_TO_GAUSS, -out["mag_y"] * TESLA_TO_GAUSS, -out["mag_z"] * TESLA_TO_GAUSS,
        pressure / 100.0, 0.0, pressure_altitude(pressure), out["baro_temperature"] - 273.15, fields, 0)


def hil_gps(out: dict, time_usec: int, eph_m: float, epv_m: float):
    """HIL_GPS: a 3D fix at the FMU's GPS output (degE7, mm, cm/s, cdeg)."""
    vn, ve, vd = out["gps_vn"], out["gps_ve"], out["gps_vd"]
    ground = math.hypot(vn, ve)
    cog = 65535 if ground < 0.05 else int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000
    return M.MAVLink_hil_gps_message(
        time_usec, 3, int(round(out["gps_lat"] * 1e7)), int(round(out["gps_lon"] * 1e7)),
        int(round(out["gps_alt"] * 1000.0)), max(1, int(eph_m * 100)), max(1, int(epv_m * 100)),
        int(round(ground * 100.0)), _cm(vn), _cm(ve), _cm(vd), cog, 12, 0, 0)


def hil_state_quaternion(out: dict, time_usec: int):
    """HIL_STATE_QUATERNION: the true state (NED/FRD), PX4's ground truth."""
    q = quaternion_enu_to_ned(out["qw"], out["qx"], out["qy"], out["qz"])
    vn, ve, vd = out["vy"], out["vx"], -out["vz"]
    speed = int(round(math.sqrt(vn * vn + ve * ve + vd * vd) * 100.0))
    g = 9.80665e-3  # m/s2 per milli-g
    return M.MAVLink_hil_state_quaternion_message(
        time_usec, list(q), out["p"], -out["q"], -out["r"], int(round(out["gps_lat"] * 1e7)),
        int(round(out["gps_lon"] * 1e7)), int(round(out["gps_alt"] * 1000.0)), _cm(vn), _cm(ve), _cm(vd),
        min(speed, 65535), min(speed, 65535), _clamp16(out["acc_x"] / g), _clamp16(-out["acc_y"] / g),
        _clamp16(-out["acc_z"] / g))


def _cm(v: float) -> int:
    return _clamp16(v * 100.0)


def _clamp16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


class Px4Link:
    """The TCP server PX4 connects to; one connection at a time, garbage and restarts survived."""

    def __init__(self, port: int, host: str = "127.0.0.1") -> None:
        self.port = port
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((host, port))
        except OSError:
            self.server.close()
            raise
        self.server.listen(1)
        self.server.setblocking(False)
        self.conn: socket.socket | None = None
        self.encoder = Encoder(1, COMPONENT)
        self.decoder = Decoder()
        self._old_garbage = 0
        self.connections = 0
        self.disconnects = 0
        self.ground_truth_interval: float | None = None  # s; PX4 asks with SET_MESSAGE_INTERVAL

    def filenos(self) -> list[int]:
        return [self.conn.fileno()] if self.conn is not None else [self.server.fileno()]

    def accept(self) -> bool:
        """Take a waiting connection from PX4 (a new boot of it); True if one came."""
        try:
            conn, _ = self.server.accept()
        except (BlockingIOError, InterruptedError):
            return False
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(5.0)  # sends block at most this long; a PX4 that stops reading is a lost link
        self.conn = conn
        self._old_garbage = self.garbage
        self.decoder = Decoder()  # nothing of a previous connection's partial packet carries over
        self.connections += 1
        self.ground_truth_interval = None
        return True

    def drop(self, why: str) -> None:
        if self.conn is not None:
            log.warning("px4 link on port %d: %s; waiting for PX4 to connect again", self.port, why)
            self.conn.close()
            self.conn = None
            self.disconnects += 1

    def send(self, *messages) -> bool:
        if self.conn is None:
            return False
        try:
            self.conn.sendall(b"".join(self.encoder.encode(m) for m in messages))
            return True
        except OSError as error:
            self.drop(f"send failed ({error})")
            return False

    def receive(self) -> list:
        """Whatever PX4 has sent, decoded; a closed connection is dropped."""
        if self.conn is None:
            return []
        try:
            self.conn.setblocking(False)
            data = self.conn.recv(1 << 16)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError as error:
            self.drop(f"receive failed ({error})")
            return []
        finally:
            if self.conn is not None:
                self.conn.settimeout(5.0)
        if not data:
            self.drop("PX4 closed the connection")
            return []
        before = self.garbage
        messages = self.decoder.stream(data)
        if self.garbage != before:
            log.debug("px4 link on port %d: %d chunk(s) of bytes that are not MAVLink skipped", self.port,
                      self.garbage - before)
        for m in messages:
            if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_SET_MESSAGE_INTERVAL \
                    and int(m.param1) == M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION:
                self.ground_truth_interval = m.param2 * 1e-6 if m.param2 > 0 else None
        return messages

    @property
    def garbage(self) -> int:
        """Bytes that were not MAVLink, and unknown messages, over all connections."""
        return self._old_garbage + self.decoder.counters.bad + self.decoder.counters.unknown

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        self.server.close()
