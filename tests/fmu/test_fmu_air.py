"""quad.fmu with the air on: the FMU computes what the core computes, wind arrives through
the inputs wind_x/y/z, gusts are the same whatever the communication step, and the FMU state keeps them."""

from __future__ import annotations

import numpy as np
import pytest
from fmuhost import core_run, max_deviation

AIR = {"rotor_drag": 1.2e-4, "drag_area_x": 0.012, "drag_area_y": 0.015, "drag_area_z": 0.03,
       "turbulence_intensity": 1.5, "turbulence_intensity_z": 0.5, "turbulence_seed": 11,
       "ground_contact": True, "rotor_radius": 0.12}
START = {"mode": 2, "z_ref": 1.0, "x_ref": 0.5, "wind_x": 4.0, "wind_y": -1.0, **AIR}
SCHEDULE = ((1.0, {"wind_x": 7.0, "wind_z": 0.5}), (1.5, {"turbulence_intensity": 0.5}))


@pytest.mark.slow
@pytest.mark.parametrize("formulation", [1, 2])
def test_fmu_with_air_equals_the_core(quad, formulation):
    start = {**START, "formulation": formulation}
    quad.start(**start)
    fmu = quad.run(2.0, 0.01, schedule=SCHEDULE)
    core = core_run(start, 2.0, 0.01, quad.outputs, SCHEDULE)
    reals = [n for n in quad.outputs if quad.vars[n].type == "Real"]
    assert max_deviation(fmu, core, reals) <= 1e-12
    assert np.ptp(fmu["gust_x"]) > 0.5 and np.ptp(fmu["drag_x"]) > 0.1
    assert fmu["ground_effect_gain"][0] > 1.09 and fmu["ground_effect_gain"][-1] < 1.01


def test_gusts_do_not_depend_on_the_communication_step(quad):
    runs = {}
    for dt in (0.001, 0.02, 0.1):
        quad.reset()
        quad.start(**START)
        run = quad.run(1.0, dt, names=("x", "vx", "gust_x", "gust_y", "gust_z", "drag_x"))
        runs[dt] = {k: v[-1] for k, v in run.items()}
    assert runs[0.001] == runs[0.02] == runs[0.1]


def test_fmu_state_rollback_keeps_the_turbulence(quad):
    quad.start(**START)
    quad.run(0.5, 0.01)
    state = quad.slave.getFMUstate()
    first = quad.run(1.0, 0.01, names=("x", "gust_x", "gust_z"))
    quad.slave.setFMUstate(state)
    quad.t, quad.n = 0.5, 50
    second = quad.run(1.0, 0.01, names=("x", "gust_x", "gust_z"))
    quad.slave.freeFMUstate(state)
    for name in ("x", "gust_x", "gust_z"):
        assert np.array_equal(first[name], second[name]), name


def test_ground_effect_without_ground_contact_is_refused_with_a_reason(quad):
    from fmpy.fmi1 import FMICallException

    quad.start(rotor_radius=0.1)
    with pytest.raises(FMICallException):
        quad.step(0.01)
    text = " ".join(m.text for m in quad.messages())
    assert "rotor_radius" in text and "ground_contact" in text
