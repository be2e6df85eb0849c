"""The `quadfmu` subcommands for scenarios and sweeps: run, figures, export, list, sweep.

Thin: parse arguments, call the library, print. Bad input (an unknown scenario or variable, a
bad --vary range, an invalid scenario file, a path that cannot be written) prints one line naming
the bad value and exits 2.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

USAGE_ERROR = 2


NATIVE_HELP = "run quad_native.fmu (the model compiled to C) from the user cache; built on first use (needs cc)"


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the subcommands on quadfmu's argparse subparsers."""
    run = sub.add_parser("run", help="run a scenario through fmpy, check it, write results and the figure")
    run.add_argument("scenario", help="a shipped scenario's name (e.g. takeoff; see `quadfmu list`) or a .toml path")
    run.add_argument("--output", help="result CSV (fmpy's format: time and every output)")
    run.add_argument("--plot", help="figure PNG: rotor traces in 3D beside attitude, rates and position")
    run.add_argument("--fmu", help="FMU to run (default: quad.fmu from the user cache, built on first use)")
    run.add_argument("--native", action="store_true", help=NATIVE_HELP)
    run.add_argument("--write-reference", metavar="PATH",
                     help="store the result as a regression reference, e.g. scenarios/references/NAME_ref.csv")
    run.add_argument("--view", action="store_true",
                     help="when the run ends, replay it in a 3D view in the browser (prints the address; docs/view.md)")
    from ..view.commands import add_view_options

    add_view_options(run)
    run.set_defaults(func=_run)

    figures = sub.add_parser("figures", help="run scenarios and write their figures (default: all)")
    figures.add_argument("scenarios", nargs="*", help="names or paths (default: every shipped scenario)")
    figures.add_argument("--dir", default=".", help="folder for NAME.png (default: the current directory)")
    figures.add_argument("--fmu", help="FMU to run (default: quad.fmu from the user cache)")
    figures.add_argument("--native", action="store_true", help=NATIVE_HELP)
    figures.set_defaults(func=_figures)

    export = sub.add_parser("export", help="write a scenario's fmpy input CSV and print its `fmpy simulate` command")
    export.add_argument("scenarios", nargs="*", help="names or paths (default: every shipped scenario)")
    export.add_argument("--dir", default=".", help="folder for NAME_in.csv (default: the current directory)")
    export.set_defaults(func=_export)

    lister = sub.add_parser("list", help="list the shipped scenarios, by group, one line each")
    lister.set_defaults(func=_list)

    sweep = sub.add_parser("sweep", help="run a scenario many times with varied parameters/inputs on Dask")
    sweep.add_argument("scenario", help="a shipped scenario's name or a path to a .toml file")
    sweep.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI[:N]",
                       help="a parameter or constant input and its range, N points with the ends (default 5); "
                            "several --vary make the full grid")
    sweep.add_argument("--samples", type=int, help="N random draws, uniform in the ranges, instead of the grid "
                                                    "(the ranges' own :N is then ignored)")
    sweep.add_argument("--seed", type=int, default=0, help="random seed for --samples (default 0)")
    sweep.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                                           "(default: start a LocalCluster)")
    sweep.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")
    sweep.add_argument("--engine", choices=("fmu", "batch"), default="fmu",
                       help="fmu: each run through quad.fmu (fmpy); batch: the vectorised core")
    sweep.add_argument("--stop-time", type=float, help="override the scenario's stop time (s)")
    sweep.add_argument("--timeout", type=float, help="wall-clock limit per run (s; per chunk for --engine batch): "
                                                      "slower runs are stopped, even inside one FMU step, and fail")
    sweep.add_argument("--chunk", type=int, help="runs per task for --engine batch")
    sweep.add_argument("--output", required=True, help="results file: .parquet or .csv, one row per run")
    sweep.add_argument("--plot", help="summary PNG (default: next to --output, NAME.png)")
    sweep.add_argument("--fmu", help="FMU to run (default: quad.fmu from the user cache)")
    sweep.add_argument("--native", action="store_true", help=NATIVE_HELP)
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.set_defaults(func=_sweep)


def guarded(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn the library's input errors into one-line messages and exit code 2."""

    def run(args: argparse.Namespace) -> int:
        from .design import DesignError
        from .spec import ScenarioError

        try:
            return func(args)
        except BrokenPipeError:  # the reader of our output is gone (`quadfmu list | head`): quadfmu.cli ends quietly
            raise
        except (UsageError, ScenarioError, DesignError, OSError, ValueError) as error:  # OSError: also ConnectionError
            print(f"quadfmu {args.command}: error: {error}", file=sys.stderr)
            return USAGE_ERROR

    return run


def _fmu(args: argparse.Namespace) -> Path | None:
    """The FMU the user asked for (--fmu, checked, or --native), None for the default quad.fmu."""
    if getattr(args, "native", False):
        if args.fmu is not None:
            raise UsageError(f"--native and --fmu {args.fmu!r}: give one of them")
        from ..registry import QUAD_NATIVE, cached_fmu

        try:
            return cached_fmu(QUAD_NATIVE, print)
        except RuntimeError as error:  # no C compiler, or the C did not compile
            raise UsageError(f"--native: {error}") from None
    if args.fmu is None:
        return None
    import zipfile

    path = Path(args.fmu)
    if not path.is_file():
        raise UsageError(f"--fmu {args.fmu!r}: no such file")
    if not zipfile.is_zipfile(path):
        raise UsageError(f"--fmu {args.fmu!r}: not an FMU (an FMU is a zip file)")
    with zipfile.ZipFile(path) as archive:
        if "modelDescription.xml" not in archive.namelist():
            raise UsageError(f"--fmu {args.fmu!r}: not an FMU (no modelDescription.xml in the zip file)")
    from fmpy import read_model_description

    try:
        md = read_model_description(str(path), validate=False)
    except Exception as error:  # noqa: BLE001 - fmpy raises whatever its XML parser does
        raise UsageError(f"--fmu {args.fmu!r}: unreadable modelDescription.xml: {error}") from None
    if md.coSimulation is None:
        raise UsageError(f"--fmu {args.fmu!r}: not a Co-Simulation FMU")
    return path


INTERRUPTED = 130


@contextlib.contextmanager
def _interruptible():
    """Ctrl-C sets a flag the run checks between steps, instead of raising KeyboardInterrupt
    wherever the interpreter is (inside the FMU's doStep that is fmi2Fatal from pythonfmu).
    Yields the flag: a list, true once interrupted. A second Ctrl-C interrupts at once."""
    flag: list[bool] = []
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def stop(signum, frame):
        if flag:
            raise KeyboardInterrupt
        flag.append(True)

    previous = signal.signal(signal.SIGINT, stop)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _scenarios(names: list[str]):
    from .spec import load_scenario, scenario_names

    return [load_scenario(n) for n in (names or scenario_names())]


@guarded
def _run(args) -> int:
    from ..host import RunError
    from .plots import plot_scenario
    from .references import write_reference
    from .runner import run_scenario, write_result
    from .spec import load_scenario

    scenario = load_scenario(args.scenario)
    for option in ("output", "plot", "write_reference"):
        value = getattr(args, option)
        if value and Path(value).is_dir():
            raise UsageError(f"--{option.replace('_', '-')} {value!r} is a folder; give a file name")
    fmu = _fmu(args)
    with _interruptible() as interrupted:
        try:
            outcome = run_scenario(scenario, fmu=fmu, step_finished=lambda *_: not interrupted)
        except RunError as error:
            if interrupted and error.result is not None and args.output:
                print(f"wrote {write_result(error.result, args.output)} ({len(error.result)} samples)")
            if interrupted:
                print(f"{scenario.name}: interrupted at t = {error.time:.6g} s", file=sys.stderr)
                return INTERRUPTED
            print(f"{scenario.name}: run failed: {error}", file=sys.stderr)
            return 1
    print(outcome.check)
    print(f"({len(outcome.result)} samples, {outcome.wall_time:.2f} s)")
    if args.output:
        print(f"wrote {write_result(outcome.result, args.output)}")
    if args.plot:
        print(f"wrote {plot_scenario(outcome.result, scenario, args.plot, outcome.check)}")
    if args.write_reference:
        print(f"wrote {write_reference(outcome.result, scenario, args.write_reference)}")
    if args.view:
        from ..view.commands import scenario_geometry, scenario_wind, show_replay
        from ..view.replay import replay_from_array

        replay = replay_from_array(outcome.result, f"{scenario.name}.csv")
        status = show_replay(replay, scenario_geometry(scenario), args, f"{scenario.name}: {scenario.description}",
                             scenario_wind(scenario))
        if status:
            return status
    return 0 if outcome.check.passed else 1


@guarded
def _figures(args) -> int:
    from ..host import RunError
    from .plots import plot_scenario
    from .runner import default_fmu, run_scenario

    folder = Path(args.dir)
    fmu = _fmu(args) or default_fmu()
    status = 0
    for scenario in _scenarios(args.scenarios):
        try:
            outcome = run_scenario(scenario, fmu=fmu)
        except RunError as error:
            print(f"{scenario.name}: run failed: {error}", file=sys.stderr)
            status = 1
            continue
        path = plot_scenario(outcome.result, scenario, folder / f"{scenario.name}.png", outcome.check)
        print(f"{scenario.name}: check {'PASS' if outcome.check.passed else 'FAIL'}; wrote {path}")
        status |= 0 if outcome.check.passed else 1
    return status


@guarded
def _export(args) -> int:
    from .fmpy_cli import fmpy_command, write_input_csv

    folder = Path(args.dir)
    for scenario in _scenarios(args.scenarios):
        path = write_input_csv(scenario, folder)
        print(f"# {scenario.name}: wrote {path}")
        print(fmpy_command(scenario, input_file=_display(path)))
    return 0


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


@guarded
def _list(args) -> int:
    from .spec import SCENARIO_GROUPS, load_scenario, shipped_scenarios

    for group, names in shipped_scenarios().items():
        print(f"# {SCENARIO_GROUPS[group]}")
        for name in names:
            print(f"{name:18s} {load_scenario(name).description}")
    return 0


@guarded
def _sweep(args) -> int:
    try:
        import dask.distributed  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError as error:
        raise UsageError(f"quadfmu sweep needs the sweep extra ({error.name} is missing): "
                         "pip install 'quadfmu[sweep]'") from None
    from .design import design
    from .plots import plot_sweep
    from .spec import load_scenario
    from .sweep import run_sweep, write_rows

    scenario = load_scenario(args.scenario)
    if args.stop_time is not None:
        scenario = scenario.with_stop_time(args.stop_time)
    output = Path(args.output)
    if output.suffix.lower() not in (".parquet", ".csv"):
        raise UsageError(f"--output {args.output!r}: the file must end in .parquet or .csv")
    if args.samples is not None and args.samples < 1:
        raise UsageError(f"--samples {args.samples}: must be >= 1")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be >= 1")
    if args.scheduler and args.workers:
        raise UsageError("--workers starts a LocalCluster; it cannot be combined with --scheduler")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk {args.chunk}: must be >= 1")
    if args.timeout is not None and not args.timeout > 0:
        raise UsageError(f"--timeout {args.timeout}: must be > 0")
    if args.scheduler and not args.scheduler.startswith(("tcp://", "tls://", "ws://", "wss://", "inproc://")):
        raise UsageError(f"--scheduler {args.scheduler!r}: expected an address like tcp://HOST:PORT")
    runs = design(scenario, args.vary, args.samples, args.seed)
    fmu = _fmu(args)
    plot = Path(args.plot) if args.plot else output.with_suffix(".png")
    for path in (output, plot):  # before the sweep, not after it: a bad path must not cost its results
        path.parent.mkdir(parents=True, exist_ok=True)
    if args.engine == "fmu" and fmu is None:
        from .runner import default_fmu

        fmu = default_fmu()
    result = run_sweep(scenario, runs, engine=args.engine, fmu=fmu, scheduler=args.scheduler,
                       workers=args.workers, progress=not args.no_progress, chunk=args.chunk, timeout=args.timeout)
    write_rows(result, output)
    passed = sum(1 for r in result.rows if r["status"] == "ok" and r["passed"])
    print(f"{len(result.rows)} runs on {result.workers} worker(s) in {result.wall_time:.1f} s "
          f"({result.runs_per_second:.1f} runs/s): {passed} passed the check, {result.n_failed} failed")
    for row in [r for r in result.rows if r["status"] != "ok"][:5]:
        print(f"  run {row['run']} failed: {row['error']}")
    print(f"wrote {output}")  # before the figure: whatever happens to it, the results and summary are out
    plot_sweep(result.rows, result.varied, plot, title=f"{scenario.name} sweep ({args.engine} engine)")
    print(f"wrote {plot}")
    return 0
