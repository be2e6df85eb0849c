"""The numbers behind the checks and sweep summaries, on hand-made time series."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.scenarios import load_scenario
from quadfmu.scenarios.checks import check
from quadfmu.scenarios.metrics import metric, settling_time, summary, tilt


def series(t, **columns):
    return {"time": t, **columns}


def test_settling_time():
    t = np.linspace(0.0, 10.0, 101)
    decay = np.exp(-t)  # |v| < 0.01 from t = 4.61 on
    assert settling_time(t, [decay], 0.01) == pytest.approx(4.7)
    assert settling_time(t, [decay], 0.01, start=2.0) == pytest.approx(2.7)
    assert settling_time(t, [np.zeros_like(t)], 0.01) == 0.0
    assert settling_time(t, [np.ones_like(t)], 0.01) == math.inf
    nan = decay.copy()
    nan[-1] = np.nan
    assert settling_time(t, [nan], 0.01) == math.inf


def test_tilt_is_the_angle_of_body_z_to_the_vertical():
    assert tilt(0.0, 0.0) == 0.0
    assert tilt(0.3, 0.0) == pytest.approx(0.3)
    assert tilt(0.0, -0.4) == pytest.approx(0.4)
    assert tilt(math.pi / 2, 0.2) == pytest.approx(math.pi / 2)


def test_metrics_over_windows_and_derived_quantities():
    s = load_scenario("takeoff")
    t = np.linspace(0.0, 10.0, 11)
    r = series(t, x=0.1 * t, y=np.zeros_like(t), z=t**2, vz=2 * t, phi=np.zeros_like(t), theta=np.zeros_like(t))
    assert metric(r, s, "final", ["z"]) == 100.0
    assert metric(r, s, "final", ["z"], end=5.0) == 25.0
    assert metric(r, s, "max_abs", ["x", "y"], start=2.0, end=4.0) == pytest.approx(0.4)
    assert metric(r, s, "min_step", ["vz"]) == pytest.approx(2.0)
    assert metric(r, s, "final", ["horizontal_distance"]) == pytest.approx(1.0)
    assert metric(r, s, "final", ["position_error"]) == pytest.approx(math.hypot(1.0, 100.0))


def test_position_error_follows_the_mode_2_setpoint_table():
    s = load_scenario("position_step")
    t = np.array([0.0, 0.5, 1.0, 2.0])
    zero = np.zeros_like(t)
    r = series(t, x=zero, y=zero, z=zero, phi=zero, theta=zero, dphi=zero, dtheta=zero, dpsi=zero)
    assert metric(r, s, "max", ["position_error"], end=0.99) == 0.0
    assert metric(r, s, "final", ["position_error"]) == pytest.approx(math.sqrt(3.0))
    assert summary(r, s)["final_position_error"] == pytest.approx(math.sqrt(3.0))


def test_check_reports_missing_variables_as_not_evaluated():
    s = load_scenario("takeoff")
    t = np.linspace(0.0, 10.0, 11)
    r = series(t, z=t**2 * 1.0684)  # no x, y, vz, phi, theta
    result = check(r, s)
    assert [i.passed for i in result.items] == [True, None, None, None]
    assert result.passed and "n/a" in str(result)
