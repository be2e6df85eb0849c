"""`mavbridge --autopilot px4|ardupilot`: the plant, and with --launch the autopilots too."""

from __future__ import annotations

import argparse
import json
import logging
import signal
import subprocess
import tempfile
import threading
from pathlib import Path

from ..air import air_start_values
from ..view import FlightOutputs
from .launch import default_ardupilot_defaults, read_param_file, start_ardupilot, start_px4, stop_process
from .lockstep import Plant, PlantOptions

log = logging.getLogger("mavbridge")
PARAMS = Path(__file__).resolve().parent / "params"


def plant_options(args: argparse.Namespace) -> PlantOptions:
    return PlantOptions(autopilot=args.autopilot, fmu=args.fmu, vehicle=args.vehicle, frame=args.frame,
                        instances=args.instances, first_instance=args.first_instance, speed=args.speed,
                        rate=args.rate, home=tuple(args.home) if args.home else None,
                        sensor_noise=args.sensor_noise, seed=args.seed, duration=args.duration,
                        parameters=air_start_values(args.wind, args.turbulence))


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


def run_plant(args: argparse.Namespace) -> int:
    try:
        plant = Plant(plant_options(args))
    except (OSError, ValueError, KeyError) as error:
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
        plant.run()
        stats = plant.stats()
        log.info("stopped at t = %.3f s sim after %.3f s wall (real-time factor %.3f, plant CPU %.0f %%)",
                 stats["sim_time"], stats["wall_time"], stats["real_time_factor"], 100 * stats["cpu_share"])
        if args.stats_json:
            args.stats_json.write_text(json.dumps(stats, indent=1))
        return 0
    except (OSError, ValueError) as error:
        print(f"mavbridge: {error}", flush=True)
        return 1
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
