"""quad_native's compiled libraries, kept in the user cache (quadfmu.fmu.cache) by what made them:
the sources' build tag, the compiler and its version, the flags and the target.

A compile takes ~10 s a target (the generated model is large), and one build makes up to five;
the FMI 2.0 and FMI 3.0 FMUs carry the same libraries, and a rebuild of unchanged sources
(another process, a new cache of FMUs) needs none of them again. Deleting the folder is safe.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

from ..fmu.cache import cache_dir


def compiled(made_by: tuple[str, ...], target: Path, compile_to: Callable[[Path], None]) -> None:
    """Write to `target` the library `compile_to(path)` writes, compiled once for `made_by` (every
    input of the compile that can change its output: tag, compiler identity, flags, target)."""
    key = hashlib.sha256("\0".join(made_by).encode()).hexdigest()[:20]
    kept = cache_dir() / "compiled" / f"quad_native-{key}{target.suffix}"
    if kept.is_file():
        shutil.copyfile(kept, target)
        return
    compile_to(target)
    kept.parent.mkdir(parents=True, exist_ok=True)
    partial = kept.with_name(f".{kept.name}.{os.getpid()}")
    shutil.copyfile(target, partial)
    partial.replace(kept)  # whole or absent, whoever compiled it at the same time


@functools.lru_cache(maxsize=8)
def cc_identity(name: str) -> str:
    """The C compiler `name` resolves to and the version it reports (a new compiler: a new key)."""
    path = shutil.which(name) or name
    try:
        version = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.TimeoutExpired):
        version = ""
    return f"{os.path.realpath(path)} {version.splitlines()[0] if version else '?'}"


def zig_identity() -> str:
    return f"zig {importlib.metadata.version('ziglang')}"
