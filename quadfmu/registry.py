"""The FMUs this installation can make, by model identifier, and which one a host flies by default.

    quad             quad.fmu: the Python model, built with pythonfmu (needs Python in the host)
    quad_native      quad_native.fmu: the same model compiled to C (needs a C compiler to build)
    mavlink_gateway  mavlink_gateway.fmu, and any other FMU a package declares through the
                     `quadfmu.fmus` entry point (pyproject.toml): a function returning an FmuSpec

Every command that needs an FMU by name (`quadfmu build`, `quadfmu cosim`, `quadfmu run`,
`mavbridge`) takes it from here, so adding an FMU is one entry, not a branch in each. Built FMUs
are kept in the user cache (quadfmu.fmu.cache), one file per build tag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .fmu.build import FmuSpec, build_fmu, build_tag, quad_spec
from .fmu.cache import cached_build, cached_path

# FMUs other packages define (mavbridge's mavlink_gateway.fmu): entry points in this group name
# a function returning an FmuSpec. quadfmu builds them without importing those packages itself.
SPEC_ENTRY_POINTS = "quadfmu.fmus"
QUAD, QUAD_NATIVE = "quad", "quad_native"


@dataclass(frozen=True)
class FmuKind:
    """One FMU this installation can build."""

    model: str  # model identifier; the file is <model>.fmu
    tag: Callable[[], str]  # build tag: a hash of what the FMU is built from
    build: Callable[[Path], Path]  # writes the FMU to the given .fmu path, returns it
    # why this machine cannot build it ("" if it can), asked before building
    unavailable: Callable[[], str] = lambda: ""

    @property
    def file_name(self) -> str:
        return f"{self.model}.fmu"


def _from_spec(spec: Callable[[], FmuSpec], model: str) -> FmuKind:
    return FmuKind(model, tag=lambda: build_tag(spec()), build=lambda dest: build_fmu(spec(), Path(dest)))


def _native_unavailable() -> str:
    from .native.build import native_unavailable

    return native_unavailable()


def _native() -> FmuKind:
    def tag() -> str:
        from .native.build import native_tag

        return native_tag()

    def build(dest: Path) -> Path:
        from .native.build import build_native

        return build_native(dest)

    return FmuKind(QUAD_NATIVE, tag, build, _native_unavailable)


def fmu_kinds() -> dict[str, FmuKind]:
    """Every FMU this installation can build: model identifier -> its kind."""
    from importlib.metadata import entry_points

    kinds = {QUAD: _from_spec(quad_spec, QUAD), QUAD_NATIVE: _native()}
    for point in entry_points(group=SPEC_ENTRY_POINTS):
        if point.name not in kinds:
            kinds[point.name] = _from_spec(lambda point=point: point.load()(), point.name)
    return kinds


def fmu_kind(model: str) -> FmuKind:
    """The FMU of that model identifier (KeyError naming the known ones)."""
    kinds = fmu_kinds()
    if model not in kinds:
        raise KeyError(f"no FMU named {model!r} is installed (known: {', '.join(sorted(kinds))})")
    return kinds[model]


def cached_fmu(model: str = QUAD, announce: Callable[[str], None] | None = None) -> Path:
    """The cached build of that FMU, built first if this version of it is not in the cache yet.
    Raises RuntimeError with the reason when this machine cannot build it."""
    kind = fmu_kind(model)
    tag = kind.tag()
    if not cached_path(model, tag).is_file():
        reason = kind.unavailable()
        if reason:
            raise RuntimeError(f"{kind.file_name} cannot be built here: {reason}")
    return cached_build(model, tag, kind.build, announce)


def can_provide(model: str) -> str:
    """Why `cached_fmu(model)` would fail here ("" if the cache has it or this machine can build it)."""
    kind = fmu_kind(model)
    return "" if cached_path(model, kind.tag()).is_file() else kind.unavailable()


def default_vehicle_fmu(announce: Callable[[str], None] | None = None) -> tuple[Path, str]:
    """The FMU a flight host (mavbridge) flies when none is named, and one line saying which and why:
    quad_native.fmu where it can be built here (faster, same results), quad.fmu otherwise."""
    reason = can_provide(QUAD_NATIVE)
    if not reason:
        return cached_fmu(QUAD_NATIVE, announce), "flying quad_native.fmu (the model compiled to C; --fmu for another)"
    return cached_fmu(QUAD, announce), f"flying quad.fmu (quad_native.fmu cannot be built here: {reason})"
