"""The `quadfmu` command: a thin layer over the library (build, run, sweep, cosim, view).

Exit codes, the same for every subcommand: 0 done (and every check passed), 1 a run failed or a check
did not pass, 2 bad input (a scenario, FMU file, name, number or path; one line says which),
3 an internal error (one line; a bug to report), 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import os
import sys
from functools import partial
from pathlib import Path


def _build(args: argparse.Namespace) -> int:
    from .registry import QUAD, QUAD_NATIVE, fmu_kind

    models = [QUAD] if not (args.gateway or args.native) or args.all else []
    if args.gateway or args.all:
        models.append("mavlink_gateway")
    if args.native:  # not part of --all: it needs a C compiler
        models.append(QUAD_NATIVE)
    try:
        kinds = [fmu_kind(model) for model in models]
    except KeyError as error:  # mavlink_gateway.fmu is defined by mavbridge: not installed here
        print(f"quadfmu build: {error.args[0]}", file=sys.stderr)
        return 2
    if args.fmi_version != 2 and not args.native:
        print(f"quadfmu build: --fmi-version {args.fmi_version}: only quad_native (--native) is built for FMI 3.0",
              file=sys.stderr)
        return 2
    builders = [(kind.file_name, kind.build) for kind in kinds]
    if args.native:  # every platform (or this machine's only), FMI 2.0 or 3.0
        from .native.build import FMU_NAMES, build_native

        builders[-1] = (FMU_NAMES[args.fmi_version],
                        partial(build_native, fmi_version=args.fmi_version,
                                platforms="host" if args.host_only else "all",
                                announce=partial(print, file=sys.stderr)))
    out = Path(args.output) if args.output else Path.cwd()
    if len(builders) > 1 and out.suffix == ".fmu":
        print(f"quadfmu build: --output {out} names one file; this writes {len(builders)} FMUs, give a folder",
              file=sys.stderr)
        return 2
    for name, build in builders:
        target = out / name if out.is_dir() or out.suffix != ".fmu" else out
        try:
            print(f"wrote {build(target)}")
        except OSError as error:  # an unwritable or impossible --output
            print(f"quadfmu build: cannot write {target}: {error}", file=sys.stderr)
            return 2
        except RuntimeError as error:  # quad_native: no C compiler, or it failed
            print(f"quadfmu build: {error}", file=sys.stderr)
            return 2
    return 0


def _cosim(args: argparse.Namespace) -> int:
    import tempfile

    from .cosim import CosimError, prepare_system, run_system

    try:
        with tempfile.TemporaryDirectory(prefix="quadfmu_cosim_") as workdir:
            system = prepare_system(args.system, Path(workdir))
            result = run_system(system, args.stop_time, args.step, args.real_time, args.set or [])
    except (CosimError, OSError) as error:  # OSError: building a missing FMU failed to write it
        print(f"quadfmu cosim: {error}", file=sys.stderr)
        return 2
    print(f"t = {result.time:.3f} s")
    for instance, values in result.values.items():
        shown = {k: values[k] for k in args.show.split(",") if k in values}
        print(f"{instance}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                          for k, v in shown.items()))
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadfmu", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build quad.fmu (and/or mavlink_gateway.fmu)")
    build.add_argument("-o", "--output", help="FMU path or folder (default: the current directory)")
    build.add_argument("--gateway", action="store_true", help="build mavlink_gateway.fmu (instead of quad.fmu)")
    build.add_argument("--native", action="store_true",
                       help="build quad_native.fmu, the model compiled to C (needs a C compiler)")
    build.add_argument("--all", action="store_true", help="build quad.fmu and mavlink_gateway.fmu (add --native for "
                                                          "all three)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                       help="with --native: 3 writes quad_native_fmi3.fmu, the FMI 3.0 build (default 2)")
    build.add_argument("--host-only", action="store_true",
                       help="with --native: this machine's binary only (default: every platform zig can "
                            "cross-compile for; see docs/native.md)")
    build.set_defaults(func=_build)
    cosim = sub.add_parser("cosim", help="run an SSP system of FMUs on libcosim")
    cosim.add_argument("system", help="a .ssd file, a folder with SystemStructure.ssd, or a shipped system's name "
                                      "(ground_station)")
    cosim.add_argument("--real-time", action="store_true", help="pace the co-simulation in real time")
    cosim.add_argument("--stop-time", type=float, default=60.0, help="simulated seconds (default 60)")
    cosim.add_argument("--step", type=float, default=None, help="communication step in s (default: the system's)")
    cosim.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE", help="start value (repeatable)")
    cosim.add_argument("--show", default="x,y,z,armed,custom_mode", help="variables to print at the end")
    cosim.set_defaults(func=_cosim)
    from .scenarios.commands import add_commands

    add_commands(sub)  # run, figures, export, list, sweep
    from .view.commands import add_view_command

    add_view_command(sub)  # view
    return parser


INTERNAL_ERROR = 3
INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"quadfmu {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:  # `quadfmu list | head -3`: the reader took what it wanted; nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nor at exit, flushing what is left
        return 0
    except Exception as error:  # noqa: BLE001 - never a traceback: one line, a distinct exit code
        print(f"quadfmu {args.command}: internal error: {type(error).__name__}: {error}", file=sys.stderr)
        return INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
