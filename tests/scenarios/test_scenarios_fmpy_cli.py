"""The plain fmpy command line reproduces each scenario: the commands of the scenarios page
(docs/scenarios.md) run and give the runner's results exactly."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from page_commands import commands

from quadfmu.scenarios import load_scenario, scenario_names
from quadfmu.scenarios.fmpy_cli import fmpy_args, fmpy_command, value_literal
from quadfmu.scenarios.runner import read_result

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENARIOS_PAGE = REPO_ROOT / "docs" / "scenarios.md"  # the page that owns these commands


def documented_commands() -> dict[str, str]:
    """scenario name -> the `fmpy simulate` line the scenarios page gives for it."""
    found = {}
    for line in commands(SCENARIOS_PAGE):
        if line.startswith("fmpy simulate ") and "--input-file scenarios/fmpy/" in line:
            found[line.split("--output-file ")[1].split()[0].removesuffix("_out.csv")] = line
    return found


def test_docs_give_the_exact_fmpy_command_of_every_scenario():
    commands = documented_commands()
    for name in scenario_names():
        assert commands.get(name) == fmpy_command(load_scenario(name)), name


def test_start_value_literals_survive_fmpys_argument_parser():
    assert value_literal(-0.8) == "-0.8" and value_literal(True) == "true"
    assert float(value_literal(-1e-06)) == -1e-06 and not value_literal(-1e-06).startswith("-1e")


@pytest.mark.slow
@pytest.mark.parametrize("name", scenario_names())
def test_fmpy_cli_command_runs_and_matches_the_runner(scenario_runs, quad_fmu, tmp_path, name):
    # the documented command, run in a folder that looks like the repository root
    (tmp_path / "quad.fmu").symlink_to(quad_fmu)
    (tmp_path / "scenarios").symlink_to(REPO_ROOT / "scenarios")
    args = shlex.split(documented_commands()[name])
    assert args == fmpy_args(load_scenario(name))
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    proc = subprocess.run(["bash", "-c", documented_commands()[name]], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)  # as typed
    assert proc.returncode == 0, proc.stderr
    cli = read_result(tmp_path / f"{name}_out.csv")
    runner = scenario_runs[name].result
    assert cli.dtype.names == runner.dtype.names
    for column in runner.dtype.names:
        assert np.array_equal(cli[column], runner[column].astype(float)), column
