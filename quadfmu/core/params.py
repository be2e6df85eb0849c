"""Model parameters: one validated, immutable record (defaults: Luukkonen 2011, docs/model.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from .codes import Formulation, Frame, Integrator
from .errors import ParameterError
from .limits import Rule, above, at_least, check, finite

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


# Every range a Params field must lie in, in the order checked (core/limits.py). quad_native.fmu's
# C checks the same table, generated into its header.
POSITIVE = ("m", "l", "k", "b", "Ixx", "Iyy", "Izz", "omega_max", "h", "rtol", "max_tilt")
NON_NEGATIVE = ("g", "kp", "ki", "kd", "i_limit", "kp_xy", "kd_xy", "kp_z", "kd_z", "motor_tau_up",
                "motor_tau_down", "motor_min", "motor_expo")
AIR_NON_NEGATIVE = ("rotor_drag", "drag_area_x", "drag_area_y", "drag_area_z", "air_density",
                    "turbulence_intensity", "turbulence_intensity_z", "rotor_radius", "rotor_height")
AIR_POSITIVE = ("turbulence_length", "turbulence_length_z", "turbulence_airspeed")
NOT_NUMBERS = ("formulation", "integrator", "ground_contact", "turbulence_seed")  # checked by their own rules
# Beyond these the numbers describe no quadcopter, and the model flies them in silence into
# nonsense (m = 1e308 dropped like a stone; rotor_radius = 1e308 made a hover climb).
PLAUSIBLE_MAX = {"m": (1000.0, "kg"), "l": (10.0, "m"), "g": (100.0, "m/s2"), "rotor_radius": (10.0, "m"),
                 "rotor_height": (10.0, "m")}
INERTIA_TOLERANCE = 1e-12  # relative slack of the triangle inequality of the principal moments
INERTIA_REASON = "inertia violates the triangle inequality"
MOTOR_RANGE_REASON = "must be in (motor_min = {motor_min}, 1]"
GROUND_EFFECT_REASON = "ground effect (rotor_radius > 0) needs ground_contact"


def _param_rules() -> tuple[Rule, ...]:
    numbers = tuple(f.name for f in fields(Params) if f.name not in NOT_NUMBERS)
    return (*finite(*numbers), *above(0.0, *POSITIVE), *at_least(0.0, *NON_NEGATIVE),
            Rule("formulation", "one_of", tuple(sorted(FORMULATIONS)), f"must be one of {sorted(FORMULATIONS)}"),
            Rule("integrator", "one_of", tuple(sorted(INTEGRATORS)), f"must be one of {sorted(INTEGRATORS)}"),
            Rule("max_tilt", "<", math.pi / 2, "must be < pi/2"),
            Rule("rtol", "<", 1.0, "must be < 1"),
            Rule("frame", "one_of", tuple(sorted(FRAMES)), f"must be one of {sorted(FRAMES)} (1 = plus, 2 = X)"),
            Rule("spin_direction", "one_of", (1, -1), "must be 1 or -1"),
            Rule("motor_expo", "<=", 1.0, "must be in [0, 1]"),
            *at_least(0.0, *AIR_NON_NEGATIVE), *above(0.0, *AIR_POSITIVE),
            Rule("turbulence_seed", "integer_in", (0, 2**31), "must be an integer in [0, 2^31)"),
            *(Rule(name, "<=", high, f"must be <= {high:g} {unit}") for name, (high, unit) in PLAUSIBLE_MAX.items()))


def validate(p: Params) -> None:
    """Raise ParameterError naming the first parameter that is out of range."""
    check(PARAM_RULES, vars(p), ParameterError)
    # the checks that relate two fields
    i = (p.Ixx, p.Iyy, p.Izz)
    if any(2.0 * v > sum(i) * (1.0 + INERTIA_TOLERANCE) for v in i):  # a rigid body's principal moments
        raise ParameterError("Izz" if p.Izz >= max(i) else "Ixx", i, INERTIA_REASON)
    if not p.motor_min < p.motor_max <= 1.0:
        raise ParameterError("motor_max", p.motor_max, MOTOR_RANGE_REASON.format(motor_min=p.motor_min))
    if p.rotor_radius > 0.0 and not p.ground_contact:
        raise ParameterError("rotor_radius", p.rotor_radius, GROUND_EFFECT_REASON)


PARAM_RULES = _param_rules()
