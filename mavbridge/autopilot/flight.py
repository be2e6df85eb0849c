"""Guidance: the flight mode, the vehicle state and the latest sticks or setpoints -> quad.fmu inputs.

    disarmed     mode 0, rotors stopped
    STABILIZED   sticks -> roll/pitch setpoints, yaw rate, throttle (mid stick = hover)   FMU mode 1
    POSITION     hold a position; sticks move it (velocity, climb rate, yaw rate)        FMU mode 2
    OFFBOARD     attitude target -> mode 1, position/velocity target -> mode 2, rotors -> mode 0
    TAKEOFF      climb at MPC_TKO_SPEED to the takeoff altitude above home, then "takeoff_done"
    LAND         descend at MPC_LAND_SPEED until the FMU reports `landed`, then "landed"

On the ground in POSITION (no climb asked for) the position setpoint sits below the ground, so
the vehicle stays put with its rotors turning, as a real one idles after arming.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import modes
from .setpoints import (
    MIN_THRUST,
    AttitudeSetpoint,
    PositionSetpoint,
    RotorSetpoint,
    Sticks,
    attitude_inputs,
    position_inputs,
    rotor_inputs,
    rotors_stopped,
    stabilized_thrust_fraction,
    thrust_newton,
)

GROUND_PRESS = 0.5  # m: on the ground the z setpoint is this far below the vehicle
LAND_FLOOR = -1.0  # m: LAND's z setpoint stops descending here (the ground is at 0)
LEASH_XY, LEASH_Z = 5.0, 3.0  # m: how far a moving setpoint may run ahead of the vehicle
TAKEOFF_TOLERANCE, TAKEOFF_SPEED_TOLERANCE = 0.2, 0.3  # m, m/s: "reached" the takeoff altitude
LANDED_CONFIRM = 0.5  # s on the ground before LAND reports "landed"
DEADBAND = 0.05


@dataclass
class Target:
    x: float
    y: float
    z: float
    psi: float

    @classmethod
    def at(cls, state: dict, psi: float | None = None) -> Target:
        return cls(state["x"], state["y"], state["z"], state["psi"] if psi is None else psi)


@dataclass(frozen=True)
class Limits:
    """Numbers guidance needs from the parameters (see params.BRIDGE_PARAMETERS)."""

    max_thrust: float  # N, 4 k omega_max^2
    hover_fraction: float  # m g / max_thrust
    tilt_max: float  # rad, STABILIZED full stick
    yaw_rate_max: float  # rad/s, full yaw stick
    vel_manual: float  # m/s, POSITION full stick
    climb_max: float  # m/s, POSITION full stick
    takeoff_speed: float  # m/s
    land_speed: float  # m/s


def _deadband(v: float, band: float = DEADBAND) -> float:
    if abs(v) <= band:
        return 0.0
    return math.copysign((abs(v) - band) / (1.0 - band), v)


def _leash(target: Target, state: dict) -> None:
    dx, dy = target.x - state["x"], target.y - state["y"]
    d = math.hypot(dx, dy)
    if d > LEASH_XY:
        target.x = state["x"] + dx * LEASH_XY / d
        target.y = state["y"] + dy * LEASH_XY / d
    target.z = min(max(target.z, state["z"] - LEASH_Z), state["z"] + LEASH_Z)


class Guidance:
    def __init__(self) -> None:
        self.hold: Target | None = None  # POSITION
        self.takeoff: Target | None = None  # TAKEOFF goal
        self.land: Target | None = None  # LAND position and yaw
        self.ramp_z = 0.0  # TAKEOFF / LAND moving z setpoint
        self.stab_psi: float | None = None  # STABILIZED yaw setpoint
        self.offboard_ref: Target | None = None  # OFFBOARD position setpoint being integrated
        self.landed_since: float | None = None
        self.target: Target | None = None  # the position setpoint in use (telemetry), if any

    # --- mode entry ---------------------------------------------------------------------------
    def enter(self, mode: modes.FlightMode, state: dict, *, altitude: float | None = None, yaw: float | None = None,
              hold: Target | None = None) -> None:
        """Initialise the setpoints of a mode from the current state."""
        if mode is modes.POSITION:
            self.hold = hold or Target.at(state, yaw)
        elif mode is modes.TAKEOFF:
            self.takeoff = Target(state["x"], state["y"], float(altitude), state["psi"] if yaw is None else yaw)
            self.ramp_z = max(state["z"], 0.0)
        elif mode is modes.LAND:
            self.land = Target.at(state, yaw)
            self.ramp_z = state["z"]
            self.landed_since = None
        elif mode is modes.STABILIZED:
            self.stab_psi = state["psi"]
        elif mode is modes.OFFBOARD:
            self.offboard_ref = Target.at(state)

    def offboard_setpoint_changed_kind(self, state: dict) -> None:
        """A position setpoint after another kind starts from where the vehicle is."""
        self.offboard_ref = Target.at(state)

    # --- per step -----------------------------------------------------------------------------
    def inputs(self, mode: modes.FlightMode, armed: bool, state: dict, now: float, dt: float, sticks: Sticks | None,
               setpoint, lim: Limits) -> tuple[dict, set]:
        """quad.fmu inputs for the next step and the events that happened (takeoff_done, landed)."""
        events: set = set()
        self.target = None
        if not armed:
            self.landed_since = None
            return rotors_stopped(), events
        if mode is modes.STABILIZED:
            return self._stabilized(state, dt, sticks, lim), events
        if mode is modes.POSITION:
            return self._position(state, dt, sticks, lim), events
        if mode is modes.OFFBOARD:
            return self._offboard(state, dt, setpoint, lim), events
        if mode is modes.TAKEOFF:
            return self._takeoff(state, dt, lim, events), events
        if mode is modes.LAND:
            return self._land(state, now, dt, lim, events), events
        raise ValueError(f"no guidance for mode {mode.name}")

    def _stabilized(self, state, dt, sticks, lim):
        if self.stab_psi is None or state["landed"]:
            self.stab_psi = state["psi"]
        if sticks is None:  # no sticks: level, thrust at idle on the ground, weight held in the air
            return attitude_inputs(0.0, 0.0, self.stab_psi, MIN_THRUST if state["landed"] else 0.0)
        if not state["landed"]:
            self.stab_psi -= _deadband(sticks.yaw) * lim.yaw_rate_max * dt  # clockwise stick: yaw right
        roll = sticks.roll * lim.tilt_max  # FRD roll = FLU phi
        pitch_frd = -sticks.pitch * lim.tilt_max  # stick forward: nose down
        thrust = thrust_newton(stabilized_thrust_fraction(sticks.throttle, lim.hover_fraction), lim.max_thrust)
        return attitude_inputs(roll, -pitch_frd, self.stab_psi, thrust)

    def _position(self, state, dt, sticks, lim):
        if self.hold is None:
            self.hold = Target.at(state)
        h = self.hold
        climb = 0.0
        if sticks is not None:
            climb = _deadband(2.0 * sticks.throttle - 1.0, 0.1) * lim.climb_max
            forward = _deadband(sticks.pitch) * lim.vel_manual
            right = _deadband(sticks.roll) * lim.vel_manual
            yaw_ned = 0.5 * math.pi - state["psi"]
            north = forward * math.cos(yaw_ned) - right * math.sin(yaw_ned)
            east = forward * math.sin(yaw_ned) + right * math.cos(yaw_ned)
            if forward or right or climb:
                h.x += east * dt
                h.y += north * dt
                h.z += climb * dt
                _leash(h, state)
            if not state["landed"]:
                h.psi -= _deadband(sticks.yaw) * lim.yaw_rate_max * dt
        if state["landed"]:
            h.psi = state["psi"]
            if climb <= 0.0 and h.z <= state["z"] + 0.05:
                h.x, h.y, h.z = state["x"], state["y"], state["z"]
                return position_inputs(h.x, h.y, h.z - GROUND_PRESS, h.psi)
        self.target = h
        return position_inputs(h.x, h.y, h.z, h.psi)

    def _offboard(self, state, dt, sp, lim):
        if isinstance(sp, AttitudeSetpoint):
            return attitude_inputs(sp.phi, sp.theta, sp.psi, thrust_newton(sp.thrust, lim.max_thrust))
        if isinstance(sp, RotorSetpoint):
            return rotor_inputs(sp.omega)
        ref = self.offboard_ref
        if ref is None:
            ref = self.offboard_ref = Target.at(state)
        if isinstance(sp, PositionSetpoint):
            moved = False
            for axis, p, v in zip("xyz", sp.position, sp.velocity):
                if p is not None:
                    setattr(ref, axis, p)
                elif v is not None:
                    setattr(ref, axis, getattr(ref, axis) + v * dt)
                    moved = True
            if moved:
                _leash(ref, state)
            if sp.psi is not None:
                ref.psi = sp.psi
            elif sp.yaw_rate is not None:
                ref.psi += sp.yaw_rate * dt
        self.target = ref
        return position_inputs(ref.x, ref.y, ref.z, ref.psi)

    def _takeoff(self, state, dt, lim, events):
        t = self.takeoff
        step = lim.takeoff_speed * dt
        self.ramp_z = min(t.z, self.ramp_z + step) if self.ramp_z < t.z else max(t.z, self.ramp_z - step)
        if (self.ramp_z == t.z and abs(state["z"] - t.z) < TAKEOFF_TOLERANCE
                and abs(state["vz"]) < TAKEOFF_SPEED_TOLERANCE):
            events.add("takeoff_done")
        self.target = Target(t.x, t.y, self.ramp_z, t.psi)
        return position_inputs(t.x, t.y, self.ramp_z, t.psi)

    def _land(self, state, now, dt, lim, events):
        t = self.land
        self.ramp_z = max(self.ramp_z - lim.land_speed * dt, LAND_FLOOR)
        if state["landed"]:
            if self.landed_since is None:
                self.landed_since = now
            if now - self.landed_since >= LANDED_CONFIRM - 1e-9:
                events.add("landed")
        else:
            self.landed_since = None
        self.target = Target(t.x, t.y, self.ramp_z, t.psi)
        return position_inputs(t.x, t.y, self.ramp_z, t.psi)
