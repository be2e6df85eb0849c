"""No setting makes unbounded work: a run with too many samples is refused, a step that needs more
than a million internal steps fails at once on either FMU (so a sweep without --timeout ends), and
sweep --timeout stops a run stuck inside one doStep, for both engines, and records it as failed.

(The FMUs' own limit on one doStep is tested in tests/fmu/test_fmu_semantics.py.)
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


@pytest.mark.parametrize("overrides", [{"h": 1e-12}, {"h": 5e-324}])
def test_a_run_whose_steps_need_too_much_work_fails_at_once_without_a_timeout(any_fmu, overrides):
    """h = 1e-12 made one doStep of quad_native.fmu never return, so a sweep without --timeout never ended."""
    t0 = time.monotonic()
    row = fmu_task(any_fmu.read_bytes(), fmu_digest(any_fmu), scenario(), 0, overrides)
    assert row["status"] == "failed" and "needs more than 1000000 internal steps" in row["error"], row
    assert time.monotonic() - t0 < 60  # refused at the first step, not computed (1e10 steps would be hours)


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
