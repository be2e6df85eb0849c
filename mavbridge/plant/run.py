"""`mavbridge --autopilot px4|ardupilot`: the plant, and with --launch the autopilots too.

With --instances N > 1 each vehicle gets a process of its own (forked here, with its own loop,
ports and working directory, as `--instances 1 --first-instance K` would): one Python loop can
use one core, so vehicles in one loop would share a core however many the machine has.
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import math
import multiprocessing
import os
import signal
import subprocess
import tempfile
import threading
from pathlib import Path

from ..air import air_start_values
from ..view import FlightOutputs
from .frameloop import FrameLoopUnavailable
from .launch import default_ardupilot_defaults, read_param_file, start_ardupilot, start_px4, stop_process
from .lockstep import Plant, PlantOptions

log = logging.getLogger("mavbridge")
PARAMS = Path(__file__).resolve().parent / "params"


def plant_options(args: argparse.Namespace) -> PlantOptions:
    return PlantOptions(autopilot=args.autopilot, fmu=args.fmu, vehicle=args.vehicle, frame=args.frame,
                        instances=args.instances, first_instance=args.first_instance, speed=args.speed,
                        rate=args.rate, home=tuple(args.home) if args.home else None,
                        sensor_noise=args.sensor_noise, seed=args.seed, duration=args.duration,
                        parameters=air_start_values(args.wind, args.turbulence), frame_loop=args.frame_loop or "auto")


def launch(plant: Plant, args: argparse.Namespace, workdir: Path) -> list[subprocess.Popen]:
    """Start one autopilot per plant vehicle, with the parameters its vehicle needs."""
    procs = []
    for v in plant.vehicles:
        if plant.profile.name == "px4":
            params_file = args.autopilot_params or (PARAMS / "px4_paper.params" if v.vehicle == "paper" else None)
            params = read_param_file(params_file) if params_file else {}
            procs.append(start_px4(args.launch, v.instance, workdir, params))
        else:
            defaults = default_ardupilot_defaults(args.launch, v.frame)
            if args.autopilot_params:
                defaults.append(Path(args.autopilot_params))
            speedup = 100.0 if args.speed == 0 else args.speed
            home = tuple(args.home) if args.home else None
            procs.append(start_ardupilot(args.launch, v.instance, workdir, defaults, speedup, home))
        log.info("instance %d: started %s (pid %d) in %s", v.instance, plant.profile.name, procs[-1].pid, workdir)
    return procs


def _write_stats(path: Path, stats: dict) -> None:
    """Whole or not at all: a reader never sees half a file."""
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(stats, indent=1))
    part.replace(path)


def run_plant(args: argparse.Namespace) -> int:
    if args.instances > 1:
        return run_processes(args)
    return run_one(args)


def run_processes(args: argparse.Namespace) -> int:
    """One process per vehicle; stops them all on SIGINT / SIGTERM; merges their statistics."""
    if args.fmu is None:  # found (or built) once, not by every process at the same time
        from ..hosting import default_fmu_path

        args.fmu = default_fmu_path()
    context = multiprocessing.get_context("fork")
    children, parts = [], []
    for k in range(args.instances):
        one = copy.copy(args)
        one.instances, one.first_instance = 1, args.first_instance + k
        if args.workdir is not None:
            one.workdir = args.workdir / f"instance{one.first_instance}"
        if args.stats_json is not None:
            one.stats_json = args.stats_json.with_name(f"{args.stats_json.name}.instance{one.first_instance}")
            parts.append(one.stats_json)
        child = context.Process(target=_run_child, args=(one,), name=f"plant{one.first_instance}")
        child.start()
        children.append(child)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: [c.terminate() for c in children if c.is_alive()])
        previous[signal.SIGUSR1] = signal.signal(  # each writes its statistics so far
            signal.SIGUSR1, lambda *_: [os.kill(c.pid, signal.SIGUSR1) for c in children if c.is_alive()])
    try:
        for child in children:
            child.join()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if args.stats_json is not None:
        stats = [json.loads(p.read_text()) for p in parts if p.exists()]
        if stats:
            _write_stats(args.stats_json, merge_stats(stats))
        for p in parts:
            p.unlink(missing_ok=True)
    return max((c.exitcode or 0) for c in children)


def _run_child(args: argparse.Namespace) -> None:
    raise SystemExit(run_one(args))


def merge_stats(stats: list[dict]) -> dict:
    """The statistics of several plant processes as one: the slowest vehicle's time, all CPU."""
    wall = max(s["wall_time"] for s in stats)
    sim = min(s["sim_time"] for s in stats)
    return {"autopilot": stats[0]["autopilot"], "processes": len(stats), "sim_time": sim, "wall_time": wall,
            "real_time_factor": sim / wall if wall > 0 else math.nan,
            "cpu_share": sum(s["cpu_share"] for s in stats),
            "vehicles": [v for s in stats for v in s["vehicles"]]}


def run_one(args: argparse.Namespace) -> int:
    try:
        plant = Plant(plant_options(args))
    except (OSError, ValueError, KeyError, FrameLoopUnavailable) as error:
        print(f"mavbridge: {error}", flush=True)
        return 1
    procs: list[subprocess.Popen] = []
    tmp = None
    previous = {}
    outputs = None
    try:
        try:
            outputs = FlightOutputs(plant.vehicles, [f"{v.vehicle} {v.instance}" for v in plant.vehicles], args,
                                    f"mavbridge --autopilot {args.autopilot}", plant.options.parameters)
        except OSError as error:
            print(f"mavbridge: --view/--record: {error}", flush=True)
            return 2
        for line in plant.describe():
            log.info("%s", line)
        if args.launch:
            workdir = args.workdir
            if workdir is None:
                tmp = tempfile.TemporaryDirectory(prefix=f"mavbridge_{args.autopilot}_")
                workdir = Path(tmp.name)
            workdir.mkdir(parents=True, exist_ok=True)
            procs = launch(plant, args, workdir)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, lambda *_: plant.stop())
            if args.stats_json:  # SIGUSR1: the statistics so far, now (a benchmark reads them mid-flight)
                previous[signal.SIGUSR1] = signal.signal(signal.SIGUSR1,
                                                         lambda *_: _write_stats(args.stats_json, plant.stats()))
        plant.run()
        stats = plant.stats()
        log.info("stopped at t = %.3f s sim after %.3f s wall (real-time factor %.3f, plant CPU %.0f %%)",
                 stats["sim_time"], stats["wall_time"], stats["real_time_factor"], 100 * stats["cpu_share"])
        if args.stats_json:
            _write_stats(args.stats_json, stats)
        return 0
    except (OSError, ValueError) as error:
        print(f"mavbridge: {error}", flush=True)
        return 1
    except KeyboardInterrupt:  # Ctrl-C while starting, before the handlers above: stopped, not a traceback
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        for p in procs:  # an ArduCopter waiting for a physics reply ignores SIGTERM: it is killed after 2 s
            stop_process(p, timeout=2.0)
        if outputs is not None:
            outputs.close()
        plant.close()
        if tmp is not None:
            tmp.cleanup()
