"""No setting makes unbounded work; sweep --timeout stops a run stuck inside
one doStep, for both engines, and records it as failed.

(The FMU's own limit, a million internal steps per doStep, is tested in test_fmi_semantics.py.)
"""

from __future__ import annotations

import time

import pytest

from quadfmu.host import fmu_digest
from quadfmu.scenarios.spec import MAX_SAMPLES, ScenarioError, load_scenario, parse_scenario
from quadfmu.scenarios.sweep import batch_task, fmu_task, killable

HEAD = {"name": "long", "description": "d", "stop_time": 1.0, "output_interval": 1.0}
EXPECT = {"behaviour": "b", "check": [{"label": "l", "metric": "max", "variable": "z", "max": 1e9}]}


def scenario(**head):
    return parse_scenario({"scenario": {**HEAD, **head}, "expect": EXPECT, "inputs": {"mode": 1}})


@pytest.mark.parametrize("head", [{"stop_time": 1e308, "output_interval": 1.0},
                                  {"stop_time": 10.0, "output_interval": 1e-9}])
def test_a_run_with_too_many_samples_is_refused(head):
    with pytest.raises(ScenarioError, match=f"at most {MAX_SAMPLES}"):
        scenario(**head)


def test_a_stop_time_override_with_too_many_samples_is_refused():
    with pytest.raises(ScenarioError, match="samples"):
        load_scenario("hover").with_stop_time(1e300)


# One doStep of 1 s at h = 1e-6: a million internal steps (the FMU's limit), tens of seconds.
STUCK = {"h": 1e-6}


@pytest.mark.slow
def test_fmu_run_stuck_inside_one_step_is_killed_and_failed(quad_fmu):
    t0 = time.monotonic()
    row = fmu_task(quad_fmu.read_bytes(), fmu_digest(quad_fmu), scenario(), 0, STUCK, timeout=0.5)
    took = time.monotonic() - t0
    assert row["status"] == "failed" and "timed out after 0.5 s" in row["error"], row
    assert took < 10  # killed, not waited for (the step alone takes tens of seconds)


@pytest.mark.slow
def test_batch_chunk_stuck_is_killed_and_its_runs_failed():
    rows = batch_task(scenario(), [(0, STUCK), (1, STUCK)], timeout=0.5)
    assert [r["run"] for r in rows] == [0, 1]
    assert all(r["status"] == "failed" and "timed out" in r["error"] for r in rows), rows


def test_a_run_within_its_timeout_is_unchanged(quad_fmu):
    short = load_scenario("hover").with_stop_time(0.1)
    with_limit = fmu_task(quad_fmu.read_bytes(), fmu_digest(quad_fmu), short, 0, {}, timeout=60)
    assert with_limit["status"] == "ok", with_limit["error"]
    (batch,) = batch_task(short, [(0, {})], timeout=60)
    assert batch["status"] == "ok" and batch["final_time"] == pytest.approx(with_limit["final_time"])


def test_killable_reports_a_child_that_dies():
    import os

    with pytest.raises(ChildProcessError):
        killable(lambda: os._exit(3), 5.0)
    assert killable(lambda: {"a": 1}, 5.0) == {"a": 1}
