"""Scenarios and sweeps: the seed paper's experiments as data files, run through fmpy, checked,
drawn, and fanned out on Dask.

    spec        load and validate scenarios/NAME.toml (ScenarioError names file, field, problem)
    runner      run a scenario through fmpy (run_scenario, on quadfmu.host) and write results
    metrics     derived quantities (tilt, distances), check metrics, sweep summaries
    checks      the scenario check: pass/fail with the numbers
    references  stored reference results and the regression comparison
    fmpy_cli    the scenario as `fmpy simulate` arguments and an input CSV
    plots       the paper's figure for a run; a sweep's summary plot
    design      --vary ranges -> a grid or random samples
    sweep       dask.distributed orchestration, the FMU engine's task, result files
    batch_engine  the sweep through the vectorised core (simulate_batch)
    records     one row per run
"""

from ..host import RunError
from .checks import CheckResult, check
from .runner import RunOutcome, default_fmu, run_scenario, write_result
from .spec import Scenario, ScenarioError, load_scenario, scenario_names

__all__ = [
    "CheckResult", "RunError", "RunOutcome", "Scenario", "ScenarioError", "check", "default_fmu",
    "load_scenario", "run_scenario", "scenario_names", "write_result",
]
