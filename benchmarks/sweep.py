"""Sweep throughput: runs per second of the FMU engine on 1 vs 2 Dask workers, and FMU vs batch engine.

    .venv/bin/python benchmarks/sweep.py [--scenario step_response] [--runs 64] [--stop-time 2]

Each configuration gets its own LocalCluster of single-threaded worker processes; a warm-up
sweep first (imports, FMU extraction and instantiation on every worker), then the timed sweep
of the same runs (a grid over kp and phi0). Cluster start-up is not counted. Prints a table.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dask.distributed import Client

from quadfmu.scenarios import default_fmu, load_scenario
from quadfmu.scenarios.design import design
from quadfmu.scenarios.sweep import local_cluster, run_sweep


def measure(scenario, runs, engine: str, workers: int, fmu) -> dict:
    with local_cluster(workers) as cluster, Client(cluster) as client:
        client.wait_for_workers(workers, timeout=60)
        warm = runs[: 2 * workers] if engine == "fmu" else runs
        run_sweep(scenario, warm, engine=engine, fmu=fmu, client=client, progress=False)
        t0 = time.perf_counter()
        result = run_sweep(scenario, runs, engine=engine, fmu=fmu, client=client, progress=False)
        wall = time.perf_counter() - t0
    failed = result.n_failed
    return {"engine": engine, "workers": workers, "runs": len(runs), "failed": failed, "wall": wall,
            "rate": len(runs) / wall}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="step_response")
    parser.add_argument("--runs", type=int, default=256, help="grid size (rounded to a square)")
    parser.add_argument("--stop-time", type=float, default=2.0, help="simulated seconds per run")
    args = parser.parse_args(argv)

    side = max(2, round(math.sqrt(args.runs)))
    scenario = load_scenario(args.scenario).with_stop_time(args.stop_time)
    runs = design(scenario, [f"kp=4:12:{side}", f"phi0=-0.8:0:{side}"])
    fmu = default_fmu()
    steps = round(args.stop_time / scenario.parameter("h"))
    print(f"{scenario.name}: {len(runs)} runs of {args.stop_time:g} s ({steps} internal steps, "
          f"{round(args.stop_time / scenario.output_interval)} output points each); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (other work skews the ratios)")
    results = [measure(scenario, runs, "fmu", 1, fmu), measure(scenario, runs, "fmu", 2, fmu),
               measure(scenario, runs, "batch", 1, fmu), measure(scenario, runs, "batch", 2, fmu)]
    print(f"{'engine':8s} {'workers':>7s} {'runs':>5s} {'failed':>6s} {'wall (s)':>9s} {'runs/s':>8s}")
    for r in results:
        print(f"{r['engine']:8s} {r['workers']:7d} {r['runs']:5d} {r['failed']:6d} {r['wall']:9.2f} {r['rate']:8.1f}")
    fmu1, fmu2, batch1, batch2 = (r["rate"] for r in results)
    print(f"FMU engine, 2 workers / 1 worker: {fmu2 / fmu1:.2f}x")
    print(f"batch engine, 2 workers / 1 worker: {batch2 / batch1:.2f}x")
    print(f"batch / FMU engine on 2 workers: {batch2 / fmu2:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
