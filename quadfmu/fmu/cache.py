"""The one place built FMUs are kept for hosts that need one: the user cache.

`mavbridge` (without --fmu), `quadfmu run` / `sweep` / `figures` (without --fmu) and `quadfmu
cosim` (for components named quad.fmu, quad_native.fmu or mavlink_gateway.fmu) all take their
FMU from here through quadfmu.registry, building it on first use. The folder is $QUADFMU_CACHE
if set, else $XDG_CACHE_HOME/quadfmu, else ~/.cache/quadfmu (%LOCALAPPDATA%\\quadfmu on Windows).
A file is named MODEL-TAG.fmu, TAG being the build tag (a hash of what the FMU is built from:
its sources, variable table and pythonfmu version, or its generated C): a changed model gets a
new file, so a stale FMU is never picked up. Deleting the folder is always safe.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path


def cache_dir() -> Path:
    """Where built FMUs are kept (see the module docstring)."""
    if os.environ.get("QUADFMU_CACHE"):
        return Path(os.environ["QUADFMU_CACHE"])
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "quadfmu"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadfmu"


def cached_path(model: str, tag: str) -> Path:
    """Where the build of `model` with build tag `tag` is kept."""
    return cache_dir() / f"{model}-{tag}.fmu"


def cached_build(model: str, tag: str, build: Callable[[Path], Path],
                 announce: Callable[[str], None] | None = None) -> Path:
    """The cached build of `model` at `tag`, made with `build(path)` first if it is missing."""
    path = cached_path(model, tag)
    if not path.is_file():
        if announce is not None:
            announce(f"building {path} (first use of this version of {model}.fmu)")
        build(path)  # builders write a per-process temporary file and rename it: races are harmless
    return path
