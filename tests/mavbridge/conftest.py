"""Fixtures for the bridge tests: bridges in subprocesses or threads, ground stations, free ports."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavbridge_gcs import GroundStation, free_port

from mavbridge.bridge import Bridge, BridgeOptions

REPO = Path(__file__).resolve().parents[2]


class BridgeProcess:
    """`python -m mavbridge ...` in a subprocess; stderr captured to a file."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.log_path = log
        self._log = open(log, "w")  # noqa: SIM115 - closed in stop()
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "mavbridge", *args], stdout=self._log,
                                     stderr=subprocess.STDOUT, env=env, cwd=str(REPO))

    def terminate(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait(timeout=5)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        self._log.close()

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text()


@pytest.fixture
def start_bridge(quad_fmu, tmp_path):
    """start_bridge(port, *extra_args, speed=4) -> BridgeProcess sending to udpout:127.0.0.1:port."""
    procs: list[BridgeProcess] = []

    def start(port: int, *extra: str, speed: float = 4.0) -> BridgeProcess:
        args = ["--fmu", str(quad_fmu), "--out", f"udpout:127.0.0.1:{port}", "--speed", str(speed), *extra]
        p = BridgeProcess(args, tmp_path / f"bridge{len(procs)}.log")
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()


@pytest.fixture
def ground_station():
    """ground_station(port, **kw) -> GroundStation listening on 127.0.0.1:port (closed afterwards)."""
    made: list[GroundStation] = []

    def make(port: int, **kw) -> GroundStation:
        g = GroundStation(port, **kw)
        made.append(g)
        return g

    yield make
    for g in made:
        g.close()


class ThreadBridge:
    def __init__(self, options: BridgeOptions) -> None:
        self.bridge = Bridge(options)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        if not self.bridge.running.wait(10):
            raise RuntimeError("bridge did not start")

    def _run(self) -> None:
        try:
            self.bridge.run(install_signals=False)
        except BaseException as error:  # noqa: BLE001 - reported by stop()
            self.error = error

    def stop(self) -> None:
        self.bridge.stop()
        self.thread.join(10)
        if self.error is not None:
            raise self.error


@pytest.fixture
def thread_bridge(quad_fmu):
    """thread_bridge(port, speed=..., **options) -> ThreadBridge: the bridge in this process."""
    made: list[ThreadBridge] = []

    def make(port: int, speed: float = 2.0, outs: list[str] | None = None, **kw) -> ThreadBridge:
        options = BridgeOptions(fmu=quad_fmu, outs=outs or [f"udpout:127.0.0.1:{port}"], speed=speed, **kw)
        tb = ThreadBridge(options)
        made.append(tb)
        return tb

    yield make
    for tb in made:
        tb.stop()


def wait_until(pred, timeout: float, poll: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(poll)
    raise AssertionError(f"condition not met within {timeout} s")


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
