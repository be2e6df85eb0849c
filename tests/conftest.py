"""Shared fixtures: one quad.fmu built per test session, free UDP ports on 127.0.0.1."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from quadfmu.fmu.build import build_quad


@pytest.fixture(scope="session")
def quad_fmu(tmp_path_factory) -> Path:
    """A freshly built quad.fmu (built once per session, from the working tree)."""
    return build_quad(tmp_path_factory.mktemp("fmu") / "quad.fmu")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def udp_port() -> int:
    return free_udp_port()
