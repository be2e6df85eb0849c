"""Shared fixtures: quad.fmu and mavlink_gateway.fmu built once per session, quad.fmu extracted once and
fresh instances of it, FMU logging."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import fmuhost
import pytest

from mavbridge.gateway.build import build_gateway, gateway_spec
from quadfmu.fmu.build import build_quad, build_tag, quad_spec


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


def pytest_collection_modifyitems(items):
    """The real-autopilot flights first: they are the longest tests (20-60 s each), so with two
    workers (pytest -n 2, as .ci/run does) they start at once instead of forming the tail."""
    items.sort(key=lambda item: item.get_closest_marker("sitl") is None)


def pytest_terminal_summary(terminalreporter):
    """One line when the real-autopilot flights were skipped, saying how to run them."""
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if "sitl" in getattr(r, "keywords", {})]
    if skipped:
        terminalreporter.write_line(
            f"{len(skipped)} real-autopilot (SITL) tests skipped: point QUADFMU_SITL at a folder with px4/ (bin/px4, "
            "etc/) and ardupilot/ (arducopter, params/), with unshare and root (see the README)")
