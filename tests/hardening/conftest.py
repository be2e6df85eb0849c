"""Fixtures for the hardening tests: a quad.fmu instance, a bridge in a thread."""

from __future__ import annotations

import contextlib
import threading

import fmuhost
import pytest
from mavbridge_gcs import GroundStation, free_port

from mavbridge.bridge import Bridge, BridgeOptions


@pytest.fixture
def quad(quad_fmu):
    """A fresh instance of quad.fmu (its own extraction), freed after the test."""
    instance = fmuhost.Quad(quad_fmu, name="hardened")
    yield instance
    instance.free()


@contextlib.contextmanager
def bridge_in_thread(options: BridgeOptions):
    """A Bridge running its loop in a daemon thread of this process; stopped and closed after."""
    bridge = Bridge(options)
    errors: list[BaseException] = []

    def loop() -> None:
        try:
            bridge.run(install_signals=False)
        except BaseException as error:  # noqa: BLE001 - re-raised below
            errors.append(error)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        if not bridge.running.wait(10):
            raise RuntimeError("bridge did not start")
        yield bridge
    finally:
        bridge.stop()
        thread.join(10)
    if errors:
        raise errors[0]


@pytest.fixture
def flying(quad_fmu):
    """flying(**options) -> (bridge, ground station) as a context manager: a bridge sending to a
    fresh GroundStation on a free port, both closed after."""

    @contextlib.contextmanager
    def make(**options):
        port = free_port()
        gcs = GroundStation(port)
        try:
            with bridge_in_thread(BridgeOptions(fmu=quad_fmu, outs=[f"udpout:127.0.0.1:{port}"], **options)) as b:
                gcs.connect(timeout=20)
                yield b, gcs
        finally:
            gcs.close()

    return make
