"""The `quadfmu` command: a thin layer over the library (build, run, sweep, cosim)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _build(args: argparse.Namespace) -> int:
    from .fmu.build import REPO_ROOT, build_quad

    out = Path(args.output) if args.output else REPO_ROOT / "quad.fmu"
    if out.is_dir():
        out = out / "quad.fmu"
    path = build_quad(out)
    print(f"wrote {path}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadfmu", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="build quad.fmu")
    build.add_argument("-o", "--output", help="FMU path or folder (default: repository root/quad.fmu)")
    build.set_defaults(func=_build)
    from .scenarios.commands import add_commands

    add_commands(sub)  # run, figures, export, list, sweep
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
