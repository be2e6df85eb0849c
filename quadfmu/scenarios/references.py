"""Stored reference results (scenarios/references/NAME_ref.csv) for regression checks.

A reference holds time and the variables the figures and checks are about. Comparison is
fmpy.util.validate_result (the FMI cross-check band: 10 % of each signal's range around the
reference, 20 samples wide; it needs scipy); 0 means no sample of any signal is outside.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy.util import read_csv, write_csv

from .spec import NAME_PATTERN, SCENARIO_DIR, Scenario

REFERENCE_DIR = SCENARIO_DIR / "references"
REFERENCE_VARIABLES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi",
                       "omega1_out", "omega2_out", "omega3_out", "omega4_out", "thrust")


def reference_path(scenario: Scenario | str) -> Path:
    """REFERENCE_DIR/NAME_ref.csv; ValueError for a name that would put it anywhere else."""
    name = scenario if isinstance(scenario, str) else scenario.name
    path = REFERENCE_DIR / f"{name}_ref.csv"
    if path.parent != REFERENCE_DIR or not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise ValueError(f"scenario name {name!r} cannot name a reference file in {REFERENCE_DIR}")
    return path


def write_reference(result: np.ndarray, scenario: Scenario, path: str | Path) -> Path:
    """Store a result as a reference at `path` (in a checkout: scenarios/references/NAME_ref.csv)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(path), result, columns=list(REFERENCE_VARIABLES))
    return path


def read_reference(scenario: Scenario | str, path: str | Path | None = None) -> np.ndarray:
    return read_csv(str(Path(path) if path is not None else reference_path(scenario)))


def compare(result: np.ndarray, reference: np.ndarray) -> float:
    """fmpy.util.validate_result on the reference's variables: fraction of outliers (0 = matches)."""
    from fmpy.util import validate_result

    names = ["time", *[n for n in reference.dtype.names[1:] if n in result.dtype.names]]
    # validate_result nudges duplicate reference times in place: give it a copy
    return float(validate_result(result[names], reference.copy(), stop_time=float(reference["time"][-1])))
