"""Shared fixtures: quad.fmu, quad_native.fmu and mavlink_gateway.fmu built once per session, each model
FMU extracted once and fresh instances of it, FMU logging.

`any_quad` runs a test once on quad.fmu and once on quad_native.fmu (that case is `slow`: it needs
the C compiled), so a limit or a refusal that one FMU has and the other lacks fails a test."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import fmuhost
import pytest

from mavbridge.gateway.build import build_gateway, gateway_spec
from quadfmu.fmu.build import build_quad, build_tag, quad_spec
from quadfmu.native.build import NativeBuildError, build_native, compiler


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory) -> Path:
    """The session's user cache (quadfmu.fmu.cache): a temporary folder, inherited by subprocesses,
    so no test reads or fills the real ~/.cache/quadfmu."""
    folder = tmp_path_factory.mktemp("cache")
    os.environ["QUADFMU_CACHE"] = str(folder)
    return folder


def _cached_copy(fmu: Path, cache: Path, spec) -> Path:
    shutil.copyfile(fmu, cache / f"{spec.model_identifier}-{build_tag(spec)}.fmu")
    return fmu


@pytest.fixture(scope="session")
def quad_fmu(tmp_path_factory, fmu_cache) -> Path:
    """A freshly built quad.fmu (built once per session, from the working tree; also in the cache)."""
    return _cached_copy(build_quad(tmp_path_factory.mktemp("fmu") / "quad.fmu"), fmu_cache, quad_spec())


@pytest.fixture(scope="session")
def gateway_fmu(tmp_path_factory, fmu_cache) -> Path:
    """A freshly built mavlink_gateway.fmu (built once per session, from the working tree; also in the cache)."""
    fmu = build_gateway(tmp_path_factory.mktemp("gateway") / "mavlink_gateway.fmu")
    return _cached_copy(fmu, fmu_cache, gateway_spec())


@pytest.fixture(scope="session", autouse=True)
def _fmu_logging():
    """Capture FMU messages (fmuhost.MESSAGES) during the session; give fmpy its printer back after."""
    fmuhost.capture_logs()
    yield
    fmuhost.restore_default_logger()


@pytest.fixture(scope="session")
def quad_dir(quad_fmu):
    """quad.fmu extracted once; instances share it."""
    with fmuhost.extracted(quad_fmu) as path:
        yield path


@pytest.fixture
def quad(quad_fmu, quad_dir):
    """A fresh instance of quad.fmu, freed after the test."""
    with fmuhost.instance(quad_fmu, quad_dir, "quad") as q:
        yield q


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    """A freshly built quad_native.fmu (once per session, from the working tree); skipped without a C compiler."""
    try:
        compiler()
    except NativeBuildError as error:
        pytest.skip(str(error))
    return build_native(tmp_path_factory.mktemp("native") / "quad_native.fmu")


@pytest.fixture(scope="session")
def native_dir(native_fmu):
    """quad_native.fmu extracted once; instances share it."""
    with fmuhost.extracted(native_fmu) as path:
        yield path


@pytest.fixture
def native(native_fmu, native_dir):
    """A fresh instance of quad_native.fmu, freed after the test."""
    with fmuhost.instance(native_fmu, native_dir, "quad_native") as q:
        yield q


@pytest.fixture(params=fmuhost.BOTH_FMUS)
def any_fmu(request) -> Path:
    """quad.fmu, then quad_native.fmu (slow: built once per session)."""
    return request.getfixturevalue("quad_fmu" if request.param == "quad" else "native_fmu")


@pytest.fixture
def any_quad(request, any_fmu):
    """A fresh instance of quad.fmu, then of quad_native.fmu: the same test on both FMUs."""
    folder = request.getfixturevalue("quad_dir" if any_fmu.name == "quad.fmu" else "native_dir")
    with fmuhost.instance(any_fmu, folder, any_fmu.stem) as q:
        yield q


def pytest_collection_modifyitems(items):
    """The longest first, so that with two workers (pytest -n 2, as .ci/run does) they start at
    once instead of forming the tail: the every-platform builds (one fixture, minutes of zig on a
    fresh machine), then the real-autopilot flights (20-60 s each), then the other slow tests, then
    the rest. The every-platform tests are one xdist group, so one worker builds their fixture;
    every other test is handed to whichever worker is free (pyproject.toml: --dist loadgroup)."""
    platforms = [item for item in items if "all_platforms" in getattr(item, "fixturenames", ())]
    for item in platforms:
        item.add_marker(pytest.mark.xdist_group("all_platforms"))
    items.sort(key=lambda item: 0 if item in platforms else 1 if item.get_closest_marker("sitl")
               else 2 if item.get_closest_marker("slow") else 3)


def pytest_terminal_summary(terminalreporter):
    """One line when the real-autopilot flights were skipped, saying how to run them."""
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if "sitl" in getattr(r, "keywords", {})]
    if skipped:
        terminalreporter.write_line(
            f"{len(skipped)} real-autopilot (SITL) tests skipped: point QUADFMU_SITL at a folder with px4/ (bin/px4, "
            "etc/) and ardupilot/ (arducopter, params/), with unshare and root (see the README)")
