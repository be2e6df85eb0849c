"""Sweeps: run a scenario many times with varied parameters and inputs on dask.distributed.

Engines:
  fmu    one task per run. Each Dask worker process keeps one extracted quad.fmu and one
         FMU2Slave instance (host.py), calling fmi2Reset between runs. The FMU travels to the
         workers as bytes (scattered once), so remote workers need no shared file system,
         only quadfmu and fmpy installed.
  batch  one task per chunk of runs through the vectorised core (batch_engine.py).

Without a scheduler address a LocalCluster of worker processes is started (and shut down).
Every run gives one row (records.py); a run that fails, or whose task dies, gives a failed
row with the reason.

timeout: fmpy checks it between steps only, and a single doStep may be long (up to the FMU's
limit of a million internal steps). So with a timeout each task computes in a forked child
process that is killed KILL_GRACE s after the limit, for both engines; its runs are recorded as
failed. The batch engine's limit applies to a whole chunk (its runs advance together).
"""

from __future__ import annotations

import logging
import math
import time as _time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..host import RunError, fmu_digest, host_for_bytes
from .records import columns, failed_row, ok_row
from .spec import Scenario, ScenarioError

ENGINES = ("fmu", "batch")
DEFAULT_CHUNK = 512  # runs per batch task: ~50 MB of recorded states at 1000 samples
KILL_GRACE = 1.0  # s after the timeout before a task still computing is killed


@dataclass
class SweepResult:
    scenario: Scenario
    engine: str
    varied: list[str]
    rows: list[dict]
    wall_time: float  # s, from the first submission to the last result
    workers: int

    @property
    def columns(self) -> list[str]:
        return columns(self.varied)

    @property
    def n_failed(self) -> int:
        return sum(r["status"] != "ok" for r in self.rows)

    @property
    def runs_per_second(self) -> float:
        return len(self.rows) / self.wall_time if self.wall_time > 0 else math.inf


# --- tasks (run on the workers) ----------------------------------------------------------
def fmu_task(fmu_bytes: bytes, digest: str, scenario: Scenario, index: int, overrides: dict,
             timeout: float | None = None) -> dict:
    """One run through this worker's FMU instance; never raises (a failure is a row)."""
    t0 = _time.perf_counter()
    try:
        spec = scenario.with_overrides(overrides, source="--vary")
        host = host_for_bytes(fmu_bytes, digest)

        def simulate():
            result, _ = host.simulate(spec.start_values, spec.input_signals(), spec.stop_time, spec.output_interval,
                                      timeout=timeout)
            return ok_row(index, overrides, result, spec, "fmu", _time.perf_counter() - t0)

        if timeout is None:
            return simulate()
        try:
            return killable(simulate, timeout + KILL_GRACE)
        except TimeoutError:
            return failed_row(index, overrides, "fmu", _killed(timeout), _time.perf_counter() - t0)
    except RunError as error:
        return failed_row(index, overrides, "fmu", str(error), _time.perf_counter() - t0, error.time)
    except ScenarioError as error:
        return failed_row(index, overrides, "fmu", str(error), _time.perf_counter() - t0)
    except Exception as error:  # noqa: BLE001 - recorded, never lost
        detail = traceback.format_exception_only(type(error), error)[-1].strip()
        return failed_row(index, overrides, "fmu", f"unexpected error: {detail}", _time.perf_counter() - t0)


def batch_task(scenario: Scenario, runs: list[tuple[int, dict]], timeout: float | None = None) -> list[dict]:
    from .batch_engine import run_batch

    try:
        if timeout is None:
            return run_batch(scenario, runs)
        t0 = _time.perf_counter()
        try:
            return killable(lambda: run_batch(scenario, runs), timeout + KILL_GRACE)
        except TimeoutError:
            return [failed_row(i, o, "batch", _killed(timeout), _time.perf_counter() - t0) for i, o in runs]
    except Exception as error:  # noqa: BLE001
        detail = traceback.format_exception_only(type(error), error)[-1].strip()
        return [failed_row(i, o, "batch", f"unexpected error: {detail}") for i, o in runs]


def _killed(timeout: float) -> str:
    return f"timed out after {timeout:g} s (killed while computing, e.g. inside one long FMU step)"


def killable(compute: Callable[[], object], limit: float) -> object:
    """compute() in a forked child process, its value returned or its exception raised here;
    TimeoutError when the child has not answered within `limit` s (it is killed),
    ChildProcessError when it died before answering.

    os.fork, not multiprocessing: Dask's worker processes are daemonic, and multiprocessing
    refuses children of daemonic processes. The child only computes, pickles and exits.
    """
    import os
    import pickle
    import select
    import signal

    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: answers (True, value) or (False, the exception), so no reason is lost
        status = 0
        try:
            os.close(read_end)
            try:
                answer = (True, compute())
            except Exception as error:  # noqa: BLE001 - sent to the parent, which raises it
                answer = (False, error)
            try:
                data = pickle.dumps(answer)
            except Exception as error:  # noqa: BLE001 - an unpicklable value or exception: its words
                data = pickle.dumps((False, RuntimeError(f"{type(error).__name__}: {error}")))
            with os.fdopen(write_end, "wb") as out:
                out.write(data)
        except BaseException:  # noqa: BLE001 - the parent reports a child that says nothing
            status = 1
        finally:
            os._exit(status)  # no atexit handlers, no cleanup of the parent's objects
    os.close(write_end)
    chunks, deadline = [], _time.monotonic() + limit
    try:
        while True:
            left = deadline - _time.monotonic()
            if left <= 0 or not select.select([read_end], [], [], left)[0]:
                os.kill(pid, signal.SIGKILL)
                raise TimeoutError(f"no answer within {limit:g} s")
            chunk = os.read(read_end, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(read_end)
        os.waitpid(pid, 0)
    try:
        answered, value = pickle.loads(b"".join(chunks))
    except Exception:  # noqa: BLE001 - the child died before writing everything
        raise ChildProcessError("the run's process died before it answered") from None
    if not answered:
        raise value
    return value


# --- client side ---------------------------------------------------------------------------
def local_cluster(workers: int | None = None):
    """A LocalCluster of single-threaded worker processes (quiet; its HTTP server on a free port)."""
    import os

    from dask.distributed import LocalCluster

    n = workers or max(1, os.cpu_count() or 1)
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR)


def run_sweep(scenario: Scenario, runs: list[dict], engine: str = "fmu", fmu: str | Path | None = None,
              scheduler: str | None = None, workers: int | None = None, client=None, progress: bool = True,
              chunk: int | None = None, timeout: float | None = None, deadline: float | None = None,
              on_row: Callable[[dict], None] | None = None) -> SweepResult:
    """Run every override dict in `runs` on Dask; returns one row per run, in run order.

    client: an existing dask.distributed Client (else one is made: `scheduler` address, or a
    LocalCluster of `workers` processes, shut down at the end). timeout: wall-clock limit of
    one FMU run (s). deadline: limit of the whole sweep (s); runs not done by then are
    cancelled and recorded as failed.
    """
    from dask.distributed import Client

    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    varied = list(dict.fromkeys(k for r in runs for k in r))
    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler:
                try:
                    client = own_client = Client(scheduler, timeout="15s")
                except (OSError, TimeoutError) as error:
                    raise ConnectionError(f"--scheduler {scheduler}: cannot connect: {error}") from None
            else:
                own_cluster = local_cluster(workers)
                client = own_client = Client(own_cluster)
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        if n_workers == 0:
            try:
                client.wait_for_workers(1, timeout=60)
            except TimeoutError:
                raise ConnectionError(f"the Dask cluster at {client.scheduler.address} has no workers") from None
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        t0 = _time.perf_counter()
        futures = _submit(client, scenario, runs, engine, fmu, n_workers, chunk, timeout)
        rows = _gather(futures, len(runs), engine, progress, on_row, deadline)
        wall = _time.perf_counter() - t0
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    rows.sort(key=lambda r: r["run"])
    return SweepResult(scenario, engine, varied, rows, wall, n_workers)


def _submit(client, scenario, runs, engine, fmu, n_workers, chunk, timeout) -> dict:
    """Futures -> the (index, overrides) runs each one computes."""
    indexed = list(enumerate(runs))
    if engine == "fmu":
        if fmu is None:
            from .runner import default_fmu

            fmu = default_fmu()
        data = Path(fmu).read_bytes()
        digest = fmu_digest(fmu)
        shipped = client.scatter(data, broadcast=True, hash=False)
        return {client.submit(fmu_task, shipped, digest, scenario, i, o, timeout, pure=False): [(i, o)]
                for i, o in indexed}
    size = chunk or max(1, min(DEFAULT_CHUNK, math.ceil(len(runs) / n_workers)))
    chunks = [indexed[k:k + size] for k in range(0, len(indexed), size)]
    return {client.submit(batch_task, scenario, c, timeout, pure=False): c for c in chunks}


def _gather(futures: dict, total: int, engine, progress, on_row, deadline) -> list[dict]:
    from dask.distributed import as_completed

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="run", desc=f"sweep ({engine})", dynamic_ncols=True)
    rows = []
    pending = dict(futures)
    try:
        try:
            for future in as_completed(list(futures), timeout=deadline):
                rows += _collect(future, pending.pop(future), engine, on_row, bar)
        except TimeoutError:
            for future, members in pending.items():
                future.cancel()
                late = [failed_row(i, o, engine, f"not finished within the sweep's deadline of {deadline:g} s")
                        for i, o in members]
                rows += late
                if on_row is not None:
                    for row in late:
                        on_row(row)
    finally:
        if bar is not None:
            bar.close()
    return rows


def _collect(future, members, engine, on_row, bar) -> list[dict]:
    """The rows of one finished future (failed rows if the task itself died)."""
    try:
        got = future.result()
        got = got if isinstance(got, list) else [got]
    except Exception as error:  # noqa: BLE001 - a dead worker or task: the runs still get rows
        reason = f"task failed: {type(error).__name__}: {error}"
        got = [failed_row(i, o, engine, reason) for i, o in members]
    future.release()
    for row in got:
        if on_row is not None:
            on_row(row)
    if bar is not None:
        bar.update(len(got))
        bar.failed = getattr(bar, "failed", 0) + sum(r["status"] != "ok" for r in got)
        bar.set_postfix(failed=bar.failed, refresh=False)
    return got


# --- results ---------------------------------------------------------------------------------
def write_rows(result: SweepResult, path: str | Path) -> Path:
    """Write the rows as Parquet (.parquet) or CSV (.csv)."""
    path = Path(path)
    cols = result.columns
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise ValueError(f"--output {str(path)!r}: the file must end in .parquet or .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: [r.get(c) for r in result.rows] for c in cols})
        pq.write_table(table, path)
    else:
        import csv

        with path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
            writer.writeheader()
            for r in result.rows:
                writer.writerow({c: r.get(c, "") for c in cols})
    return path


def read_rows(path: str | Path) -> list[dict]:
    """Read rows written by write_rows (Parquet or CSV; CSV values come back as strings)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    import csv

    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
