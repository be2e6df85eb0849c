"""One row per sweep run: what was run, whether it worked, and its summary metrics.

Failed runs are rows too, with status "failed" and the reason in `error`; nothing is dropped.
"""

from __future__ import annotations

import math
import socket

from .checks import check
from .metrics import summary
from .spec import Scenario

METRIC_COLUMNS = ("max_tilt", "settling_time", "final_position_error")
FIXED_COLUMNS = ("run", "status", "error", "passed", *METRIC_COLUMNS, "check", "final_time", "wall_time",
                 "engine", "worker")


def ok_row(index: int, overrides: dict, result, scenario: Scenario, engine: str, wall_time: float) -> dict:
    """The row of a run that reached its stop time: check verdict and summary metrics."""
    verdict = check(result, scenario)
    row = base_row(index, overrides, engine, wall_time)
    row.update(summary(result, scenario))
    row.update(status="ok", passed=verdict.passed, check=verdict.summary())
    return row


def failed_row(index: int, overrides: dict, engine: str, error: str, wall_time: float = math.nan,
               final_time: float = math.nan) -> dict:
    row = base_row(index, overrides, engine, wall_time)
    row.update(status="failed", error=error or "unknown error", final_time=final_time)
    return row


def base_row(index: int, overrides: dict, engine: str, wall_time: float) -> dict:
    row = {"run": int(index), "status": "", "error": "", "passed": False}
    row.update({m: math.nan for m in METRIC_COLUMNS})
    row.update(check="", final_time=math.nan, wall_time=float(wall_time), engine=engine, worker=worker_name())
    for name, value in overrides.items():
        row[name] = value
    return row


def worker_name() -> str:
    """The Dask worker's address when run on one, else this host's name."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return socket.gethostname()


def columns(varied: list[str]) -> list[str]:
    """Column order: run, the varied quantities, then the fixed columns."""
    return ["run", *varied, *[c for c in FIXED_COLUMNS if c != "run"]]
