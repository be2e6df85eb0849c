"""The one place built FMUs are kept for hosts that need one: the user cache.

`mavbridge` (without --fmu), `quadfmu run` / `sweep` / `figures` (without --fmu) and
`quadfmu cosim` (for components named quad.fmu or mavlink_gateway.fmu) all take their FMU from
here, building it on first use. The folder is $QUADFMU_CACHE if set, else
$XDG_CACHE_HOME/quadfmu, else ~/.cache/quadfmu (%LOCALAPPDATA%\\quadfmu on Windows). A file is
named MODEL-TAG.fmu, TAG being the build tag (a hash of the sources, the variable table and the
pythonfmu version): a changed model gets a new file, so a stale FMU is never picked up. Deleting
the folder is always safe.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

from .build import FmuSpec, build_fmu, build_tag, spec_named


def cache_dir() -> Path:
    """Where built FMUs are kept (see the module docstring)."""
    if os.environ.get("QUADFMU_CACHE"):
        return Path(os.environ["QUADFMU_CACHE"])
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "quadfmu"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadfmu"


def cached_fmu(spec: FmuSpec | str = "quad", announce: Callable[[str], None] | None = None) -> Path:
    """The cached build of `spec` (or of the FMU of that model identifier), built first if missing."""
    if isinstance(spec, str):
        spec = spec_named(spec)
    path = cache_dir() / f"{spec.model_identifier}-{build_tag(spec)}.fmu"
    if not path.is_file():
        if announce is not None:
            announce(f"building {path} (first use of this version of {spec.model_identifier}.fmu)")
        build_fmu(spec, path)  # writes a per-process temporary file and renames it: races are harmless
    return path


def cached_native(announce: Callable[[str], None] | None = None) -> Path:
    """quad_native.fmu from the cache, keyed by its own build tag (a hash of its generated C)."""
    from ..native.build import build_native, native_tag

    path = cache_dir() / f"quad_native-{native_tag()}.fmu"
    if not path.is_file():
        if announce is not None:
            announce(f"building {path} (first use of this version of quad_native.fmu)")
        build_native(path)
    return path
