"""Every scenario runs through fmpy, shows its expected behaviour, matches its stored reference
and draws the paper's figure; `quadfmu run` does the same from the command line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from quadfmu.cli import main
from quadfmu.scenarios import RunError, load_scenario, run_scenario, scenario_names
from quadfmu.scenarios.plots import plot_scenario
from quadfmu.scenarios.references import REFERENCE_VARIABLES, compare, read_reference, reference_path

SHIPPED = Path(__file__).resolve().parents[2] / "scenarios"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
NAMES = scenario_names()


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_scenario_runs_through_fmpy_and_passes_its_check(scenario_runs, name):
    outcome = scenario_runs[name]
    s = outcome.scenario
    assert outcome.result["time"][-1] == pytest.approx(s.stop_time)
    assert len(outcome.result) == round(s.stop_time / s.output_interval) + 1
    assert outcome.check.passed, str(outcome.check)
    assert all(item.passed for item in outcome.check.items), str(outcome.check)


def test_checks_fail_with_numbers_when_the_behaviour_is_absent(quad_fmu):
    """The step response without its controller (mode 0, rotors off) must fail its own check."""
    outcome = run_scenario("step_response", fmu=quad_fmu, overrides={"mode": 0})
    assert not outcome.check.passed
    text = str(outcome.check)
    assert "FAIL" in text and "attitude and rates within 0.02 after" in text
    assert outcome.check.failures and all(np.isfinite(i.value) or i.value == np.inf for i in outcome.check.failures)


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_regression_against_the_stored_reference(scenario_runs, name):
    pytest.importorskip("scipy", reason="fmpy.util.validate_result needs scipy")
    reference = read_reference(name)
    assert reference.dtype.names == ("time", *REFERENCE_VARIABLES)
    assert compare(scenario_runs[name].result, reference) == 0.0


@pytest.mark.slow
def test_regression_comparison_notices_a_changed_result(scenario_runs):
    pytest.importorskip("scipy", reason="fmpy.util.validate_result needs scipy")
    result = scenario_runs["takeoff_recovery"].result.copy()
    result["phi"] = result["phi"] + 0.3
    assert compare(result, read_reference("takeoff_recovery")) > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_figure_is_a_valid_png(scenario_runs, tmp_path, name):
    outcome = scenario_runs[name]
    path = plot_scenario(outcome.result, outcome.scenario, tmp_path / f"{name}.png", outcome.check)
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = imread(path)
    assert image.shape[0] >= 600 and image.shape[1] >= 1200
    assert image[..., :3].std() > 0.05  # something is drawn


def test_docs_figures_and_references_exist_for_every_scenario():
    repo = Path(__file__).resolve().parents[2]
    for name in NAMES:
        assert (repo / "docs" / f"{name}.png").read_bytes()[:8] == PNG_SIGNATURE
        assert reference_path(name).is_file()


@pytest.mark.slow
def test_cli_run_writes_results_and_figure(quad_fmu, tmp_path, capsys, scenario_runs):
    out, png = tmp_path / "out" / "tumble.csv", tmp_path / "tumble.png"
    code = main(["run", "tumble", "--fmu", str(quad_fmu), "--output", str(out), "--plot", str(png)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "tumble: PASS" in printed and "tips over" in printed
    from quadfmu.scenarios.runner import read_result

    written = read_result(out)
    expected = scenario_runs["tumble"].result
    for name in ("time", "x", "phi", "rotor3_z"):
        assert np.array_equal(written[name], expected[name])
    assert png.read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.slow
def test_cli_run_by_path_and_bad_input(quad_fmu, tmp_path, capsys):
    path = load_scenario("hover").source
    assert main(["run", path, "--fmu", str(quad_fmu)]) == 0
    capsys.readouterr()
    assert main(["run", "no_such_scenario", "--fmu", str(quad_fmu)]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario" in err and "no scenario of this name" in err and "Traceback" not in err
    assert main(["run", "hover", "--fmu", str(tmp_path / "missing.fmu")]) == 2
    assert "missing.fmu" in capsys.readouterr().err
    import zipfile

    with zipfile.ZipFile(tmp_path / "other.zip", "w") as z:
        z.writestr("readme.txt", "not an FMU")
    assert main(["run", "hover", "--fmu", str(tmp_path / "other.zip")]) == 2
    assert "no modelDescription.xml" in capsys.readouterr().err
    (tmp_path / "a_file").write_text("")
    assert main(["export", "hover", "--dir", str(tmp_path / "a_file")]) == 2  # a folder that cannot be made
    err = capsys.readouterr().err
    assert "a_file" in err and "Traceback" not in err


def test_a_failing_run_raises_with_the_fmus_reason(quad_fmu):
    with pytest.raises(RunError, match=r"m=-1.0: must be > 0"):
        run_scenario("hover", fmu=quad_fmu, overrides={"m": -1.0})
    # the process's FMU instance is still usable afterwards (reset, not rebuilt)
    assert run_scenario("hover", fmu=quad_fmu).check.passed


def test_quadfmu_list_shows_every_shipped_scenario_grouped_one_line_each(capsys):
    shipped = sorted(p.relative_to(SHIPPED).with_suffix("").as_posix() for p in SHIPPED.rglob("*.toml")
                     if p.parent.name in ("scenarios", "air"))
    assert len(shipped) == 9
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    headers = [line for line in lines if line.startswith("# ")]
    listed = [line.split()[0] for line in lines if not line.startswith("# ")]
    assert sorted(listed) == shipped and len(listed) == len(set(listed))
    assert headers == ["# the paper's experiments", "# wind, turbulence, drag and ground effect"]
    assert lines.index(headers[1]) == 1 + len(NAMES)  # the paper's six first, then the air ones under their header
    for line in lines:
        if not line.startswith("# "):
            name, description = line.split(maxsplit=1)
            assert description == load_scenario(name).description
