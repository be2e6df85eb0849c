"""One closed-loop quadcopter: rotors, controllers, dynamics and integrator stepped together.

This is what the FMU adapter wraps. Modes (docs/fmu.md): 0 = rotor speeds from the inputs,
1 = attitude PID, 2 = position hold, 3 = normalised motor commands from an external autopilot
(motors.py). The controller samples once per internal step `h` and its rotor speeds are held
over that step. Before `control_start_time` modes 1 and 2 run open loop. With a motor lag the
applied rotor speeds follow the commanded ones once per internal step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from . import dynamics_el, dynamics_quat
from .aero import air_enabled, air_outputs
from .attitude_pid import attitude_control
from .backend import SCALAR
from .codes import Formulation, Integrator, Mode
from .errors import DivergenceError, InputError, SingularityError
from .frames import (
    body_rates,
    check_euler_regular,
    euler_from_quaternion,
    euler_rates,
    quaternion_from_euler,
    rotation_from_quaternion,
    rotation_matrix,
)
from .ground import rest_on_ground_el, rest_on_ground_quaternion
from .integrators import euler_kernel, rk4_kernel, rk45_advance, semi_implicit_euler_step
from .limits import Rule, at_least, check, finite
from .motors import lagged_speeds, rotor_speed_for_command
from .params import Params
from .position_hold import position_setpoints
from .rotors import clamp_rotor_speeds, rotor_hub_positions, rotor_wrench
from .sensors import SENSOR_OUTPUTS, SensorConfig, SensorModel
from .states import (
    BODY_RATES,
    EULER,
    EULER_RATES,
    POSITION,
    VELOCITY,
    el_to_quaternion_state,
    quaternion_to_el_state,
)
from .turbulence import Turbulence, turbulence_enabled

MODES = tuple(Mode)
MODE_CODES = tuple(int(m) for m in Mode)
OPEN_LOOP_MODES = (Mode.ROTOR_SPEEDS, Mode.MOTORS)  # the inputs command the rotors directly
POSITION_MODE = Mode.POSITION  # looked up once: an Enum member's lookup costs more than the comparison
# Beyond these the state is treated as diverged: no quadcopter gets there and survives.
MAX_POSITION = 1e6
MAX_SPEED = 1e4
MAX_RATE = 1e4
NOT_FINITE = "numerical divergence: state is not finite at t = {t:.6g}: {state}"
BEYOND_BOUNDS = "numerical divergence: position or velocity beyond plausible bounds at t = {t:.6g}"
RATE_BEYOND = f"numerical divergence: angular rate beyond {MAX_RATE} rad/s at t = {{t:.6g}}"
# Work one advance() may do (docs/robustness.md): h = 1e-12 would otherwise make a doStep that
# never returns. A million internal steps is 1,000 s of flight at the default h.
MAX_SUBSTEPS = 1_000_000
STEP_SIZE_REASON = "must be finite and >= 0"
STEP_CAP_REASON = (f"needs more than {MAX_SUBSTEPS} internal steps of h = {{h:g}} s; take smaller communication "
                   "steps or a larger h")
# A formulation-1 step that blows up while theta passes within this of +-90 deg (0.1 rad, 5.7 deg)
# is reported as the gimbal singularity it is, not as a numerical divergence.
NEAR_POLE = 0.1
NEAR_POLE_MESSAGE = ("Euler singularity: the Euler-Lagrange equations blew up at theta = {theta_deg:.2f} deg, "
                     "t = {t:.6g} s ({error}); use formulation 2 (quaternion)")
INITIAL_REASON = "initial value must be finite"
# What set_params refuses to change once the vehicle flies.
FIXED_PARAMS = ("formulation", "integrator", "h", "rtol", "ground_contact", "frame", "spin_direction")
FIXED_REASON = "is fixed after initialisation"
# The FMU variables each field of Inputs gathers, in field order.
INPUT_VARIABLES = {
    "mode": ("mode",), "omega": ("omega1", "omega2", "omega3", "omega4"),
    "eta_ref": ("phi_ref", "theta_ref", "psi_ref"), "thrust_ref": ("thrust_ref",),
    "position_ref": ("x_ref", "y_ref", "z_ref"),
    "efficiency": ("efficiency1", "efficiency2", "efficiency3", "efficiency4"),
    "motors": ("motor1", "motor2", "motor3", "motor4"), "wind": ("wind_x", "wind_y", "wind_z"),
}
INPUT_RULES = (
    Rule("mode", "one_of", MODE_CODES, f"must be one of {MODE_CODES}"),
    *finite(*INPUT_VARIABLES["omega"], *INPUT_VARIABLES["eta_ref"], *INPUT_VARIABLES["position_ref"],
            *INPUT_VARIABLES["efficiency"], *INPUT_VARIABLES["motors"], "thrust_ref"),
    *(Rule(name, ">=", 0.0, "rotor speed commands must be >= 0") for name in INPUT_VARIABLES["omega"]),
    *at_least(0.0, *INPUT_VARIABLES["efficiency"]),
    Rule("thrust_ref", ">=", 0.0, "must be >= 0 (0 = hold the weight)"),
    *finite(*INPUT_VARIABLES["wind"]),
)


@dataclass
class Inputs:
    """The FMU's inputs (docs/fmu.md), grouped."""

    mode: int = Mode.ATTITUDE
    omega: tuple = (0.0, 0.0, 0.0, 0.0)
    eta_ref: tuple = (0.0, 0.0, 0.0)
    thrust_ref: float = 0.0
    position_ref: tuple = (0.0, 0.0, 0.0)
    efficiency: tuple = (1.0, 1.0, 1.0, 1.0)
    motors: tuple = (0.0, 0.0, 0.0, 0.0)  # mode 3: normalised commands in [0, 1], clamped there
    wind: tuple = (0.0, 0.0, 0.0)  # air: the air's velocity, ENU (m/s)

    def values(self) -> dict:
        """{FMU variable name: value} of every input (INPUT_VARIABLES)."""
        out = {"mode": self.mode, "thrust_ref": self.thrust_ref}
        for field_name in ("omega", "eta_ref", "position_ref", "efficiency", "motors", "wind"):
            out.update(zip(INPUT_VARIABLES[field_name], getattr(self, field_name)))
        return out

    def validate(self) -> None:
        """Raise InputError naming the first bad input."""
        if self._plainly_valid():
            return
        check(INPUT_RULES, self.values(), InputError)


    def _plainly_valid(self) -> bool:
        """validate()'s checks in one expression, for the inputs it accepts: False (a NaN fails
        every comparison, a wrong shape or type lands here too) sends validate() through them one
        by one, to name the bad input. Runs at every step of the vehicle."""
        inf = math.inf
        try:
            w1, w2, w3, w4 = self.omega
            e1, e2, e3, e4 = self.efficiency
            m1, m2, m3, m4 = self.motors
            phi, theta, psi = self.eta_ref
            x, y, z = self.position_ref
            wx, wy, wz = self.wind
            return (self.mode in MODES and 0.0 <= w1 < inf and 0.0 <= w2 < inf and 0.0 <= w3 < inf and 0.0 <= w4 < inf
                    and 0.0 <= e1 < inf and 0.0 <= e2 < inf and 0.0 <= e3 < inf and 0.0 <= e4 < inf
                    and 0.0 <= self.thrust_ref < inf
                    and -inf < m1 < inf and -inf < m2 < inf and -inf < m3 < inf and -inf < m4 < inf
                    and -inf < phi < inf and -inf < theta < inf and -inf < psi < inf
                    and -inf < x < inf and -inf < y < inf and -inf < z < inf
                    and -inf < wx < inf and -inf < wy < inf and -inf < wz < inf)
        except (TypeError, ValueError):
            return False


@dataclass
class InitialConditions:
    """Initial position, velocity, ZYX Euler angles and Euler-angle rates (ENU)."""

    position: tuple = (0.0, 0.0, 0.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    euler: tuple = (0.0, 0.0, 0.0)
    euler_rates: tuple = (0.0, 0.0, 0.0)

    def el_state(self) -> tuple:
        return (*self.position, *self.velocity, *self.euler, *self.euler_rates)


@dataclass
class Vehicle:
    """A quadcopter that advances in time under given inputs; all of its state is plain data."""

    params: Params = field(default_factory=Params)
    initial: InitialConditions = field(default_factory=InitialConditions)
    control_start_time: float = 0.0
    start_time: float = 0.0
    sensor_config: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self) -> None:
        p = self.params
        self.sensors = SensorModel(self.sensor_config)
        self.quaternion = p.formulation == Formulation.QUATERNION
        module = dynamics_quat if self.quaternion else dynamics_el
        self._rhs = module.make_rhs(p)
        self._slots = (module.VELOCITY_SLOTS, module.POSITION_SLOTS)
        n = len(module.STATE_NAMES)
        self._fixed_step = {Integrator.EULER: euler_kernel(n), Integrator.RK4: rk4_kernel(n)}.get(p.integrator)
        for name, value in (("control_start_time", self.control_start_time), ("start_time", self.start_time)):
            if not math.isfinite(value):
                raise InputError(name, value)
        initial = self.initial.el_state()
        for name, value in zip(dynamics_el.STATE_NAMES, initial):
            if not math.isfinite(value):
                raise InputError(name + "0", value, INITIAL_REASON)
        if not self.quaternion:
            check_euler_regular(initial[7])
        self.turbulence = None
        self._setup_air()
        self.reset()

    # --- state ------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial conditions."""
        el = self.initial.el_state()
        self.state = el_to_quaternion_state(el) if self.quaternion else el
        self.steps = 0  # internal steps taken; time = start_time + steps * h + partial
        self.t = self.start_time
        self.integral = (0.0, 0.0, 0.0)
        self.rk45_h = self.params.h
        self.saturated = False
        self.omega_applied = (0.0, 0.0, 0.0, 0.0)
        self.wrench = (0.0, 0.0, 0.0, 0.0)
        self.landed = False
        self.held = None  # last controller command ((w1..w4), saturated), held between samples
        self._open_loop = None  # the open-loop command of the current advance() call
        # air: drag, wind, turbulence, ground effect
        self.wind = (0.0, 0.0, 0.0)  # air velocity of the last step: input wind plus gust
        self.gust = (0.0, 0.0, 0.0)  # the turbulence part of it
        if self.turbulence is not None:
            self.turbulence.reset()
        if self.params.ground_contact:
            self._ground()
        self.sensors.reset()
        self.sensors.sample(self.t, 0.0, self.state[POSITION], self.state[VELOCITY])

    def snapshot(self) -> dict:
        """Everything that determines the future, as JSON-able data (floats round-trip exactly)."""
        return {
            "state": list(self.state), "t": self.t, "steps": self.steps, "integral": list(self.integral),
            "rk45_h": self.rk45_h, "saturated": self.saturated, "omega_applied": list(self.omega_applied),
            "wrench": list(self.wrench), "landed": self.landed,
            "held": None if self.held is None else [list(self.held[0]), self.held[1]],
            "sensors": self.sensors.snapshot(),
            # air: drag, wind, turbulence, ground effect
            "wind": list(self.wind), "gust": list(self.gust),
            "turbulence": None if self.turbulence is None else self.turbulence.snapshot(),
        }

    def restore(self, snap: dict) -> None:
        """Inverse of snapshot."""
        self.state = tuple(snap["state"])
        self.t = snap["t"]
        self.steps = snap["steps"]
        self.integral = tuple(snap["integral"])
        self.rk45_h = snap["rk45_h"]
        self.saturated = snap["saturated"]
        self.omega_applied = tuple(snap["omega_applied"])
        self.wrench = tuple(snap["wrench"])
        self.landed = snap["landed"]
        held = snap["held"]
        self.held = None if held is None else (tuple(held[0]), held[1])
        self.sensors.restore(snap["sensors"])
        # air: drag, wind, turbulence, ground effect
        self.wind = tuple(snap.get("wind", (0.0, 0.0, 0.0)))
        self.gust = tuple(snap.get("gust", (0.0, 0.0, 0.0)))
        if self.turbulence is not None and snap.get("turbulence") is not None:
            self.turbulence.restore(snap["turbulence"])

    # --- stepping -----------------------------------------------------------------------
    def advance(self, inputs: Inputs, duration: float) -> None:
        """Advance by `duration` in internal steps of h; the last one lands exactly on the end.

        Raises InputError, SingularityError or DivergenceError; on error the state is left as it
        was before the call.
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise InputError("step size", duration, STEP_SIZE_REASON)
        if duration > MAX_SUBSTEPS * self.params.h:
            raise InputError("step size", duration, STEP_CAP_REASON.format(h=self.params.h))
        inputs.validate()
        before = self._saved()
        try:
            self._advance(inputs, duration)
            self._check()
            self.sensors.sample(self.t, duration, self.state[POSITION], self.state[VELOCITY])
        except Exception:
            self._roll_back(before)
            raise

    def _saved(self) -> tuple:
        """What advance() may change, for its rollback: the attributes by reference (every value
        they hold is immutable), the sensors' and the gusts' state. Not snapshot(): that builds
        JSON-able lists (and converts the GPS fix) at every call."""
        gusts = None if self.turbulence is None else (self.turbulence.n, self.turbulence.z)
        return dict(self.__dict__), self.sensors.saved(), gusts

    def _roll_back(self, saved: tuple) -> None:
        attributes, sensors, gusts = saved
        self.__dict__.update(attributes)
        self.sensors.roll_back(sensors)
        if gusts is not None:
            self.turbulence.n, self.turbulence.z = gusts

    def _advance(self, inputs: Inputs, duration: float) -> None:
        # Internal steps sit on the grid start_time + n h whatever the host's communication step,
        # so results do not depend on it when communication points are multiples of h. A point
        # off the grid gets a shortened step to it, and the next call steps back onto the grid.
        p = self.params
        h = p.h
        end = self.t + duration
        slack = 1e-9 * h
        saturated = False
        self._open_loop = None
        # Decided once per call, not per internal step (an Enum member's lookup alone costs more
        # than a comparison). RK45 steps freely only open loop, without motor lag and without
        # gusts (they need the grid).
        self._lag = self._lagged()
        self._air_input = self.turbulence is not None or self._air
        free_rk45 = p.integrator == Integrator.RK45 and not self._lag and self.turbulence is None
        while end - self.t > slack:
            if free_rk45 and (inputs.mode in OPEN_LOOP_MODES or self.t < self.control_start_time - slack):
                # Open loop, RK45 takes its own steps (<= h) up to the end or the controller's start.
                target = end if inputs.mode in OPEN_LOOP_MODES else min(end, self.control_start_time)
                saturated |= self._substep(inputs, target - self.t)
                self.t = target
                self.steps = int((self.t - self.start_time) / h + 1e-9)
                continue
            grid = self.start_time + (self.steps + 1) * h
            if grid <= end + slack:
                saturated |= self._substep(inputs, grid - self.t)
                self.t, self.steps = grid, self.steps + 1
            else:
                saturated |= self._substep(inputs, end - self.t)
                self.t = end
        self.saturated = saturated

    def set_params(self, params: Params) -> None:
        """Change tunable parameters mid-run; the state is kept."""
        for name in FIXED_PARAMS:
            if getattr(params, name) != getattr(self.params, name):
                raise InputError(name, getattr(params, name), FIXED_REASON)
        self.params = params
        module = dynamics_quat if self.quaternion else dynamics_el
        self._rhs = module.make_rhs(params)
        self._setup_air()

    def _lagged(self) -> bool:
        return self.params.motor_tau_up > 0.0 or self.params.motor_tau_down > 0.0

    def _open_loop_speeds(self, inputs: Inputs) -> tuple:
        return open_loop_speeds(self.params, inputs)

    def _substep(self, inputs: Inputs, h: float) -> bool:
        p = self.params
        if inputs.mode in OPEN_LOOP_MODES or self.t < self.control_start_time - 1e-9 * p.h:
            # Open loop: the command depends on the inputs only, so once per advance() call.
            command = self._open_loop
            if command is None:
                speeds, saturated = self._open_loop_speeds(inputs)
                command = self._open_loop = (speeds, self._wrench(*speeds, inputs), saturated)
            self.held = None
        elif self.t - (self.start_time + self.steps * p.h) <= 1e-9 * p.h or self.held is None:
            # The controller samples on the grid only; in between, its command is held.
            speeds, saturated = self.held = self._control(inputs, p.h)
            command = (speeds, self._wrench(*speeds, inputs), saturated)
        else:
            speeds, saturated = self.held
            command = (speeds, self._wrench(*speeds, inputs), saturated)
        speeds, wrench, saturated = command
        if self._lag:
            speeds = lagged_speeds(self.omega_applied, speeds, h, p.motor_tau_up, p.motor_tau_down)
            wrench = self._wrench(*speeds, inputs)
        self.omega_applied = speeds
        self.wrench = wrench
        if self._air_input:  # drag, ground effect or gusts: the rhs takes the wind and the rotor speeds too
            self._air_velocity(inputs)
            wrench = self._rhs_input(wrench)
        s = self.state
        if self._fixed_step is not None:
            s = self._fixed_step(self._rhs, s, wrench, h)
        elif p.integrator == Integrator.SEMI_IMPLICIT_EULER:
            s = semi_implicit_euler_step(self._rhs, s, wrench, h, *self._slots)
        elif h > 0.0:
            s, self.rk45_h, _, _ = rk45_advance(self._rhs, s, wrench, h, self.rk45_h, p.h, p.rtol)
        if self.quaternion:
            s = dynamics_quat.normalise(s)
        else:
            try:
                self._check(s)
            except DivergenceError as error:
                # Near the pole the Euler-Lagrange equations themselves blow up (W^-1 ~ 1/cos theta):
                # that is the gimbal singularity, whatever the numbers look like.
                theta, reach = self.state[7], abs(self.state[10]) * h
                if abs(math.remainder(theta - 0.5 * math.pi, math.pi)) - reach < NEAR_POLE:
                    raise SingularityError(NEAR_POLE_MESSAGE.format(theta_deg=math.degrees(theta), t=self.t,
                                                                    error=error)) from None
                raise
            check_euler_regular(s[7], self.state[7])
        self.state = s
        if p.ground_contact:
            self._ground()
        return bool(saturated)

    # --- air: drag, wind, turbulence, ground effect -------------------------------------
    def _setup_air(self) -> None:
        p = self.params
        self._air = air_enabled(p)
        if self.turbulence is not None and self.turbulence.seed == p.turbulence_seed:
            self.turbulence.set_params(p)
        elif turbulence_enabled(p) or self.turbulence is not None:  # (a new seed: its stream from now on)
            self.turbulence = Turbulence(p)
            self.turbulence.states_at(getattr(self, "steps", 0))

    def _rhs_input(self, wrench: tuple) -> tuple:
        """What the right-hand side takes: the wrench, plus the air and the rotor speeds with drag or
        ground effect on (core.aero)."""
        return (*wrench, *self.wind, sum(self.omega_applied)) if self._air else wrench

    def _air_velocity(self, inputs: Inputs) -> tuple:
        """The air's velocity over this step: input wind plus the gust of the current grid step."""
        wx, wy, wz = inputs.wind
        if self.turbulence is not None:
            self.gust = gx, gy, gz = self.turbulence.gust_at(self.steps, wx, wy)
            wx, wy, wz = wx + gx, wy + gy, wz + gz
        self.wind = (wx, wy, wz)
        return self.wind

    def _wrench(self, w1, w2, w3, w4, inputs: Inputs) -> tuple:
        return applied_wrench(self.params, (w1, w2, w3, w4), inputs.efficiency)

    def _control(self, inputs: Inputs, h: float):
        p = self.params
        s = self.euler_state()
        eta, eta_dot = s[EULER], s[EULER_RATES]
        if inputs.mode == POSITION_MODE:
            phi_ref, theta_ref, thrust = position_setpoints(s[POSITION], s[VELOCITY], eta, inputs.position_ref, p)
            eta_ref = (phi_ref, theta_ref, inputs.eta_ref[2])
        else:
            eta_ref, thrust = inputs.eta_ref, inputs.thrust_ref
        speeds, saturated, self.integral, _ = attitude_control(eta, eta_dot, eta_ref, thrust, self.integral, p, h)
        return speeds, saturated

    def _ground(self) -> None:
        rest = rest_on_ground_quaternion if self.quaternion else rest_on_ground_el
        self.state, self.landed = rest(self.state)

    def _check(self, s: tuple | None = None) -> None:
        s = self.state if s is None else s
        if within_limits(s):  # the common case, at every internal step, in one expression
            return
        if not all(math.isfinite(v) for v in s):
            raise DivergenceError(NOT_FINITE.format(t=self.t, state=s))
        if max(abs(v) for v in s[POSITION]) > MAX_POSITION or max(abs(v) for v in s[VELOCITY]) > MAX_SPEED:
            raise DivergenceError(BEYOND_BOUNDS.format(t=self.t))
        rates = s[BODY_RATES] if self.quaternion else s[EULER_RATES]
        if max(abs(v) for v in rates) > MAX_RATE:
            raise DivergenceError(RATE_BEYOND.format(t=self.t))

    # --- views --------------------------------------------------------------------------
    def euler_state(self) -> tuple:
        """The state in the Euler-Lagrange layout, whatever the formulation."""
        return quaternion_to_el_state(self.state) if self.quaternion else self.state

    def outputs(self) -> dict:
        """All of the FMU's outputs for the current state."""
        return OutputView(self).all()

    def output_view(self) -> OutputView:
        """The outputs for the current state, each group computed when first read (OutputView)."""
        return OutputView(self)

    def acceleration(self) -> tuple:
        """Inertial acceleration (ENU) under the current wrench; zero while resting on the ground."""
        a = self._rhs(self.state, self._rhs_input(self.wrench))[VELOCITY]  # air: drag is felt too
        resting = self.landed & (a[2] <= 0.0)  # where, not if: traces into C (quadfmu.native)
        return tuple(SCALAR.where(resting, 0.0, ai) for ai in a)


class OutputView:
    """A vehicle's outputs at one instant, each group of them computed when one of its outputs is
    first read: a host that reads six outputs after a step pays for their group only, not for the
    accelerometer's right-hand side evaluation, the GPS fix's WGS-84 conversion, the hubs or the air.
    Every output is the same function of the vehicle as in outputs(), which reads them all. The
    vehicle must not change while the view is in use (make a new one after a step)."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.values: dict = {}
        self._attitude: tuple | None = None
        self._rotation: tuple | None = None

    def __getitem__(self, name: str):
        values = self.values
        if name not in values:
            values.update(_OUTPUT_GROUP[name](self))
        return values[name]

    def all(self) -> dict:
        self.attitude()
        self.rotation()  # in the order Vehicle.outputs always computed them (quad_native's C traces this)
        for group in _OUTPUT_GROUPS:
            self.values.update(group(self))
        return self.values

    def attitude(self) -> tuple:
        """(Euler angles, their rates, body rates, quaternion) of the state."""
        if self._attitude is None:
            v = self.vehicle
            if v.quaternion:
                _, _, _, _, _, _, qw, qx, qy, qz, wp, wq, wr = v.state
                ph, th, ps = euler_from_quaternion(qw, qx, qy, qz)
                dph, dth, dps = euler_rates(ph, th, wp, wq, wr)
            else:
                _, _, _, _, _, _, ph, th, ps, dph, dth, dps = v.state
                qw, qx, qy, qz = quaternion_from_euler(ph, th, ps)
                wp, wq, wr = body_rates(ph, th, dph, dth, dps)
            self._attitude = ((ph, th, ps), (dph, dth, dps), (wp, wq, wr), (qw, qx, qy, qz))
        return self._attitude

    def rotation(self) -> tuple:
        """The body -> inertial rotation matrix of the state (hubs, sensors, air; not the motion outputs)."""
        if self._rotation is None:
            v = self.vehicle
            if v.quaternion:
                self._rotation = rotation_from_quaternion(*v.state[6:10])
            else:
                self._rotation = rotation_matrix(*v.state[6:9])
        return self._rotation


def _motion_outputs(view: OutputView) -> dict:
    v = view.vehicle
    x, y, z, vx, vy, vz = v.state[0:6]
    (ph, th, ps), (dph, dth, dps), (wp, wq, wr), (qw, qx, qy, qz) = view.attitude()
    thrust, tx, ty, tz = v.wrench
    w1, w2, w3, w4 = v.omega_applied
    return {
        "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz,
        "phi": ph, "theta": th, "psi": ps, "dphi": dph, "dtheta": dth, "dpsi": dps,
        "p": wp, "q": wq, "r": wr, "qw": qw, "qx": qx, "qy": qy, "qz": qz,
        "thrust": thrust, "tau_x": tx, "tau_y": ty, "tau_z": tz,
        "energy": total_energy(v.params, (vx, vy, vz), (wp, wq, wr), z),
        "saturated": v.saturated, "landed": v.landed,
        "omega1_out": w1, "omega2_out": w2, "omega3_out": w3, "omega4_out": w4,
    }


def _hub_outputs(view: OutputView) -> dict:
    v = view.vehicle
    x, y, z = v.state[0:3]
    out = {}
    for i, hub in enumerate(rotor_hub_positions(x, y, z, view.rotation(), v.params.l, v.params.frame), start=1):
        out[f"rotor{i}_x"], out[f"rotor{i}_y"], out[f"rotor{i}_z"] = hub
    return out


def _sensor_outputs(view: OutputView) -> dict:
    v = view.vehicle
    return v.sensors.readings(v.acceleration(), v.params.g, view.rotation(), view.attitude()[2],
                              v.sensor_config.home_alt + v.state[2])


def _gps_outputs(view: OutputView) -> dict:
    return view.vehicle.sensors.gps_readings()


def _air_outputs(view: OutputView) -> dict:
    v = view.vehicle
    s = v.state
    return air_outputs(v.params, s[2], s[3:6], view.rotation(), v.wind, v.gust, sum(v.omega_applied))


# In outputs()' order. Each group's names are listed once, here, for OutputView's lookup.
_OUTPUT_GROUPS = (_motion_outputs, _hub_outputs, _sensor_outputs, _gps_outputs, _air_outputs)
_GROUP_NAMES = {
    _motion_outputs: ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi", "p", "q",
                      "r", "qw", "qx", "qy", "qz", "thrust", "tau_x", "tau_y", "tau_z", "energy", "saturated",
                      "landed", "omega1_out", "omega2_out", "omega3_out", "omega4_out"),
    _hub_outputs: tuple(f"rotor{i}_{axis}" for i in range(1, 5) for axis in "xyz"),
    _sensor_outputs: tuple(n for n in SENSOR_OUTPUTS if not n.startswith("gps_")),
    _gps_outputs: tuple(n for n in SENSOR_OUTPUTS if n.startswith("gps_")),
    _air_outputs: ("gust_x", "gust_y", "gust_z", "drag_x", "drag_y", "drag_z", "ground_effect_gain"),
}
_OUTPUT_GROUP = {name: group for group, names in _GROUP_NAMES.items() for name in names}


def within_limits(s: tuple) -> bool:
    """Whether a state passes Vehicle._check: every entry finite, position, velocity and angular
    rates within MAX_POSITION, MAX_SPEED and MAX_RATE. Chained comparisons, unrolled for the 12
    entries of the Euler-Lagrange layout and the 13 of the quaternion one: a NaN fails every one."""
    p, v, r, inf = MAX_POSITION, MAX_SPEED, MAX_RATE, math.inf
    if len(s) == 12:
        x, y, z, vx, vy, vz, a1, a2, a3, w1, w2, w3 = s
        a4 = 0.0
    else:
        x, y, z, vx, vy, vz, a1, a2, a3, a4, w1, w2, w3 = s
    return (-p <= x <= p and -p <= y <= p and -p <= z <= p and -v <= vx <= v and -v <= vy <= v and -v <= vz <= v
            and -r <= w1 <= r and -r <= w2 <= r and -r <= w3 <= r
            and -inf < a1 < inf and -inf < a2 < inf and -inf < a3 < inf and -inf < a4 < inf)


def open_loop_speeds(p: Params, inputs: Inputs) -> tuple:
    """Commanded rotor speeds and saturation of modes 0 and 3 (and of 1, 2 before the controller starts)."""
    if inputs.mode == Mode.MOTORS:
        speeds = tuple(rotor_speed_for_command(c, p.omega_max, p.motor_min, p.motor_max, p.motor_expo)
                       for c in inputs.motors)
        # (c < 0) | (c > 1), not a chained comparison: the same for the finite commands validate()
        # lets through, and it traces into C (quadfmu.native)
        c1, c2, c3, c4 = inputs.motors
        return speeds, (c1 < 0.0) | (c1 > 1.0) | (c2 < 0.0) | (c2 > 1.0) | (c3 < 0.0) | (c3 > 1.0) | (c4 < 0.0) | (
            c4 > 1.0)
    w1, w2, w3, w4 = inputs.omega
    w1, w2, w3, w4, saturated = clamp_rotor_speeds(w1, w2, w3, w4, p.omega_max)
    return (w1, w2, w3, w4), saturated


def applied_wrench(p: Params, speeds, efficiency) -> tuple:
    """(T, tau_x, tau_y, tau_z) of the rotors at `speeds`, each giving `efficiency` of its thrust."""
    w1, w2, w3, w4 = speeds
    e1, e2, e3, e4 = efficiency
    return rotor_wrench(w1, w2, w3, w4, e1, e2, e3, e4, p.k, p.l, p.b, p.frame, p.spin_direction)


def total_energy(p: Params, velocity, rates, z) -> float:
    """Kinetic (translational + rotational) plus potential energy (J)."""
    vx, vy, vz = velocity
    wp, wq, wr = rates
    return (0.5 * p.m * (vx * vx + vy * vy + vz * vz)
            + 0.5 * (p.Ixx * wp * wp + p.Iyy * wq * wq + p.Izz * wr * wr) + p.m * p.g * z)
