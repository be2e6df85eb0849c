"""quad_native.fmu against quad.fmu, both in fmpy with the same inputs: every scenario, and the
matrix modes x formulations x integrators x communication steps. The goal is 1e-9 relative on
every output; the C computes the Python's doubles operation for operation, so in practice the
two agree bit for bit (printed)."""

from __future__ import annotations

import itertools
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmuhost import Quad, hover_omega

from quadfmu.scenarios import run_scenario, scenario_names

TOLERANCE = 1e-9
W = hover_omega()
# one start that exercises every mode: an attitude to correct, unequal rotors (mode 0 and the
# open-loop phase), a position and attitude setpoint, a weak rotor, saturation early on
START = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0, "control_start_time": 0.25,
         "omega1": 1.02 * W, "omega2": 0.99 * W, "omega3": 1.01 * W, "omega4": 0.98 * W, "phi_ref": 0.1,
         "x_ref": 1.0, "y_ref": -0.5, "z_ref": 2.0, "psi_ref": 0.4, "efficiency3": 0.95, "omega_max": 800.0}

# mode 0 flies open loop for 10 s: a tilted yaw spin-up that stays clear of theta = 90 deg
OPEN_LOOP = {"phi0": 0.3, "theta0": -0.2, "dphi0": 0.0, "dtheta0": 0.0, "dpsi0": 0.3, "efficiency3": 1.0,
             "omega1": 1.03 * W, "omega2": 0.99 * W, "omega3": 1.03 * W, "omega4": 0.99 * W}


def outputs(fmu) -> list[str]:
    return [v.name for v in fmpy.read_model_description(str(fmu)).modelVariables if v.causality == "output"]


def deviation(a: np.ndarray, b: np.ndarray, names) -> tuple[float, bool]:
    """(largest |a - b| / max(1, |a|) over names, bit-identical?)"""
    worst, exact = 0.0, True
    for n in names:
        x, y = np.asarray(a[n], dtype=float), np.asarray(b[n], dtype=float)
        assert x.shape == y.shape, n
        exact &= np.array_equal(x, y, equal_nan=True)
        d = np.abs(x - y) / np.maximum(1.0, np.abs(x))
        worst = max(worst, np.inf if np.isnan(d).any() else float(d.max()))
    return worst, exact


def run_both(quad_fmu, native_fmu, start: dict, dt: float, stop: float):
    names = outputs(quad_fmu)
    runs = [fmpy.simulate_fmu(str(f), stop_time=stop, output_interval=dt, step_size=dt, start_values=start,
                              output=names) for f in (quad_fmu, native_fmu)]
    return (*runs, names)


@pytest.mark.parametrize("name", scenario_names())
def test_every_scenario_agrees(quad_fmu, native_fmu, name):
    python, native = (run_scenario(name, fmu=f) for f in (quad_fmu, native_fmu))
    names = [n for n in python.result.dtype.names if n != "time"]
    worst, exact = deviation(python.result, native.result, names)
    print(f"{name}: max relative deviation {worst:.1e}, bit-identical {exact}")
    assert worst <= TOLERANCE
    assert native.check.passed, str(native.check)


# mode 3: motor commands through a thrust curve and a motor lag, one command above 1 (saturated), X frame
MOTORS = {"motor1": 0.56, "motor2": 0.555, "motor3": 1.02, "motor4": 0.56, "motor_min": 0.1, "motor_max": 0.95,
          "motor_expo": 0.65, "motor_tau_up": 0.03, "motor_tau_down": 0.015, "frame": 2}


def matrix_case(mode, formulation, integrator, dt):
    start = {**START, **(OPEN_LOOP if mode == 0 else MOTORS if mode == 3 else {}), "mode": mode,
             "formulation": formulation, "integrator": integrator}
    if integrator == 4:
        start.update(h=0.01, rtol=1e-8)  # RK45 chooses steps below h, on its own grid
    return start


MATRIX = list(itertools.product((0, 1, 2), (1, 2), (1, 2, 3, 4), (0.001, 0.004, 0.05)))


def run_sampled(fmu, start: dict, dt: float, stop: float, every: int) -> dict:
    """Step by dt in fmpy (FMU2Slave), all outputs read after every `every` steps: reading 48
    outputs from quad.fmu costs six times its doStep, so the 1 ms cases read every 10 ms."""
    quad = Quad(fmu, name=f"matrix_{Path(fmu).stem}")
    try:
        quad.start(**start)
        return sampled(quad, dt, stop, every)
    finally:
        quad.free()


def sampled(quad, dt: float, stop: float, every: int, on_step=lambda result: None) -> dict:
    """A started quad's outputs by name ("time" first): now, then after every `every` steps of dt
    until `stop`; `on_step` sees what each step returned."""
    rows = [[quad.t, *quad.get(*quad.outputs)]]
    for i in range(int(round(stop / dt))):
        on_step(quad.step(dt))
        if (i + 1) % every == 0:
            rows.append([quad.t, *quad.get(*quad.outputs)])
    data = np.array(rows, dtype=float)
    return {n: data[:, j] for j, n in enumerate(["time", *quad.outputs])}


@pytest.mark.slow
@pytest.mark.parametrize("mode,formulation,integrator,dt", MATRIX)
def test_matrix_agrees_over_10_s(quad_fmu, native_fmu, mode, formulation, integrator, dt):
    start, every = matrix_case(mode, formulation, integrator, dt), max(1, round(0.01 / dt))
    python, native = (run_sampled(f, start, dt, 10.0, every) for f in (quad_fmu, native_fmu))
    worst, exact = deviation(python, native, outputs(quad_fmu))
    print(f"mode {mode} formulation {formulation} integrator {integrator} dt {dt}: {worst:.1e}, exact {exact}")
    assert python["time"][-1] == pytest.approx(10.0) and len(python["time"]) > 200
    assert worst <= TOLERANCE


@pytest.mark.parametrize("mode,formulation,integrator", [(0, 1, 1), (1, 1, 3), (2, 2, 4), (1, 2, 2), (2, 1, 4),
                                                          (3, 2, 1), (3, 2, 4)])
def test_matrix_corners_agree_over_2_s(quad_fmu, native_fmu, mode, formulation, integrator):
    python, native, names = run_both(quad_fmu, native_fmu, matrix_case(mode, formulation, integrator, 0.004),
                                     0.004, 2.0)
    worst, exact = deviation(python, native, names)
    assert worst <= TOLERANCE
    # the case does what it claims: it moves, and the start saturates a rotor in the closed-loop modes
    assert np.ptp(native["phi"]) + np.ptp(native["psi"]) > 0.1
    if mode:
        assert native["saturated"].any()


def test_ground_contact_agrees(quad_fmu, native_fmu):
    """Take off from the ground, fall back onto it with the rotors off, rest there."""
    start = {"ground_contact": True, "mode": 2, "z_ref": 1.0}
    names = outputs(quad_fmu)
    schedule = np.array([(0.0, 2, 1.0), (2.0, 2, 1.0), (2.0, 0, 1.0), (4.0, 0, 1.0)],
                        dtype=[("time", float), ("mode", np.int32), ("z_ref", float)])
    runs = [fmpy.simulate_fmu(str(f), stop_time=4.0, output_interval=0.01, start_values=start, input=schedule,
                              output=names) for f in (quad_fmu, native_fmu)]
    worst, _ = deviation(*runs, names)
    assert worst <= TOLERANCE
    native = runs[1]
    assert native["landed"][0] and not native["landed"][100] and native["landed"][-1]
    assert native["z"].max() > 0.5 and native["z"].min() == 0.0


@pytest.mark.parametrize("integrator", [3, 4])
def test_off_grid_steps_and_a_late_start_agree(quad_fmu, native_fmu, integrator):
    """Communication points off the internal grid (shortened steps, then back onto the grid), a
    start time other than 0, and the controller starting inside a step."""
    start = {**matrix_case(2, 1, integrator, 0.0037), "control_start_time": 1.6042}
    names = outputs(quad_fmu)
    runs = [fmpy.simulate_fmu(str(f), start_time=1.5, stop_time=3.5, output_interval=0.0037, step_size=0.0037,
                              start_values=start, output=names) for f in (quad_fmu, native_fmu)]
    worst, exact = deviation(*runs, names)
    assert worst <= TOLERANCE
    assert runs[1]["time"][0] == 1.5 and np.ptp(runs[1]["z"]) > 0.01
