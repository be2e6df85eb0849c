"""Bad input at quadfmu's edge: one line naming the bad value, exit code 2, and nothing lost."""

from __future__ import annotations

import pytest
from matplotlib.image import imread

from quadfmu.cli import main
from quadfmu.host import fmu_digest
from quadfmu.scenarios.plots import SUMMARY_METRICS, plot_sweep
from quadfmu.scenarios.spec import load_scenario
from quadfmu.scenarios.sweep import fmu_task


def test_a_deeply_nested_scenario_file_is_bad_input_not_an_internal_error(tmp_path, capsys):
    path = tmp_path / "nested.toml"
    path.write_text("name = 'nested'\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "nested too deeply" in err, err


@pytest.mark.parametrize("timeout", [None, 30.0])
def test_a_refused_run_gives_the_fmus_reason_with_or_without_a_timeout(quad_fmu, timeout):
    row = fmu_task(quad_fmu.read_bytes(), fmu_digest(quad_fmu), load_scenario("hover"), 0, {"Ixx": 10.0}, timeout)
    assert row["status"] == "failed"
    assert "inertia violates the triangle inequality" in row["error"], row["error"]


def test_a_sweep_over_the_largest_floats_still_gets_its_figure(tmp_path):
    rows = [{**{metric: 1.0 for metric, _ in SUMMARY_METRICS}, "status": "ok", "passed": True, "m": m}
            for m in (1.0, 1e308, 1.7e308)]
    path = plot_sweep(rows, ["m"], tmp_path / "sweep.png", title="huge")
    assert imread(path).shape[0] > 100


@pytest.mark.slow
def test_a_sweep_up_to_1e308_writes_its_csv_summary_and_figure(tmp_path, capsys):
    out = tmp_path / "huge.csv"
    code = main(["sweep", "hover", "--vary", "kp=0:1e308:3", "--engine", "batch", "--workers", "1",
                 "--output", str(out), "--no-progress"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert out.is_file() and len(out.read_text().splitlines()) == 1 + 3
    assert "3 runs on 1 worker(s)" in printed.out and f"wrote {out.with_suffix('.png')}" in printed.out
    assert imread(out.with_suffix(".png")).shape[0] > 100
