"""Sweeps: grids and samples, >= 50 runs on a 2-worker LocalCluster with one row per run, failed
runs recorded with their reason, both engines agreeing, result files and the summary plot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.cli import main
from quadfmu.scenarios import load_scenario
from quadfmu.scenarios.design import DesignError, design, grid, parse_vary, samples
from quadfmu.scenarios.plots import plot_sweep
from quadfmu.scenarios.sweep import read_rows, run_sweep, write_rows

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

SHORT = 0.3  # s of simulated time per run: the cluster tests are about plumbing, not physics
DEADLINE = 180.0


def test_grid_is_the_full_product_with_ends_included():
    runs = grid([parse_vary("kp=4:12:5"), parse_vary("phi0=-0.4:0:3")])
    assert len(runs) == 15
    assert sorted({r["kp"] for r in runs}) == [4.0, 6.0, 8.0, 10.0, 12.0]
    assert sorted({r["phi0"] for r in runs}) == [-0.4, -0.2, 0.0]
    assert parse_vary("mode=0:2:3").points() == [0, 1, 2]
    assert parse_vary("kp=2:2").points() == [2.0]


def test_samples_are_uniform_in_the_ranges_and_reproducible():
    v = [parse_vary("kp=4:12"), parse_vary("efficiency1=0.9:1")]
    a, b = samples(v, 200, seed=3), samples(v, 200, seed=3)
    assert a == b and len(a) == 200
    kp = np.array([r["kp"] for r in a])
    assert kp.min() >= 4 and kp.max() <= 12 and 7 < kp.mean() < 9
    assert samples(v, 5, seed=4) != samples(v, 5, seed=3)


@pytest.mark.parametrize("text, problem", [
    ("kp", "expected NAME=LO:HI[:N]"),
    ("kp=1", "LO:HI or LO:HI:N"),
    ("kp=a:2", "must be numbers"),
    ("kp=3:1", "greater than HI"),
    ("kp=1:2:x", "whole number"),
    ("kp=1:2:1", "N must be >= 2"),
    ("kp=1:inf", "finite"),
    ("kpp=1:2", "unknown variable 'kpp'"),
    ("phi=1:2", "an output"),
    ("mode=0:1:3", "Integer"),
    ("ground_contact=0:1", "Boolean"),
])
def test_bad_vary_names_the_bad_value(text, problem):
    with pytest.raises(DesignError) as info:
        parse_vary(text)
    assert problem in str(info.value) and text in str(info.value)


def test_design_rejects_table_inputs_and_duplicates():
    with pytest.raises(DesignError, match="table input"):
        design(load_scenario("position_step"), ["z_ref=0:1"])
    with pytest.raises(DesignError, match="more than once"):
        design(load_scenario("hover"), ["kp=1:2", "kp=3:4"])


def test_fmu_sweep_of_50_runs_on_two_workers_records_every_run(dask_client, quad_fmu, tmp_path):
    scenario = load_scenario("step_response").with_stop_time(SHORT)
    # m = 0 is invalid (must be > 0): those 10 runs must come back as failed rows with the reason
    runs = design(scenario, ["kp=4:12:5", "m=0:0.6:5", "efficiency1=0.95:1:2"])
    assert len(runs) == 50
    result = run_sweep(scenario, runs, engine="fmu", fmu=quad_fmu, client=dask_client, progress=False,
                       deadline=DEADLINE)
    rows = result.rows
    assert [r["run"] for r in rows] == list(range(50))
    for row, run in zip(rows, runs):
        assert all(row[k] == v for k, v in run.items())
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["run"] for r in failed} == {i for i, r in enumerate(runs) if r["m"] == 0.0}
    for r in failed:
        assert "m=0.0" in r["error"] and "must be > 0" in r["error"], r["error"]
        assert math.isnan(r["max_tilt"]) and r["passed"] is False
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == 40 and all(r["error"] == "" and r["final_time"] == pytest.approx(SHORT) for r in ok)
    assert all(0.0 < r["max_tilt"] < 1.5 and r["final_position_error"] >= 0.0 for r in ok)
    assert result.workers == 2 and len({r["worker"] for r in rows}) >= 1
    # each worker extracted the FMU once and kept one instance, reset between its runs
    from quadfmu.host import host_stats

    per_worker = dask_client.run(host_stats)
    assert len(per_worker) == 2 and all(len(hosts) == 1 for hosts in per_worker.values())
    stats = [s for hosts in per_worker.values() for s in hosts]
    assert sum(s["runs"] for s in stats) >= 50
    for s in stats:
        assert s["instances"] == 1 and s["resets"] == s["runs"] - 1, s

    parquet = write_rows(result, tmp_path / "results.parquet")
    back = read_rows(parquet)
    assert len(back) == 50 and [r["run"] for r in back] == list(range(50))
    assert [c for c in back[0]][:4] == ["run", "kp", "m", "efficiency1"]
    assert sum(r["status"] == "failed" for r in back) == 10
    csv = read_rows(write_rows(result, tmp_path / "results.csv"))
    assert len(csv) == 50 and csv[0]["status"] in ("ok", "failed")
    png = plot_sweep(rows, result.varied, tmp_path / "summary.png", title="test")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fmu_and_batch_engines_agree(dask_client, quad_fmu):
    scenario = load_scenario("takeoff_recovery").with_stop_time(1.0).with_overrides({"control_start_time": 0.25})
    runs = design(scenario, ["kp=6:10:2", "efficiency1=0.99:1:2", "phi0=-0.2:0:2"])
    runs.append({"kp": -1.0, "efficiency1": 1.0, "phi0": 0.0})  # invalid in both engines
    fmu = run_sweep(scenario, runs, engine="fmu", fmu=quad_fmu, client=dask_client, progress=False,
                    deadline=DEADLINE)
    batch = run_sweep(scenario, runs, engine="batch", client=dask_client, progress=False, deadline=DEADLINE)
    assert len(fmu.rows) == len(batch.rows) == len(runs)
    for a, b in zip(fmu.rows, batch.rows):
        assert a["status"] == b["status"], (a, b)
        if a["status"] != "ok":
            assert "kp=-1.0" in a["error"] and "kp=-1.0" in b["error"]
            continue
        assert a["passed"] == b["passed"]
        for metric in ("max_tilt", "final_position_error"):
            assert b[metric] == pytest.approx(a[metric], rel=1e-6, abs=1e-9), metric
        assert b["settling_time"] == pytest.approx(a["settling_time"], abs=0.011)


def test_batch_engine_ends_at_a_stop_time_between_output_points(quad_fmu):
    """fmpy's last sample is the stop time itself when it is no multiple of output_interval; the
    batch engine's must be too (24.5 intervals here: it once stopped at 0.24 s)."""
    from quadfmu.host import fmu_digest
    from quadfmu.scenarios.batch_engine import run_batch
    from quadfmu.scenarios.sweep import fmu_task

    scenario = load_scenario("step_response").with_stop_time(0.245)
    (batch,) = run_batch(scenario, [(0, {})])
    fmu = fmu_task(quad_fmu.read_bytes(), fmu_digest(quad_fmu), scenario, 0, {})
    assert batch["status"] == fmu["status"] == "ok", (batch["error"], fmu["error"])
    assert batch["final_time"] == fmu["final_time"] == pytest.approx(0.245)
    for metric in ("max_tilt", "final_position_error"):
        assert batch[metric] == pytest.approx(fmu[metric], rel=1e-6, abs=1e-9), metric


def test_batch_engine_refuses_input_tables_with_a_reason(dask_client):
    scenario = load_scenario("position_step").with_stop_time(SHORT)
    result = run_sweep(scenario, [{"kp": 8.0}], engine="batch", client=dask_client, progress=False,
                       deadline=DEADLINE)
    (row,) = result.rows
    assert row["status"] == "failed" and "input table" in row["error"]


def test_cli_sweep_bad_input_exits_2_with_a_message(capsys, tmp_path):
    out = str(tmp_path / "r.parquet")
    for argv, words in [
        (["sweep", "hover", "--vary", "kp=1:x", "--output", out], ["kp=1:x", "must be numbers"]),
        (["sweep", "hover", "--vary", "mass=1:2", "--output", out], ["mass", "unknown variable"]),
        (["sweep", "hover", "--vary", "kp=1:2", "--output", str(tmp_path / "r.txt")], ["r.txt", ".parquet"]),
        (["sweep", "nowhere", "--vary", "kp=1:2", "--output", out], ["nowhere", "no scenario"]),
        (["sweep", "hover", "--output", out], ["--vary"]),
        (["sweep", "hover", "--vary", "kp=1:2", "--samples", "0", "--output", out], ["--samples 0"]),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert all(w in err for w in words) and "Traceback" not in err, err


def test_cli_sweep_writes_rows_and_summary_plot(quad_fmu, tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    code = main(["sweep", "hover", "--vary", "kp=4:12:3", "--vary", "m=-1:0.468:2", "--stop-time", str(SHORT),
                 "--workers", "2", "--fmu", str(quad_fmu), "--output", str(out), "--no-progress"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    rows = read_rows(out)
    assert len(rows) == 6 and sum(r["status"] == "failed" for r in rows) == 3
    assert "m=-1.0" in printed and "6 runs on 2 worker(s)" in printed
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_sweep_on_a_running_scheduler(dask_client, quad_fmu, tmp_path, capsys):
    """--scheduler: the sweep goes to an existing cluster (the FMU travels to its workers as bytes)."""
    address = dask_client.scheduler.address
    out = tmp_path / "remote.parquet"
    code = main(["sweep", "takeoff", "--vary", "efficiency1=0.9:1:3", "--stop-time", str(SHORT),
                 "--scheduler", address, "--fmu", str(quad_fmu), "--output", str(out), "--no-progress"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    rows = read_rows(out)
    assert [r["efficiency1"] for r in rows] == [0.9, 0.95, 1.0] and all(r["status"] == "ok" for r in rows)
    assert {r["worker"] for r in rows} <= set(dask_client.scheduler_info()["workers"])
    assert len(dask_client.scheduler_info()["workers"]) == 2  # the cluster is left running
