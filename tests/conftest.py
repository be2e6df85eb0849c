"""Shared fixtures: quad.fmu and mavlink_gateway.fmu built once per session; FMU logging."""

from __future__ import annotations

from pathlib import Path

import fmuhost
import pytest

from quadfmu.fmu.build import build_gateway, build_quad


@pytest.fixture(scope="session")
def quad_fmu(tmp_path_factory) -> Path:
    """A freshly built quad.fmu (built once per session, from the working tree)."""
    return build_quad(tmp_path_factory.mktemp("fmu") / "quad.fmu")


@pytest.fixture(scope="session")
def gateway_fmu(tmp_path_factory) -> Path:
    """A freshly built mavlink_gateway.fmu (built once per session, from the working tree)."""
    return build_gateway(tmp_path_factory.mktemp("gateway") / "mavlink_gateway.fmu")


@pytest.fixture(scope="session", autouse=True)
def _fmu_logging():
    """Capture FMU messages (fmuhost.MESSAGES) during the session; give fmpy its printer back after."""
    fmuhost.capture_logs()
    yield
    fmuhost.restore_default_logger()
