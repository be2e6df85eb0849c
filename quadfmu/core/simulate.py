"""Entry points: `simulate` for one vehicle (recorded outputs), `simulate_batch` for N at once.

Both step the same formulas: the batch path calls the very functions the single vehicle uses,
with numpy's elementwise math (backend.ARRAY) in place of Python's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields
from types import SimpleNamespace

import numpy as np

from . import dynamics_el, dynamics_quat
from .aero import air_enabled
from .attitude_pid import attitude_control
from .backend import ARRAY
from .codes import Formulation, Integrator, Mode
from .errors import InputError, ParameterError
from .ground import rest_on_ground_el, rest_on_ground_quaternion
from .integrators import euler_kernel, rk4_kernel
from .params import Params
from .position_hold import position_setpoints
from .rotors import clamp_rotor_speeds, rotor_wrench
from .states import EULER, EULER_RATES, POSITION, VELOCITY, el_to_quaternion_state, quaternion_to_el_state
from .turbulence import BatchTurbulence, coefficients, gust, turbulence_enabled
from .vehicle import InitialConditions, Inputs, Vehicle


def simulate(params: Params, initial: InitialConditions, inputs: Inputs | Callable[[float], Inputs],
             stop_time: float, output_interval: float, control_start_time: float = 0.0,
             names: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi")) -> dict[str, np.ndarray]:
    """Run one vehicle and record `names` (any of Vehicle.outputs()) every output_interval.

    `inputs` is fixed or a function of time evaluated at each output point (piecewise constant).
    """
    vehicle = Vehicle(params, initial, control_start_time)
    n = int(round(stop_time / output_interval))
    record = {name: np.empty(n + 1) for name in ("time", *names)}

    def store(i: int) -> None:
        out = vehicle.output_view()
        record["time"][i] = vehicle.t
        for name in names:
            record[name][i] = out[name]

    store(0)
    for i in range(n):
        u = inputs(vehicle.t) if callable(inputs) else inputs
        vehicle.advance(u, output_interval)
        store(i + 1)
    return record


# Parameters that select code paths rather than numbers: one value for the whole batch.
_UNIFORM = ("formulation", "integrator", "ground_contact", "h", "frame", "spin_direction", "motor_tau_up",
            "motor_tau_down")


def stack_params(params: Params | list[Params], n: int) -> SimpleNamespace:
    """One namespace whose numeric fields are arrays of length n (each Params validated)."""
    plist = params if isinstance(params, list) else [params] * n
    if len(plist) != n:
        raise ParameterError("params", len(plist), f"need {n} parameter sets")
    for name in _UNIFORM:
        if len({getattr(q, name) for q in plist}) != 1:
            raise ParameterError(name, "varies", "must be the same for every vehicle of a batch")
    if plist[0].motor_tau_up > 0.0 or plist[0].motor_tau_down > 0.0:
        raise ParameterError("motor_tau_up", plist[0].motor_tau_up, "the batch path has no motor lag (use 0)")
    if plist[0].integrator not in (Integrator.EULER, Integrator.RK4):
        raise ParameterError("integrator", plist[0].integrator, "the batch path supports 1 (Euler) and 3 (RK4)")
    out = {}
    for f in fields(Params):
        values = [getattr(q, f.name) for q in plist]
        out[f.name] = values[0] if f.name in _UNIFORM \
            else np.array(values, dtype=float)
    return SimpleNamespace(**out)


def simulate_batch(params: Params | list[Params], initial_el: np.ndarray, inputs: dict,
                   stop_time: float, control_start_time=0.0,
                   on_step: Callable[[float, tuple], None] | None = None) -> np.ndarray:
    """Advance N vehicles by stop_time; returns their final states in the Euler-Lagrange layout.

    initial_el: shape (12, N), rows as dynamics_el.STATE_NAMES. inputs: dict with keys of
    Inputs' fields (mode, omega (4, N), eta_ref (3, N), thrust_ref, position_ref (3, N),
    efficiency (4, N), wind (3, N)); each value a scalar, a row or an (rows, N) array.
    on_step: if given, called after every internal step as on_step(t, state) with the time
    reached and the states in the Euler-Lagrange layout (12 arrays of N), to record trajectories.
    """
    initial_el = np.asarray(initial_el, dtype=float)
    n = initial_el.shape[1]
    p = stack_params(params, n)
    quaternion = p.formulation == Formulation.QUATERNION
    module = dynamics_quat if quaternion else dynamics_el
    rhs = module.make_rhs(p, ARRAY)
    size = len(module.STATE_NAMES)
    kernel = rk4_kernel(size) if p.integrator == Integrator.RK4 else euler_kernel(size)
    u = _broadcast_inputs(inputs, n)
    if (u["mode"] == Mode.MOTORS).any():
        raise InputError("mode", 3, "the batch path runs modes 0, 1 and 2 (motor commands need the FMU)")
    s = tuple(initial_el)
    if quaternion:
        s = el_to_quaternion_state(s, ARRAY)
    ground = rest_on_ground_quaternion if quaternion else rest_on_ground_el
    if p.ground_contact:  # as Vehicle.reset: a vehicle starting on or below the plane rests on it
        s, _ = ground(s, ARRAY)
    integral = (np.zeros(n), np.zeros(n), np.zeros(n))
    control_start = np.broadcast_to(np.asarray(control_start_time, dtype=float), (n,))
    steps = max(1, math.ceil(stop_time / p.h - 1e-9))
    hold = u["mode"] == Mode.POSITION
    any_hold = bool(hold.any())
    t = 0.0
    air = _batch_air(params, p, u, n)
    for i in range(steps):
        h = p.h if i < steps - 1 else stop_time - t
        if abs(h - p.h) <= 1e-9 * p.h:
            h = p.h
        el = quaternion_to_el_state(s, ARRAY) if quaternion else s
        *open_speeds, _ = clamp_rotor_speeds(*u["omega"], p.omega_max, ARRAY)
        open_loop = (u["mode"] == Mode.ROTOR_SPEEDS) | (t < control_start)
        if open_loop.all():  # nobody's controller is on: skip computing it
            w = open_speeds
        else:
            eta, eta_dot = el[EULER], el[EULER_RATES]
            eta_ref, thrust_ref = u["eta_ref"], u["thrust_ref"]
            if any_hold:
                phi_pos, theta_pos, thrust_pos = position_setpoints(el[POSITION], el[VELOCITY], eta,
                                                                    u["position_ref"], p, ARRAY)
                eta_ref = (np.where(hold, phi_pos, eta_ref[0]), np.where(hold, theta_pos, eta_ref[1]), eta_ref[2])
                thrust_ref = np.where(hold, thrust_pos, thrust_ref)
            speeds, _, new_integral, _ = attitude_control(eta, eta_dot, eta_ref, thrust_ref, integral, p, h, ARRAY)
            w = [np.where(open_loop, a, b) for a, b in zip(open_speeds, speeds)]
            integral = tuple(np.where(open_loop, a, b) for a, b in zip(integral, new_integral))
        wrench = rotor_wrench(*w, *u["efficiency"], p.k, p.l, p.b, p.frame, p.spin_direction)
        if air is not None:
            wrench = air(i, wrench, w)
        s = kernel(rhs, s, wrench, h)
        if quaternion:
            s = dynamics_quat.normalise(s, ARRAY)
        if p.ground_contact:
            s, _ = ground(s, ARRAY)
        t = stop_time if i == steps - 1 else (i + 1) * p.h  # on the grid, as Vehicle: no drift
        if on_step is not None:
            on_step(t, quaternion_to_el_state(s, ARRAY) if quaternion else s)
    el = quaternion_to_el_state(s, ARRAY) if quaternion else s
    return np.array(el)


def _broadcast_inputs(inputs: dict, n: int) -> dict:
    defaults = Inputs()
    out = {}
    for f in fields(Inputs):
        value = inputs.get(f.name, getattr(defaults, f.name))
        arr = np.asarray(value, dtype=float)
        rows = 1 if f.name in ("mode", "thrust_ref") else len(getattr(defaults, f.name))
        if rows == 1:
            out[f.name] = np.broadcast_to(arr, (n,))
        else:
            arr = arr.reshape(rows, -1) if arr.ndim else np.full((rows, 1), float(arr))
            out[f.name] = np.broadcast_to(arr, (rows, n))
    return out


# --- air: drag, wind, turbulence, ground effect -----------------------------------------------
def _batch_air(params: Params | list[Params], p: SimpleNamespace, u: dict, n: int):
    """None with the air off; else f(step, wrench, speeds) -> the air-aware rhs's u (see core.aero)."""
    plist = params if isinstance(params, list) else [params] * n
    turbulent = any(turbulence_enabled(q) for q in plist)
    if not (air_enabled(p) or turbulent):
        return None
    wind = u["wind"]
    turbulence = BatchTurbulence(p, [q.turbulence_seed for q in plist]) if turbulent else None
    c = tuple(np.array(column) for column in zip(*(coefficients(q) for q in plist))) if turbulent else ()
    drag_or_ground = air_enabled(p)

    def air(step: int, wrench: tuple, speeds) -> tuple:
        wx, wy, wz = wind
        if turbulence is not None:
            gx, gy, gz = gust(turbulence.states_at(step, c), p.turbulence_intensity, p.turbulence_intensity_z,
                              wx, wy, ARRAY)
            wx, wy, wz = wx + gx, wy + gy, wz + gz
        if not drag_or_ground:
            return wrench
        return (*wrench, wx, wy, wz, speeds[0] + speeds[1] + speeds[2] + speeds[3])

    return air
