"""Results on disk. Each finished run is written at once, atomically, as runs/RUN_ID.json (its
row, events, texts, log tail) and runs/RUN_ID.npz (truth and estimate): an interrupted campaign
loses only the runs in flight, and `--resume` skips every run that has its files.

From those, `consolidate` writes the campaign's files:
    results.parquet, results.csv   one row per run
    trajectories.parquet           the true state of every run: run_id, time, then the FMU's output
                                   names (x, y, z, vx, vy, vz, phi, theta, psi, omega1_out..4), armed
    estimates.parquet              the autopilot's estimate: run_id, time, north, east, down, vn, ve, vd
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .flight import ESTIMATE, TRAJECTORY
from .metrics import judge

TRUTH_COLUMNS = ("time", *TRAJECTORY, "armed")


class Store:
    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.runs = self.folder / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)

    def finished(self) -> set[str]:
        return {p.stem for p in self.runs.glob("*.json") if (self.runs / f"{p.stem}.npz").is_file()}

    def save(self, row: dict, truth: np.ndarray, estimate: np.ndarray) -> None:
        """One finished run: the arrays first, the row last (a row on disk means the run is complete)."""
        run_id = row["run_id"]
        partial = self.runs / f".{run_id}.{os.getpid()}.npz"
        np.savez_compressed(partial, truth=truth, estimate=estimate)
        partial.replace(self.runs / f"{run_id}.npz")
        partial = self.runs / f".{run_id}.{os.getpid()}.json"
        partial.write_text(json.dumps(row, default=_plain, indent=1))
        partial.replace(self.runs / f"{run_id}.json")

    def rows(self) -> list[dict]:
        return sorted((json.loads((self.runs / f"{r}.json").read_text()) for r in self.finished()),
                      key=lambda row: row["index"])

    def arrays(self, run_id: str) -> tuple[np.ndarray, np.ndarray]:
        with np.load(self.runs / f"{run_id}.npz") as data:
            return data["truth"], data["estimate"]

    def consolidate(self, thresholds: dict | None = None) -> list[dict]:
        """The table and the trajectory files from every finished run, each judged again by
        `thresholds` when given (a resumed campaign's new thresholds apply to its old runs too);
        returns the rows."""
        import pyarrow as pa
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        rows = self.rows()
        if thresholds is not None:
            for r in rows:
                if r.get("ok"):
                    r["passed"], r["reasons"] = judge(r.get("metrics", {}), thresholds)
        flat = [table_row(r) for r in rows]
        columns = list(dict.fromkeys(k for r in flat for k in r))
        table = pa.table({c: [r.get(c) for r in flat] for c in columns}) if flat else pa.table({})
        pq.write_table(table, self.folder / "results.parquet")
        if flat:
            pacsv.write_csv(table.drop([c for c in ("reasons", "log_tail") if c in columns]),
                            self.folder / "results.csv")
        truths, estimates = [], []
        for r in rows:
            truth, estimate = self.arrays(r["run_id"])
            truths.append((r["run_id"], truth))
            estimates.append((r["run_id"], estimate))
        pq.write_table(_long(truths, TRUTH_COLUMNS), self.folder / "trajectories.parquet", compression="zstd")
        pq.write_table(_long(estimates, ESTIMATE), self.folder / "estimates.parquet", compression="zstd")
        return rows


def table_row(row: dict) -> dict:
    """A run's row for the table: id, each varied value, metrics, verdict, times, versions."""
    out = {"run_id": row["run_id"], "index": row["index"]}
    out.update({k: _plain(v) for k, v in row["conditions"].items()})
    out["seed"] = row.get("seed", row["conditions"].get("seed", 0))
    out.update({k: _plain(v) for k, v in row.get("metrics", {}).items()})
    out.update(passed=bool(row["passed"]), reasons="; ".join(row.get("reasons", [])), error=row.get("error") or "",
               wall_time=row.get("wall_time", math.nan), sim_time=row.get("sim_time", math.nan),
               autopilot=row["autopilot"], autopilot_version=row.get("autopilot_version", "unknown"),
               fmu=row.get("fmu", ""), worker=row.get("worker", ""), instance=row.get("instance", -1),
               log_tail=row.get("log_tail", ""))
    return out


def _long(parts: list[tuple[str, np.ndarray]], names: tuple[str, ...]):
    import pyarrow as pa

    ids = [np.full(len(a), run_id) for run_id, a in parts]
    data = np.concatenate([a for _, a in parts]) if parts else np.zeros((0, len(names)))
    columns = {"run_id": pa.array(np.concatenate(ids) if ids else np.array([], dtype=str))}
    for i, name in enumerate(names):
        column = data[:, i] if len(data) else np.array([])
        columns[name] = pa.array(column.astype(bool) if name == "armed" else column.astype(np.float32 if name not in
                                                                                            ("time",) else float))
    return pa.table(columns)


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else value
    return value
