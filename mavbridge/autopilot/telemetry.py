"""Vehicle state (quad.fmu outputs, ENU/FLU) -> MAVLink telemetry (NED/FRD), on a schedule.

Intervals run in simulation time: at --speed 2 a 50 Hz message arrives 100 times a wall second,
50 times a simulated one, and every time stamp is simulation time. SET_MESSAGE_INTERVAL
changes an interval (-1 off, 0 default); REQUEST_MESSAGE builds any message here once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quadfmu.core.frames import (
    enu_to_ned,
    euler_enu_to_ned,
    euler_from_quaternion,
    quaternion_enu_to_ned,
    rates_flu_to_frd,
)
from quadfmu.core.params import Params

from ..geo import PX4_SITL_HOME, Home, ned_to_geodetic
from ..wire.dialect import mavlink as M
from . import modes

# Default rates (Hz), PX4 SITL's (docs/mavlink.md); 0 = only on request.
DEFAULT_RATES = {
    "HEARTBEAT": 1.0,
    "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "GLOBAL_POSITION_INT": 50.0,
    "SYS_STATUS": 1.0,
    "BATTERY_STATUS": 1.0,
    "GPS_RAW_INT": 5.0,
    "VFR_HUD": 4.0,
    "EXTENDED_SYS_STATE": 5.0,
    "HOME_POSITION": 1.0,
    "SERVO_OUTPUT_RAW": 10.0,
    "CURRENT_MODE": 1.0,
    "ACTUATOR_OUTPUT_STATUS": 0.0,
    "HIL_STATE_QUATERNION": 0.0,
    "POSITION_TARGET_LOCAL_NED": 0.0,
    "AVAILABLE_MODES_MONITOR": 0.5,
}

_SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
            | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
            | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY)
_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
CELLS, CELL_MV = 4, 4200  # the battery is not modelled: a full 4S pack, always


@dataclass
class Context:
    """What telemetry needs besides the FMU outputs; the autopilot fills it in."""

    time: float = 0.0  # simulation time (s)
    home: Home = PX4_SITL_HOME
    armed: bool = False
    mode: modes.FlightMode = modes.POSITION
    intended_mode: modes.FlightMode = modes.POSITION
    landed_state: int = M.MAV_LANDED_STATE_ON_GROUND
    system_status: int = M.MAV_STATE_STANDBY
    healthy: bool = True  # FMU state valid
    armable: bool = True
    max_thrust: float = Params().max_thrust  # N, 4 k omega_max^2
    omega_max: float = Params.omega_max
    accel: tuple = (0.0, 0.0, 0.0)  # ENU inertial acceleration (m/s2), for HIL_STATE_QUATERNION
    target: tuple | None = None  # (x, y, z, psi) ENU position setpoint, when there is one
    load: float = 0.0  # share of the real-time budget the loop used
    link: dict = field(default_factory=dict)  # receive counters (codec.RxCounters.as_dict())
    modes_seq: int = 0


def _ms(t: float) -> int:
    return int(round(t * 1000.0)) & 0xFFFFFFFF


def _us(t: float) -> int:
    return int(round(t * 1e6))


def _clamp_int(v: float, lo: int, hi: int) -> int:
    if not math.isfinite(v):
        return 0
    return int(min(max(round(v), lo), hi))


def _i32(v: float) -> int:
    return _clamp_int(v, -2**31, 2**31 - 1)


def _e7(deg: float) -> int:
    """Degrees -> degE7 (int32)."""
    return _i32(deg * 1e7)


def _cms(v: float) -> int:
    """m/s -> cm/s as int16."""
    return _clamp_int(v * 100.0, -32768, 32767)


def _u16(v: float) -> int:
    return _clamp_int(v, 0, 65535)


def _milli_g(v: float) -> int:
    return _clamp_int(v / 9.80665 * 1000.0, -32768, 32767)


def _euler_ned(s: dict) -> tuple:
    """(roll, pitch, yaw) FRD/NED in MAVLink's ranges: roll and yaw in [-pi, pi], pitch in
    [-pi/2, pi/2]. From the attitude quaternion, not the FMU's Euler angles, which formulation 1
    integrates without wrapping (a vehicle that rolled twice reports phi = 4 pi)."""
    return euler_enu_to_ned(*euler_from_quaternion(s["qw"], s["qx"], s["qy"], s["qz"]))


def _yaw_ned(s: dict) -> float:
    return _euler_ned(s)[2]


def _heading_cdeg(s: dict) -> int:
    return _clamp_int(math.degrees(_yaw_ned(s)) * 100.0, -36000, 72000) % 36000


def _geodetic(s: dict, ctx: Context):
    n, e, d = enu_to_ned(s["x"], s["y"], s["z"])
    return ned_to_geodetic(n, e, d, ctx.home)


STATUSTEXT_LEN = 50


def statustext_chunks(text: str) -> list[bytes]:
    """A text as STATUSTEXT chunks of 50 bytes (MAVLink: a text that fills its last chunk is
    ended by an empty one); split on character boundaries, so every chunk is valid UTF-8."""
    chunks, current = [], b""
    for ch in text:
        b = ch.encode()
        if len(current) + len(b) > STATUSTEXT_LEN:
            chunks.append(current)
            current = b""
        current += b
    chunks.append(current)
    if len(chunks) > 1 and len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    return chunks


# --- builders: (state, ctx) -> message ------------------------------------------------------
def heartbeat(s, ctx):
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC,
                                       modes.base_mode(ctx.mode, ctx.armed), ctx.mode.custom_mode,
                                       ctx.system_status, 3)


def attitude(s, ctx):
    roll, pitch, yaw = _euler_ned(s)
    p, q, r = rates_flu_to_frd(s["p"], s["q"], s["r"])
    return M.MAVLink_attitude_message(_ms(ctx.time), roll, pitch, yaw, p, q, r)


def attitude_quaternion(s, ctx):
    qw, qx, qy, qz = quaternion_enu_to_ned(s["qw"], s["qx"], s["qy"], s["qz"])
    if qw < 0.0:  # same rotation, the customary sign
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    p, q, r = rates_flu_to_frd(s["p"], s["q"], s["r"])
    return M.MAVLink_attitude_quaternion_message(_ms(ctx.time), qw, qx, qy, qz, p, q, r, [0.0] * 4)


def local_position_ned(s, ctx):
    n, e, d = enu_to_ned(s["x"], s["y"], s["z"])
    vn, ve, vd = enu_to_ned(s["vx"], s["vy"], s["vz"])
    return M.MAVLink_local_position_ned_message(_ms(ctx.time), n, e, d, vn, ve, vd)


def global_position_int(s, ctx):
    lat, lon, alt = _geodetic(s, ctx)
    vn, ve, vd = enu_to_ned(s["vx"], s["vy"], s["vz"])
    return M.MAVLink_global_position_int_message(
        _ms(ctx.time), _e7(lat), _e7(lon), _i32(alt * 1000.0),
        _i32(s["z"] * 1000.0), _cms(vn), _cms(ve), _cms(vd), _heading_cdeg(s))


def gps_raw_int(s, ctx):
    lat, lon, alt = _geodetic(s, ctx)
    vn, ve, _ = enu_to_ned(s["vx"], s["vy"], s["vz"])
    ground = math.hypot(vn, ve)
    cog = _clamp_int(math.degrees(math.atan2(ve, vn)) * 100.0, -36000, 72000) % 36000 if ground > 0.1 else 65535
    return M.MAVLink_gps_raw_int_message(
        _us(ctx.time), M.GPS_FIX_TYPE_3D_FIX, _e7(lat), _e7(lon),
        _i32(alt * 1000.0), 80, 120, _clamp_int(ground * 100.0, 0, 65534), cog, 12,
        _i32(alt * 1000.0), 300, 500, 100, 0, 0)


def vfr_hud(s, ctx):
    _, _, alt = _geodetic(s, ctx)
    ground = math.hypot(s["vx"], s["vy"])
    heading = _clamp_int(math.degrees(_yaw_ned(s)), -360, 720) % 360
    throttle = _clamp_int(100.0 * s.get("thrust", 0.0) / ctx.max_thrust, 0, 100) if ctx.armed else 0
    return M.MAVLink_vfr_hud_message(ground, ground, heading, throttle, alt, s["vz"])


def sys_status(s, ctx):
    health = _SENSORS | (_PREARM if ctx.armable else 0)
    if not ctx.healthy:
        health &= ~(M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)
    link = ctx.link
    return M.MAVLink_sys_status_message(
        _SENSORS | _PREARM, _SENSORS | _PREARM, health, _u16(ctx.load * 1000.0), CELLS * CELL_MV, -1, 100, 0,
        _u16(link.get("bad", 0) + link.get("unknown", 0)), _u16(link.get("unsigned", 0)),
        _u16(link.get("bad_signature", 0)), _u16(link.get("replayed", 0)), _u16(link.get("setpoints_rejected", 0)))


def battery_status(s, ctx):
    voltages = [CELL_MV] * CELLS + [65535] * (10 - CELLS)
    return M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 32767,
                                            voltages, -1, -1, -1, 100, 0, M.MAV_BATTERY_CHARGE_STATE_OK)


def extended_sys_state(s, ctx):
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, ctx.landed_state)


def home_position(s, ctx):
    h = ctx.home
    return M.MAVLink_home_position_message(_e7(h.lat), _e7(h.lon), _i32(h.alt * 1000),
                                           0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, _us(ctx.time))


def _rotor_speeds(s):
    return [float(s.get(f"omega{i}_out", 0.0)) for i in range(1, 5)]


def servo_output_raw(s, ctx):
    pwm = [_clamp_int(1000.0 + 1000.0 * w / ctx.omega_max, 1000, 2000) for w in _rotor_speeds(s)]
    return M.MAVLink_servo_output_raw_message(_us(ctx.time) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)


def actuator_output_status(s, ctx):
    return M.MAVLink_actuator_output_status_message(_us(ctx.time), 4, _rotor_speeds(s) + [0.0] * 28)


def hil_state_quaternion(s, ctx):
    q = attitude_quaternion(s, ctx)
    lat, lon, alt = _geodetic(s, ctx)
    vn, ve, vd = enu_to_ned(s["vx"], s["vy"], s["vz"])
    # specific force in the body frame: B^T (a - g), ENU -> FLU, then FLU -> FRD, in mG
    ax, ay, az = ctx.accel
    fx, fy, fz = ax, ay, az + 9.80665
    qw, qx, qy, qz = s["qw"], s["qx"], s["qy"], s["qz"]
    r = ((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
         (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
         (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)))
    bx = r[0][0] * fx + r[1][0] * fy + r[2][0] * fz
    by = r[0][1] * fx + r[1][1] * fy + r[2][1] * fz
    bz = r[0][2] * fx + r[1][2] * fy + r[2][2] * fz
    speed = _clamp_int(math.sqrt(vn * vn + ve * ve + vd * vd) * 100.0, 0, 65535)
    return M.MAVLink_hil_state_quaternion_message(
        _us(ctx.time), [q.q1, q.q2, q.q3, q.q4], q.rollspeed, q.pitchspeed, q.yawspeed,
        _e7(lat), _e7(lon), _i32(alt * 1000.0),
        _cms(vn), _cms(ve), _cms(vd), speed, speed, _milli_g(bx), _milli_g(-by), _milli_g(-bz))


# POSITION_TARGET_LOCAL_NED carries positions and yaw: velocity, acceleration and yaw rate are ignored.
_TARGET_POSITION_AND_YAW = (M.POSITION_TARGET_TYPEMASK_VX_IGNORE | M.POSITION_TARGET_TYPEMASK_VY_IGNORE
                            | M.POSITION_TARGET_TYPEMASK_VZ_IGNORE | M.POSITION_TARGET_TYPEMASK_AX_IGNORE
                            | M.POSITION_TARGET_TYPEMASK_AY_IGNORE | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
                            | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


def position_target_local_ned(s, ctx):
    nan = math.nan
    if ctx.target is None:
        n = e = d = yaw = nan
    else:
        x, y, z, psi = ctx.target
        n, e, d = enu_to_ned(x, y, z)
        yaw = euler_enu_to_ned(0.0, 0.0, psi)[2]
    return M.MAVLink_position_target_local_ned_message(_ms(ctx.time), M.MAV_FRAME_LOCAL_NED,
                                                       _TARGET_POSITION_AND_YAW, n, e, d,
                                                       nan, nan, nan, nan, nan, nan, yaw, nan)


def current_mode(s, ctx):
    return M.MAVLink_current_mode_message(ctx.mode.standard_mode, ctx.mode.custom_mode, ctx.intended_mode.custom_mode)


def available_modes_monitor(s, ctx):
    return M.MAVLink_available_modes_monitor_message(ctx.modes_seq)


def available_modes(index: int):
    """AVAILABLE_MODES for mode `index` (1-based)."""
    m = modes.MODES[index - 1]
    return M.MAVLink_available_modes_message(len(modes.MODES), index, m.standard_mode, m.custom_mode,
                                             m.properties, m.name.encode())


BUILDERS = {
    "HEARTBEAT": heartbeat,
    "ATTITUDE": attitude,
    "ATTITUDE_QUATERNION": attitude_quaternion,
    "LOCAL_POSITION_NED": local_position_ned,
    "GLOBAL_POSITION_INT": global_position_int,
    "GPS_RAW_INT": gps_raw_int,
    "VFR_HUD": vfr_hud,
    "SYS_STATUS": sys_status,
    "BATTERY_STATUS": battery_status,
    "EXTENDED_SYS_STATE": extended_sys_state,
    "HOME_POSITION": home_position,
    "SERVO_OUTPUT_RAW": servo_output_raw,
    "ACTUATOR_OUTPUT_STATUS": actuator_output_status,
    "HIL_STATE_QUATERNION": hil_state_quaternion,
    "POSITION_TARGET_LOCAL_NED": position_target_local_ned,
    "CURRENT_MODE": current_mode,
    "AVAILABLE_MODES_MONITOR": available_modes_monitor,
}
MESSAGE_IDS = {getattr(M, f"MAVLINK_MSG_ID_{name}"): name for name in BUILDERS}
NAMES = {name: msg_id for msg_id, name in MESSAGE_IDS.items()}


class Schedule:
    """Per-message intervals in simulation time."""

    def __init__(self, rates: dict | None = None) -> None:
        rates = dict(DEFAULT_RATES if rates is None else rates)
        self.default = {n: (1.0 / r if r > 0 else None) for n, r in rates.items()}
        self.interval = dict(self.default)
        self.next_due: dict[str, float] = {}

    def set_interval_us(self, msg_id: int, interval_us: float, now: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL; False if the message is not one we stream or the value is bad."""
        name = MESSAGE_IDS.get(msg_id)
        if name is None or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            self.interval[name] = None
        elif interval_us == 0:
            self.interval[name] = self.default.get(name)
        elif interval_us > 0:
            self.interval[name] = interval_us * 1e-6
        else:
            return False
        self.next_due[name] = now
        return True

    def interval_us(self, msg_id: int) -> int | None:
        """MESSAGE_INTERVAL's value: us, -1 when off; None for a message we do not know."""
        name = MESSAGE_IDS.get(msg_id)
        if name is None:
            return None
        iv = self.interval.get(name)
        return -1 if iv is None else int(round(iv * 1e6))

    def due(self, now: float) -> list[str]:
        out = []
        eps = 1e-9
        for name, iv in self.interval.items():
            if iv is None:
                continue
            nxt = self.next_due.get(name, now)
            if now + eps >= nxt:
                out.append(name)
                nxt += iv
                if nxt <= now + eps:  # fell behind (interval shorter than a step): no bursts
                    nxt = now + iv
                self.next_due[name] = nxt
        return out


def build(name: str, state: dict, ctx: Context):
    return BUILDERS[name](state, ctx)
