"""The air scenarios (scenarios/air/) run through fmpy, show their behaviour, match their stored
references, fail their checks with the effect switched off, and the batch sweep over wind agrees with fmpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.image import imread

from quadfmu.scenarios import load_scenario, run_scenario
from quadfmu.scenarios.batch_engine import run_batch
from quadfmu.scenarios.plots import plot_scenario
from quadfmu.scenarios.records import ok_row
from quadfmu.scenarios.references import REFERENCE_VARIABLES, compare, read_reference

pytestmark = pytest.mark.slow  # each air scenario runs through fmpy: outside `-m "not slow"`

AIR = ("air/wind_hover", "air/dash", "air/ground_effect")
# the overrides that switch each scenario's effect off
OFF = {
    "air/wind_hover": {"rotor_drag": 0.0, "drag_area_x": 0.0, "drag_area_y": 0.0, "drag_area_z": 0.0},
    "air/dash": {"drag_area_x": 0.0, "drag_area_y": 0.0, "drag_area_z": 0.0},
    "air/ground_effect": {"rotor_radius": 0.0},
}


@pytest.fixture(scope="module")
def air_runs(quad_fmu):
    return {name: run_scenario(name, fmu=quad_fmu) for name in AIR}


@pytest.mark.parametrize("name", AIR)
def test_air_scenario_passes_its_check_and_matches_its_reference(air_runs, name):
    outcome = air_runs[name]
    assert outcome.check.passed, str(outcome.check)
    reference = read_reference(outcome.scenario.name)
    assert reference.dtype.names == ("time", *REFERENCE_VARIABLES)
    assert compare(outcome.result, reference) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name", AIR)
def test_air_scenario_fails_its_check_without_the_effect(quad_fmu, name):
    outcome = run_scenario(name, fmu=quad_fmu, overrides=OFF[name])
    assert not outcome.check.passed, str(outcome.check)


def test_wind_hover_leans_and_holds_the_pd_offset(air_runs):
    r = air_runs["air/wind_hover"].result
    settled = r["time"] >= 10.0
    assert np.all(r["theta"][settled] < -0.1)  # nose west, into the east wind
    # steady drag at rest in the 4 m/s wind over m kp_xy: 4.87 m; the tilt and the gusts take some off
    assert 3.5 < np.mean(r["x"][settled]) < 4.9
    assert np.std(r["gust_x"]) > 0.3 and np.std(r["gust_z"]) > 0.2


def test_dash_settles_at_the_closed_form_speed(air_runs):
    r = air_runs["air/dash"].result
    v = math.sqrt(2.0 * 0.468 * 9.81 * math.tan(0.3) / (1.225 * 0.02))
    # the approach is ~exp(-t / 1.77 s): after 20 s 2e-5 short of it
    assert r["vx"][-1] == pytest.approx(v, rel=5e-5) and r["vx"][-1] < v


@pytest.mark.parametrize("name", AIR)
def test_air_figure_is_a_valid_png(air_runs, tmp_path, name):
    outcome = air_runs[name]
    path = plot_scenario(outcome.result, outcome.scenario, tmp_path / "air.png", outcome.check)
    image = imread(path)
    assert image.shape[0] >= 600 and image[..., :3].std() > 0.05


@pytest.mark.slow
def test_batch_sweep_over_wind_and_turbulence_agrees_with_fmpy(quad_fmu):
    """Four runs of wind_x x turbulence_intensity in one simulate_batch call; one of them again through fmpy."""
    scenario = load_scenario("air/wind_hover").with_stop_time(6.0)
    runs = [{"wind_x": w, "turbulence_intensity": s} for w in (2.0, 6.0) for s in (0.0, 1.5)]
    rows = run_batch(scenario, list(enumerate(runs)))
    assert [r["status"] for r in rows] == ["ok"] * 4
    errors = [r["final_position_error"] for r in rows]
    assert errors[2] > errors[0] + 1.0  # more wind, bigger offset
    assert errors[0] != errors[1]  # the gusts change the run
    fmu = run_scenario(scenario, fmu=quad_fmu, overrides=runs[3])
    expected = ok_row(3, runs[3], fmu.result, fmu.scenario, "fmu", 0.0)
    for metric in ("final_position_error", "max_tilt"):
        assert rows[3][metric] == pytest.approx(expected[metric], rel=1e-9, abs=1e-12), metric
