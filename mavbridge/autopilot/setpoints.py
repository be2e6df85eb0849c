"""Incoming setpoint messages -> validated setpoints (ENU/FLU) -> quad.fmu input dicts.

MAVLink setpoints are NED/FRD; they are converted with quadfmu.core.frames. Anything non-finite
or out of range raises SetpointError (the message is then dropped and counted); quaternions
are normalised, or refused when far from unit length; thrust is clamped to [0, 1].
Input names are quad.fmu's (quadfmu/fmu/variables.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadfmu.core.codes import Mode
from quadfmu.core.frames import euler_from_quaternion, euler_ned_to_enu, ned_to_enu

from ..contract import FMU_INPUTS
from ..wire.dialect import mavlink as M

# --- quad.fmu inputs -----------------------------------------------------------------------
# thrust_ref = 0 tells the FMU to hold the weight, so "no thrust" is this small positive force.
MIN_THRUST = 1e-6  # N

# --- limits of what a setpoint may ask for ----------------------------------------------------
MAX_TILT = math.radians(60.0)  # attitude setpoints beyond this roll or pitch are refused
MAX_DISTANCE = 10_000.0  # m from home, per axis
MAX_SPEED = 20.0  # m/s per axis
MAX_YAW_RATE = 2.0 * math.pi  # rad/s
QUATERNION_NORM_RANGE = (0.5, 1.5)  # normalised inside, refused outside

_ATT_IGNORE_THROTTLE = M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
_ATT_IGNORE_ATTITUDE = M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_POS_IGNORE = (1, 2, 4)  # POSITION_TARGET_TYPEMASK_X/Y/Z_IGNORE
_VEL_IGNORE = (8, 16, 32)
_YAW_IGNORE = M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE_IGNORE = M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
_FRAMES_ABSOLUTE = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED)
_FRAMES_POSITION_OFFSET_NED = (M.MAV_FRAME_LOCAL_OFFSET_NED,)
_FRAMES_POSITION_OFFSET_HEADING = (M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD)
_FRAMES_VELOCITY_HEADING = (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD)
SUPPORTED_FRAMES = _FRAMES_ABSOLUTE + _FRAMES_POSITION_OFFSET_NED + _FRAMES_POSITION_OFFSET_HEADING


class SetpointError(ValueError):
    """A setpoint message that cannot be honoured; the text says why."""


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise SetpointError(f"{name} is not finite ({v!r})")


def fmu_inputs(mode: Mode, **values: float) -> dict:
    """A complete quad.fmu input dict: everything not given is 0."""
    inputs = dict.fromkeys(FMU_INPUTS, 0.0)
    inputs["mode"] = int(mode)
    for name, v in values.items():
        if name not in inputs:
            raise KeyError(name)
        inputs[name] = float(v)
    return inputs


def rotors_stopped() -> dict:
    return fmu_inputs(Mode.ROTOR_SPEEDS)


def rotor_inputs(omegas) -> dict:
    return fmu_inputs(Mode.ROTOR_SPEEDS, **{f"omega{i}": w for i, w in enumerate(omegas, start=1)})


def attitude_inputs(phi: float, theta: float, psi: float, thrust_ref: float) -> dict:
    """Mode 1: ZYX Euler setpoints (ENU/FLU) and collective thrust in N (0 = hold the weight)."""
    return fmu_inputs(Mode.ATTITUDE, phi_ref=phi, theta_ref=theta, psi_ref=psi, thrust_ref=thrust_ref)


def position_inputs(x: float, y: float, z: float, psi: float) -> dict:
    """Mode 2: position (ENU) and yaw setpoints."""
    return fmu_inputs(Mode.POSITION, x_ref=x, y_ref=y, z_ref=z, psi_ref=psi)


def thrust_newton(fraction: float | None, max_thrust: float) -> float:
    """thrust_ref for a thrust fraction of 4 k omega_max^2; None means hold the weight (0)."""
    if fraction is None:
        return 0.0
    return max(min(max(fraction, 0.0), 1.0) * max_thrust, MIN_THRUST)


# --- SET_ATTITUDE_TARGET ----------------------------------------------------------------------
@dataclass(frozen=True)
class AttitudeSetpoint:
    phi: float  # rad, ZYX Euler angles of FLU in ENU
    theta: float
    psi: float
    thrust: float | None  # fraction of the maximum collective thrust, None = hold the weight


def normalised_quaternion(q) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in q)
    _finite("quaternion", w, x, y, z)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    lo, hi = QUATERNION_NORM_RANGE
    if not lo <= norm <= hi:
        raise SetpointError(f"quaternion norm {norm:.3g} is not close to 1")
    return w / norm, x / norm, y / norm, z / norm


def attitude_setpoint(msg) -> AttitudeSetpoint:
    """SET_ATTITUDE_TARGET (quaternion FRD -> NED, thrust fraction) -> ENU/FLU setpoint."""
    mask = int(msg.type_mask)
    if mask & _ATT_IGNORE_ATTITUDE:
        raise SetpointError("attitude ignored: body-rate-only attitude targets are not supported")
    roll, pitch, yaw = euler_from_quaternion(*normalised_quaternion(msg.q))
    if abs(roll) > MAX_TILT or abs(pitch) > MAX_TILT:
        raise SetpointError(f"tilt beyond {math.degrees(MAX_TILT):.0f} deg "
                            f"(roll {math.degrees(roll):.1f}, pitch {math.degrees(pitch):.1f})")
    phi, theta, psi = euler_ned_to_enu(roll, pitch, yaw)
    thrust = None
    if not mask & _ATT_IGNORE_THROTTLE:
        _finite("thrust", msg.thrust)
        thrust = min(max(float(msg.thrust), 0.0), 1.0)
    return AttitudeSetpoint(phi, theta, psi, thrust)


# --- SET_POSITION_TARGET_LOCAL_NED ------------------------------------------------------------
@dataclass(frozen=True)
class PositionSetpoint:
    """Per ENU axis: a position (m) or a velocity (m/s) to integrate, or neither (hold)."""

    position: tuple  # (x, y, z) ENU, None per axis when not commanded
    velocity: tuple  # (vx, vy, vz) ENU, None per axis when not commanded
    psi: float | None  # yaw (ENU, rad) or None
    yaw_rate: float | None  # ENU (counter-clockwise) rad/s or None


def _heading_to_ned(forward: float, right: float, yaw_ned: float) -> tuple[float, float]:
    c, s = math.cos(yaw_ned), math.sin(yaw_ned)
    return forward * c - right * s, forward * s + right * c


def position_setpoint(msg, state: dict) -> PositionSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED -> per-axis ENU targets. `state`: quad.fmu outputs (ENU)."""
    frame = int(msg.coordinate_frame)
    if frame not in SUPPORTED_FRAMES:
        raise SetpointError(f"coordinate frame {frame} not supported")
    mask = int(msg.type_mask)
    yaw_ned = 0.5 * math.pi - float(state.get("psi", 0.0))
    pos_given = [not mask & b for b in _POS_IGNORE]
    vel_given = [not mask & b for b in _VEL_IGNORE]
    ned_pos = [float(msg.x), float(msg.y), float(msg.z)]
    ned_vel = [float(msg.vx), float(msg.vy), float(msg.vz)]
    for name, given, values in (("position", pos_given, ned_pos), ("velocity", vel_given, ned_vel)):
        for g, v in zip(given, values):
            if g:
                _finite(name, v)
    if frame in _FRAMES_POSITION_OFFSET_HEADING and any(pos_given[:2]):
        n, e = _heading_to_ned(ned_pos[0] if pos_given[0] else 0.0, ned_pos[1] if pos_given[1] else 0.0, yaw_ned)
        ned_pos[0], ned_pos[1] = n, e
        pos_given[0] = pos_given[1] = True
    if frame in _FRAMES_POSITION_OFFSET_NED + _FRAMES_POSITION_OFFSET_HEADING:
        here = (state["y"], state["x"], -state["z"])  # NED
        ned_pos = [p + h for p, h in zip(ned_pos, here)]
    if frame in _FRAMES_VELOCITY_HEADING and any(vel_given[:2]):
        n, e = _heading_to_ned(ned_vel[0] if vel_given[0] else 0.0, ned_vel[1] if vel_given[1] else 0.0, yaw_ned)
        ned_vel[0], ned_vel[1] = n, e
        vel_given[0] = vel_given[1] = True
    for g, v in zip(pos_given, ned_pos):
        if g and abs(v) > MAX_DISTANCE:
            raise SetpointError(f"position {v:.1f} m beyond {MAX_DISTANCE:.0f} m")
    for g, v in zip(vel_given, ned_vel):
        if g and abs(v) > MAX_SPEED:
            raise SetpointError(f"velocity {v:.1f} m/s beyond {MAX_SPEED:.0f} m/s")
    # NED (north, east, down) -> ENU (x east, y north, z up), axis by axis.
    pos_enu = ned_to_enu(*ned_pos)
    vel_enu = ned_to_enu(*ned_vel)
    given_enu_pos = (pos_given[1], pos_given[0], pos_given[2])
    given_enu_vel = (vel_given[1], vel_given[0], vel_given[2])
    position = tuple(p if g else None for p, g in zip(pos_enu, given_enu_pos))
    velocity = tuple(v if g else None for v, g in zip(vel_enu, given_enu_vel))
    psi = yaw_rate = None
    if not mask & _YAW_IGNORE:
        _finite("yaw", msg.yaw)
        psi = 0.5 * math.pi - float(msg.yaw)
    if not mask & _YAW_RATE_IGNORE:
        _finite("yaw rate", msg.yaw_rate)
        if abs(msg.yaw_rate) > MAX_YAW_RATE:
            raise SetpointError(f"yaw rate {msg.yaw_rate:.2f} rad/s beyond {MAX_YAW_RATE:.2f}")
        yaw_rate = -float(msg.yaw_rate)
    return PositionSetpoint(position, velocity, psi, yaw_rate)


# --- SET_ACTUATOR_CONTROL_TARGET --------------------------------------------------------------
@dataclass(frozen=True)
class RotorSetpoint:
    omega: tuple  # rad/s, rotors 1..4


def rotor_setpoint(msg, omega_max: float) -> RotorSetpoint:
    """controls[0..3] of group 0 are rotors 1..4 as a fraction of omega_max; below 0 means stopped."""
    if int(msg.group_mlx) != 0:
        raise SetpointError(f"actuator control group {msg.group_mlx} not supported (rotors are group 0)")
    controls = [float(c) for c in msg.controls[:4]]
    _finite("actuator control", *controls)
    for c in controls:
        if abs(c) > 1.0:
            raise SetpointError(f"actuator control {c:.3g} outside [-1, 1]")
    return RotorSetpoint(tuple(max(c, 0.0) * omega_max for c in controls))


# --- sticks: MANUAL_CONTROL and RC_CHANNELS_OVERRIDE ----------------------------------------
@dataclass(frozen=True)
class Sticks:
    """Normalised sticks: roll right +, pitch forward (nose down) +, yaw clockwise +, throttle 0..1."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.5


_AXIS_INVALID = 32767  # MANUAL_CONTROL: INT16_MAX marks an unused axis


def sticks_from_manual_control(msg, previous: Sticks | None) -> Sticks:
    prev = previous or Sticks()
    values = {}
    for field_name, axis, default in (("y", "roll", prev.roll), ("x", "pitch", prev.pitch),
                                      ("r", "yaw", prev.yaw), ("z", "throttle", prev.throttle)):
        raw = int(getattr(msg, field_name))
        if raw == _AXIS_INVALID:
            values[axis] = default
            continue
        if not -1000 <= raw <= 1000:
            raise SetpointError(f"MANUAL_CONTROL {field_name}={raw} outside [-1000, 1000]")
        values[axis] = max(raw, 0) / 1000.0 if axis == "throttle" else raw / 1000.0
    return Sticks(**values)


RC_ROLL, RC_PITCH, RC_THROTTLE, RC_YAW = 1, 2, 3, 4  # channel map (PX4 defaults, AETR)


def sticks_from_rc_override(msg, previous: Sticks | None) -> Sticks:
    """Channels 1-4 (PWM 1000..2000 us; 0 or 65535 = not overridden); channel 2 high = nose down."""
    prev = previous or Sticks()
    values = {"roll": prev.roll, "pitch": prev.pitch, "yaw": prev.yaw, "throttle": prev.throttle}
    for ch, axis in ((RC_ROLL, "roll"), (RC_PITCH, "pitch"), (RC_YAW, "yaw"), (RC_THROTTLE, "throttle")):
        raw = int(getattr(msg, f"chan{ch}_raw"))
        if raw in (0, 65535):
            continue
        if not 800 <= raw <= 2200:
            raise SetpointError(f"RC channel {ch} = {raw} us outside [800, 2200]")
        u = (min(max(raw, 1000), 2000) - 1000) / 1000.0  # 0..1
        values[axis] = u if axis == "throttle" else 2.0 * u - 1.0
    return Sticks(**values)


def stabilized_thrust_fraction(throttle: float, hover_fraction: float) -> float:
    """Throttle stick -> thrust fraction, with mid stick at the hover thrust (like PX4's MPC_THR_CURVE)."""
    throttle = min(max(throttle, 0.0), 1.0)
    if throttle <= 0.5:
        return 2.0 * throttle * hover_fraction
    return hover_fraction + (throttle - 0.5) * 2.0 * (1.0 - hover_fraction)
