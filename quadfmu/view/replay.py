"""Result files as replay data: time series of each vehicle's state, for the page to animate.

Any result file the product writes: a scenario run (`quadfmu run NAME --output run.csv`, fmpy's
CSV: time and every FMU output), a mavbridge record (`mavbridge --record flight.csv`: the same
names, with an `instance` column when several vehicles flew) and a campaign's trajectories (the
same names plus `run_id`: one run is chosen with `run`). CSV or Parquet.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

REQUIRED = ("time", "x", "y", "z", "phi", "theta", "psi")
OPTIONAL = ("vx", "vy", "vz", "omega1_out", "omega2_out", "omega3_out", "omega4_out", "armed", "gust_x", "gust_y",
            "gust_z")
MAX_SAMPLES = 20000  # per vehicle: more are thinned evenly (a browser animates ~60 frames a second anyway)
_LITERALS = {"true": 1.0, "false": 0.0}


class ReplayError(ValueError):
    """A result file that cannot be replayed; the message names the file and what is wrong."""


def _number(text) -> float:
    try:
        return float(text)
    except ValueError:
        low = text.strip().lower()
        if low in _LITERALS:
            return _LITERALS[low]
        if low == "":
            return math.nan
        raise


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = [row for row in csv.reader(f) if row]
    if not rows:
        raise ReplayError(f"{path}: empty file")
    return [n.strip().strip('"') for n in rows[0]], rows[1:]


def _read_parquet(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise ReplayError(f"{path}: reading Parquet needs pyarrow (pip install 'quadfmu[sweep]')") from None
    table = pq.read_table(path)
    columns = [table.column(n).to_pylist() for n in table.column_names]
    return list(table.column_names), [[str(c[i]) for c in columns] for i in range(table.num_rows)]


def load_replay(path: str | Path, run: str | None = None, max_samples: int = MAX_SAMPLES) -> dict:
    """{"vehicles": [{"label", "time", "x", ...}], "start", "end"} of result file `path`.

    Raises ReplayError for a missing or unreadable file, missing columns, a `run` that is not in
    the file, or a file of several runs without `run`."""
    path = Path(path)
    if not path.is_file():
        raise ReplayError(f"{path}: no such file")
    try:
        names, rows = _read_parquet(path) if path.suffix.lower() == ".parquet" else _read_csv(path)
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise ReplayError(f"{path}: unreadable: {error}") from None
    return replay_from_rows(str(path), names, rows, run, max_samples)


def replay_from_array(result, name: str, max_samples: int = MAX_SAMPLES) -> dict:
    """Replay data of a result in memory (a numpy structured array, as quadfmu.scenarios.runner returns)."""
    return replay_from_rows(name, list(result.dtype.names), result.tolist(), None, max_samples)


def replay_from_rows(name: str, names: list[str], rows: list, run: str | None = None,
                     max_samples: int = MAX_SAMPLES) -> dict:
    """Replay data of a table (column `names`, `rows` of values); `name` is the file's, for messages."""
    missing = [n for n in REQUIRED if n not in names]
    if missing:
        raise ReplayError(f"{name}: no column {', '.join(missing)} (a replay needs {', '.join(REQUIRED)})")
    index = {n: i for i, n in enumerate(names)}
    rows = [r for r in rows if len(r) == len(names)]
    if "run_id" in index:
        k = index["run_id"]
        runs = list(dict.fromkeys(str(r[k]) for r in rows))
        shown = ", ".join(runs[:10]) + (", ..." if len(runs) > 10 else "")
        if run is None and len(runs) > 1:
            raise ReplayError(f"{name} holds {len(runs)} runs ({shown}): choose one with --run ID")
        if run is not None and run not in runs:
            raise ReplayError(f"{name}: no run_id {run!r} (it has {shown})")
        rows = [r for r in rows if run is None or str(r[k]) == run]
    elif run is not None:
        raise ReplayError(f"{name} has no run_id column: --run {run!r} selects nothing")
    groups: dict[str, list[list[str]]] = {}
    k = index.get("instance")
    for r in rows:
        groups.setdefault("0" if k is None else str(r[k]), []).append(r)
    if not groups:
        raise ReplayError(f"{name}: no samples")
    columns = [n for n in (*REQUIRED, *OPTIONAL) if n in index]
    vehicles = []
    try:
        for label, group in groups.items():
            step = max(1, math.ceil(len(group) / max_samples))
            group = group[::step]
            vehicles.append({"label": label, **{n: [_number(r[index[n]]) for r in group] for n in columns}})
    except ValueError as error:
        raise ReplayError(f"{name}: not a number: {error}") from None
    start = min(v["time"][0] for v in vehicles)
    end = max(v["time"][-1] for v in vehicles)
    return {"file": Path(name).name, "run": run, "vehicles": vehicles, "start": start, "end": end}
