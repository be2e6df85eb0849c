"""Run a scenario through fmpy: start values + input signals -> result, checked against [expect]."""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy.util import write_csv

from ..host import LogMessage, RunError, host_for
from .checks import CheckResult, check
from .spec import Scenario, load_scenario

__all__ = ["RunError", "RunOutcome", "default_fmu", "read_result", "run_scenario", "write_result"]


@dataclass
class RunOutcome:
    scenario: Scenario
    result: np.ndarray  # fmpy's structured array: time and every FMU output
    check: CheckResult
    messages: tuple[LogMessage, ...]
    wall_time: float


def default_fmu(announce=print) -> Path:
    """quad.fmu from the user cache (quadfmu.registry), built on first use of this version."""
    from ..registry import QUAD, cached_fmu

    return cached_fmu(QUAD, announce)


def run_scenario(scenario: Scenario | str | Path, fmu: str | Path | None = None, overrides: dict | None = None,
                 timeout: float | None = None, step_finished=None) -> RunOutcome:
    """Simulate a scenario with fmpy (all FMU outputs recorded) and evaluate its check.

    step_finished(time, recorder) -> bool: fmpy's callback after each step; False stops the run.
    Raises RunError (with the FMU's logged reason, and what was computed) when the run stops
    before its stop time.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    fmu = Path(fmu) if fmu is not None else default_fmu()
    host = host_for(fmu)
    t0 = _time.perf_counter()
    result, messages = host.simulate(scenario.start_values, scenario.input_signals(), scenario.stop_time,
                                     scenario.output_interval, timeout=timeout, step_finished=step_finished)
    wall = _time.perf_counter() - t0
    return RunOutcome(scenario, result, check(result, scenario), messages, wall)


def write_result(result: np.ndarray, path: str | Path, columns: list[str] | None = None) -> Path:
    """Write a result as fmpy writes it (fmpy.util.write_csv: quoted header, time first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(path), result, columns=columns)
    return path


def read_result(path: str | Path) -> np.ndarray:
    """Read a result CSV written by write_result or `fmpy simulate --output-file`.

    (fmpy.util.read_csv cannot: fmpy writes Boolean outputs as True/False.) Every column comes
    back as float64, Booleans as 0/1.
    """
    import csv

    with Path(path).open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    names = [n.strip('"') for n in rows[0]]
    literal = {"True": 1.0, "False": 0.0, "true": 1.0, "false": 0.0}
    data = [tuple(literal[v] if v in literal else float(v) for v in row) for row in rows[1:] if row]
    return np.array(data, dtype=[(n, np.float64) for n in names])
