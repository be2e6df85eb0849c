"""The Dask fan-out. Each run is one task; the task holds an instance number (instances.py) and
runs the flight as a process of its own, killed with its process group at the run's timeout.
A task never raises for a failed run: the failure is that run's result, and the campaign goes on.

A LocalCluster by default, one single-threaded worker process per core (a run keeps about one
core busy: the autopilot, the plant and the client); or an existing cluster (`--scheduler`),
whose workers each run one flight per thread slot (`dask worker --nthreads N`).
"""

from __future__ import annotations

import functools
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .flight import ESTIMATE, TRAJECTORY, die_with_parent, log_tail
from .instances import acquire
from .metrics import judge
from .spec import Campaign, resolve_binary
from .store import Store

log = logging.getLogger("mavbridge.campaign")
KILL_WAIT = 10.0  # s for a killed run's processes to be gone (their ports with them)


@functools.lru_cache(maxsize=8)
def _chosen(request: str) -> Path:
    return choose_fmu(request)


def choose_fmu(request: str, announce=None) -> Path:
    """'native' (the default): the FMU flight hosts fly by default (quadfmu.registry: quad_native.fmu
    where it can be built here, else quad.fmu), said in one line to `announce`; 'python': quad.fmu;
    else the FMU file named."""
    from quadfmu.registry import QUAD, cached_fmu, default_vehicle_fmu

    if request == "native":
        path, which = default_vehicle_fmu(announce)
        if announce is not None:
            announce(which)
        return path
    if request == "python":
        return cached_fmu(QUAD, announce)
    return Path(request)


def _gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def kill_group(pgid: int) -> None:
    """SIGKILL a run's process group and wait (bounded) until none of it is left."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + KILL_WAIT
    while not _gone(pgid) and time.monotonic() < deadline:
        time.sleep(0.05)


def fly_run(run: dict) -> dict:
    """A Dask task: one run, start to end; returns its row with the arrays (truth, estimate)."""
    flight = dict(run["flight"])
    flight["binary"] = resolve_binary(flight["autopilot"], flight["binary"], None)
    wall0 = time.monotonic()
    row = {"run_id": run["run_id"], "index": run["index"], "conditions": run["conditions"], "seed": flight["seed"],
           "autopilot": flight["autopilot"], "worker": socket.gethostname()}
    truth = np.zeros((0, len(TRAJECTORY) + 2))
    estimate = np.zeros((0, len(ESTIMATE)))
    try:
        # The client's choice where it has one on this machine (a local cluster), else this worker's own.
        local = run.get("fmu_path")
        fmu = Path(local) if local and Path(local).is_file() else _chosen(flight["fmu"])
        with acquire(flight["autopilot"]) as instance, tempfile.TemporaryDirectory(
                prefix=f"campaign_{run['run_id']}_") as tmp:
            work = Path(tmp)
            (work / "run.json").write_text(json.dumps({"flight": flight, "instance": instance.number,
                                                       "fmu": str(fmu)}))
            with open(work / "flight.log", "w") as out:
                proc = subprocess.Popen([sys.executable, "-m", "mavbridge.campaign.flight", str(work / "run.json"),
                                         str(work)], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True, preexec_fn=die_with_parent)
            try:
                proc.wait(timeout=flight["run_timeout"])
                killed = None
            except subprocess.TimeoutExpired:
                killed = f"killed after its run_timeout of {flight['run_timeout']:g} s of wall time"
            finally:
                kill_group(proc.pid)  # whatever the flight left running (nothing, normally)
                proc.wait()
            result_file = work / "result.json"
            if result_file.is_file() and killed is None:
                result = json.loads(result_file.read_text())
                with np.load(work / "trajectory.npz") as data:
                    truth, estimate = data["truth"], data["estimate"]
            else:
                result = {"ok": False, "error": killed or f"the flight process exited with {proc.returncode} "
                                                          f"and no result", "log_tail": log_tail(work),
                          "instance": instance.number}
        row.update(result)
    except Exception as error:  # noqa: BLE001 - a run that cannot even start is a failed run
        row.update(ok=False, error=f"{type(error).__name__}: {error}")
    row["wall_time"] = time.monotonic() - wall0
    passed, reasons = judge(row.get("metrics", {}), flight["thresholds"]) if row.get("ok") else (False, [])
    if not row.get("ok"):
        reasons = [row.get("error") or "failed"] + reasons
    row.update(passed=passed, reasons=reasons)
    return {"row": row, "truth": truth, "estimate": estimate}


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def run_campaign(campaign: Campaign, out: Path, scheduler: str | None = None, workers: int | None = None,
                 resume: bool = False, progress: bool = True, only: set[str] | None = None,
                 fmu_path: Path | None = None) -> tuple[list[dict], bool]:
    """Fly every run (of `only`, when given) not yet on disk; returns (all rows, interrupted)."""
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    logging.getLogger("distributed").setLevel(logging.WARNING)  # its INFO lines would drown the progress bar

    store = Store(out)
    runs = [r for r in campaign.expand() if only is None or r["run_id"] in only]
    for r in runs:
        r["flight"]["thresholds"] = campaign.thresholds
        r["fmu_path"] = str(fmu_path) if fmu_path is not None else None
    done = store.finished() if resume else set()
    todo = [r for r in runs if r["run_id"] not in done]
    cluster = None
    interrupted = False
    bar = tqdm(total=len(runs), initial=len(runs) - len(todo), unit="run", disable=not progress, dynamic_ncols=True,
               desc=campaign.name)
    failures = sum(1 for row in store.rows() if row["run_id"] in done and not row["passed"])
    bar.set_postfix(failed=failures)
    try:
        if todo:
            if scheduler:
                client = Client(scheduler, timeout=30)
            else:
                n = min(workers or default_workers(), len(todo))
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
                client = Client(cluster)
            futures = []
            try:
                futures = [client.submit(fly_run, r, key=f"flight-{r['run_id']}-{os.getpid()}-{time.time_ns()}",
                                         pure=False) for r in todo]
                for future in as_completed(futures):
                    done_run = future.result()
                    row = done_run["row"]
                    store.save(row, done_run["truth"], done_run["estimate"])
                    failures += not row["passed"]
                    bar.set_postfix(failed=failures)
                    bar.update(1)
                    if not row["passed"]:
                        bar.write(f"{row['run_id']}: failed: {'; '.join(row['reasons'])[:300]}")
            except KeyboardInterrupt:
                interrupted = True
                for f in futures:
                    f.cancel()
            finally:
                client.close()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if cluster is not None:
            cluster.close()
    return store.consolidate(campaign.thresholds), interrupted
