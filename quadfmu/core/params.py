"""Model parameters: one validated, immutable record (defaults: Luukkonen 2011, docs/model.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .codes import Formulation, Frame, Integrator
from .errors import ParameterError

# Below this |cos(theta)| the Euler-Lagrange equations are refused: W is singular at
# theta = +-90 deg and its inverse grows like 1/cos(theta), so 1e-3 (0.057 deg from the
# singularity) is where round-off in eta_ddot reaches about 1e-10 relative.
SINGULARITY_COS = 1e-3

FORMULATIONS = {f.value: f.name.lower() for f in Formulation}
FRAMES = {f.value: f.name.lower() for f in Frame}
INTEGRATORS = {i.value: i.name.lower() for i in Integrator}


@dataclass(frozen=True)
class Params:
    """Physical, controller and numerical parameters of one quadcopter."""

    m: float = 0.468
    g: float = 9.81
    l: float = 0.225  # noqa: E741 - the paper's and the FMU's name
    k: float = 2.98e-6
    b: float = 1.14e-7
    Ixx: float = 4.856e-3
    Iyy: float = 4.856e-3
    Izz: float = 8.801e-3
    omega_max: float = 1000.0
    # Attitude PID (seed author's code): error obeys s^3 + kd s^2 + kp s + ki = 0.
    kp: float = 8.0
    ki: float = 5.5
    kd: float = 4.0
    i_limit: float = 1.0  # anti-windup: |integral of attitude error| <= i_limit (rad s)
    # Position hold (beyond the paper): PD loops around the attitude PID.
    kp_xy: float = 0.4
    kd_xy: float = 1.0
    kp_z: float = 4.0
    kd_z: float = 3.0
    max_tilt: float = 0.35  # rad, tilt the position loop may command
    # Numerics
    h: float = 1e-3
    rtol: float = 1e-6
    formulation: int = Formulation.EULER_LAGRANGE
    integrator: int = Integrator.RK4
    ground_contact: bool = False
    # --- frame and motors (external autopilots); the defaults are the paper's ---
    frame: int = Frame.PLUS  # the paper's; Frame.X: rotors.py
    spin_direction: int = 1  # 1 = rotors 1 and 3 clockwise seen from above (the paper's), -1 = mirrored
    motor_tau_up: float = 0.0  # s, first-order motor lag while speeding up; 0 = instant
    motor_tau_down: float = 0.0  # s, while slowing down
    motor_min: float = 0.0  # mode 3: command below which a rotor makes no thrust (motors.py)
    motor_max: float = 1.0  # mode 3: command giving omega_max
    motor_expo: float = 0.0  # mode 3: thrust curve, 0 = thrust linear in the command (PX4)
    # air: every effect is off at its default, so the paper's results stay bit-identical
    rotor_drag: float = 0.0  # kg (N s2/m): rotor drag = -rotor_drag * sum(w_i) * body-horizontal airspeed
    drag_area_x: float = 0.0  # m2, C_d A of the body along body x: body drag = -rho/2 |v_a| C_d A v_a
    drag_area_y: float = 0.0  # m2
    drag_area_z: float = 0.0  # m2
    air_density: float = 1.225  # kg/m3 (ISA sea level)
    turbulence_intensity: float = 0.0  # m/s, Dryden sigma along and across the wind
    turbulence_intensity_z: float = 0.0  # m/s, Dryden sigma vertical
    turbulence_length: float = 68.0  # m, Dryden L_u = L_v (MIL-F-8785C, 10 m above ground)
    turbulence_length_z: float = 10.0  # m, Dryden L_w (MIL-F-8785C: the height above ground)
    turbulence_airspeed: float = 5.0  # m/s, speed carrying the frozen turbulence past the vehicle
    turbulence_seed: int = 0
    rotor_radius: float = 0.0  # m; > 0 turns ground effect on (needs ground_contact)
    rotor_height: float = 0.1  # m, rotor plane above z (the point that rests on the ground)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def hover_omega(self) -> float:
        """Rotor speed at which four rotors carry the weight: sqrt(m g / (4 k))."""
        return math.sqrt(self.m * self.g / (4.0 * self.k))

    @property
    def max_thrust(self) -> float:
        """Largest collective thrust, 4 k omega_max^2 (N)."""
        return 4.0 * self.k * self.omega_max**2

    def with_values(self, **changes: float) -> Params:
        """A validated copy with some values changed."""
        return replace(self, **changes)


_POSITIVE = ("m", "l", "k", "b", "Ixx", "Iyy", "Izz", "omega_max", "h", "rtol", "max_tilt")
_NON_NEGATIVE = ("g", "kp", "ki", "kd", "i_limit", "kp_xy", "kd_xy", "kp_z", "kd_z", "motor_tau_up",
                 "motor_tau_down", "motor_min", "motor_expo")


def validate(p: Params) -> None:
    """Raise ParameterError naming the first parameter that is out of range."""
    for f in fields(p):
        value = getattr(p, f.name)
        if f.name in ("formulation", "integrator", "ground_contact", "turbulence_seed"):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f.name, value, "must be a finite number")
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            raise ParameterError(name, getattr(p, name), "must be > 0")
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise ParameterError(name, getattr(p, name), "must be >= 0")
    if p.formulation not in FORMULATIONS:
        raise ParameterError("formulation", p.formulation, f"must be one of {sorted(FORMULATIONS)}")
    if p.integrator not in INTEGRATORS:
        raise ParameterError("integrator", p.integrator, f"must be one of {sorted(INTEGRATORS)}")
    # A rigid body's principal moments obey the triangle inequality.
    i = (p.Ixx, p.Iyy, p.Izz)
    if any(2.0 * v > sum(i) * (1.0 + 1e-12) for v in i):
        raise ParameterError("Izz" if p.Izz >= max(i) else "Ixx", i, "inertia violates the triangle inequality")
    if p.max_tilt >= math.pi / 2:
        raise ParameterError("max_tilt", p.max_tilt, "must be < pi/2")
    if p.rtol >= 1.0:
        raise ParameterError("rtol", p.rtol, "must be < 1")
    if p.frame not in FRAMES:
        raise ParameterError("frame", p.frame, f"must be one of {sorted(FRAMES)} (1 = plus, 2 = X)")
    if p.spin_direction not in (1, -1):
        raise ParameterError("spin_direction", p.spin_direction, "must be 1 or -1")
    if not p.motor_min < p.motor_max <= 1.0:
        raise ParameterError("motor_max", p.motor_max, f"must be in (motor_min = {p.motor_min}, 1]")
    if p.motor_expo > 1.0:
        raise ParameterError("motor_expo", p.motor_expo, "must be in [0, 1]")
    validate_air(p)


# air: drag, wind, turbulence, ground effect
_AIR_NON_NEGATIVE = ("rotor_drag", "drag_area_x", "drag_area_y", "drag_area_z", "air_density",
                     "turbulence_intensity", "turbulence_intensity_z", "rotor_radius", "rotor_height")
_AIR_POSITIVE = ("turbulence_length", "turbulence_length_z", "turbulence_airspeed")


def validate_air(p: Params) -> None:
    """Range checks of the air parameters (drag, turbulence, ground effect)."""
    for name in _AIR_NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise ParameterError(name, getattr(p, name), "must be >= 0")
    for name in _AIR_POSITIVE:
        if getattr(p, name) <= 0.0:
            raise ParameterError(name, getattr(p, name), "must be > 0")
    seed = p.turbulence_seed
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
        raise ParameterError("turbulence_seed", seed, "must be an integer in [0, 2^31)")
    if p.rotor_radius > 0.0 and not p.ground_contact:
        raise ParameterError("rotor_radius", p.rotor_radius, "ground effect (rotor_radius > 0) needs ground_contact")
