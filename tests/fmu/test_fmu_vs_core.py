"""The FMU computes what the physics core computes, whatever the communication step.

The reference is quadfmu.core.Vehicle driven directly with the same start values, inputs and
step sizes; the FMU runs its own private copy of that code inside fmpy's FMU2Slave.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmuhost import core_run, hover_omega, max_deviation

TOL = 1e-12
W_UP = hover_omega(extra_newton=1.0)  # each rotor carries (m g + 1 N) / 4
PAPER = {"phi0": -0.8, "theta0": -0.28, "psi0": 0.0, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0}

SCENARIOS = {
    # open loop: climbing and tumbling, torque-free precession (mode 0)
    "tumble_el": ({"mode": 0, **{f"omega{i}": W_UP for i in range(1, 5)},
                   "dphi0": -0.3, "dtheta0": -1.2, "dpsi0": 1.5}, ()),
    "tumble_quaternion": ({"mode": 0, "formulation": 2, **{f"omega{i}": W_UP for i in range(1, 5)},
                           "dphi0": -0.3, "dtheta0": -1.2, "dpsi0": 1.5}, ()),
    # the paper's step response with the attitude PID (mode 1), delayed start and setpoint steps
    "step_response_mode1": ({"mode": 1, **PAPER, "control_start_time": 0.25,
                             **{f"omega{i}": W_UP for i in range(1, 5)}},
                            ((1.0, {"phi_ref": 0.2}), (1.5, {"psi_ref": 0.3, "thrust_ref": 5.0}))),
    "step_response_mode1_rk45": ({"mode": 1, **PAPER, "integrator": 4, "rtol": 1e-8},
                                 ((1.0, {"theta_ref": -0.15}),)),
    "step_response_mode1_euler": ({"mode": 1, **PAPER, "integrator": 1}, ()),
    "step_response_mode1_semi_implicit": ({"mode": 1, **PAPER, "integrator": 2, "formulation": 2}, ()),
    # position hold (mode 2) with a rotor fault and a new setpoint
    "position_hold_mode2": ({"mode": 2, "x_ref": 1.0, "y_ref": -0.5, "z_ref": 2.0, "psi_ref": 0.2},
                            ((1.0, {"efficiency2": 0.85}), (1.5, {"z_ref": 1.0}))),
    "position_hold_mode2_ground": ({"mode": 2, "z_ref": 1.0, "ground_contact": True, "z0": 0.0},
                                   ((1.2, {"z_ref": -1.0}),)),
}


def _fmu_run(quad, start, schedule, stop, dt):
    quad.start(**start)
    return quad.run(stop, dt, schedule=schedule)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_fmu_outputs_equal_the_core(quad, name):
    start, schedule = SCENARIOS[name]
    stop, dt = 2.0, 0.01
    fmu = _fmu_run(quad, start, schedule, stop, dt)
    core = core_run(start, stop, dt, quad.outputs, schedule)
    assert np.array_equal(fmu["time"], core["time"])
    reals = [n for n in quad.outputs if quad.vars[n].type == "Real"]
    booleans = [n for n in quad.outputs if quad.vars[n].type == "Boolean"]
    deviation = max_deviation(fmu, core, reals)
    print(f"{name}: max relative deviation FMU vs core {deviation:.3g}")
    assert deviation <= TOL
    for n in booleans:
        assert np.array_equal(fmu[n], core[n]), n
    # the scenario does something (a broken FMU returning zeros would not match, nor would this)
    moved = max(np.ptp(fmu[n]) for n in ("x", "y", "z", "phi", "theta", "psi"))
    assert moved > 0.05


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tumble_el", "step_response_mode1", "position_hold_mode2"])
def test_outputs_do_not_depend_on_the_communication_step(quad, name):
    start, schedule = SCENARIOS[name]
    stop = 2.0
    runs = {}
    for dt in (0.001, 0.004, 0.05):
        quad.reset()
        runs[dt] = _fmu_run(quad, start, schedule, stop, dt)
    shared = np.round(np.arange(0.0, stop + 1e-9, 0.1), 10)  # 0.1 s is a multiple of every dt

    def rows(run):
        index = np.searchsorted(np.round(run["time"], 10), shared)
        assert np.allclose(run["time"][index], shared, rtol=0, atol=1e-12)
        return index

    reals = [n for n in quad.outputs if quad.vars[n].type == "Real"]
    base = runs[0.001]
    for dt in (0.004, 0.05):
        deviation = max_deviation(runs[dt], base, reals, rows(runs[dt]), rows(base))
        print(f"{name}: dt {dt} vs 0.001: max relative deviation {deviation:.3g}")
        assert deviation <= TOL, f"dt {dt}"
