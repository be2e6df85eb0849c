"""Memory stays flat under repetition.

pythonfmu 0.7.0 re-executes an FMU's entry-point script at every fmi2Instantiate and keeps what
it defines; 2,000 instantiate/free cycles of quad.fmu grew the process by about 53 MB. The
builder's entry point now defines nothing (build.entry_point_script). The limit asserted is the
issue's: under 5 MB for 2,000 cycles, measured in a fresh process.
"""

from __future__ import annotations

import gc
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from mavbridge.autopilot.core import Autopilot, AutopilotConfig
from mavbridge.autopilot.station import Station
from mavbridge.wire.dialect import mavlink as M
from mavbridge.wire.link import parse_endpoint

CYCLES = 2000
LIMIT_MB = 5.0
PROBE = Path(__file__).with_name("instance_cycles.py")


def growth_mb(fmu: Path, cycles: int) -> float:
    done = subprocess.run([sys.executable, str(PROBE), str(fmu), str(cycles)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return float(done.stdout.split()[-1])


@pytest.mark.slow
def test_quad_fmu_instances_do_not_leak(quad_fmu):
    grown = growth_mb(quad_fmu, CYCLES)
    print(f"quad.fmu: {CYCLES} instantiate/free cycles grew RSS by {grown:.2f} MB")
    assert grown < LIMIT_MB


@pytest.mark.slow
def test_gateway_fmu_instances_do_not_leak(gateway_fmu):
    grown = growth_mb(gateway_fmu, CYCLES)
    print(f"mavlink_gateway.fmu: {CYCLES} instantiate/free cycles grew RSS by {grown:.2f} MB")
    assert grown < LIMIT_MB


def test_entry_point_defines_no_class(quad_fmu):
    """What pythonfmu re-executes at each instantiation only imports the slave class."""
    import zipfile

    with zipfile.ZipFile(quad_fmu) as z:
        module = z.read("resources/slavemodule.txt").decode().strip()
        script = z.read(f"resources/{module}.py").decode()
    assert "\nclass " not in script and "import QuadSlave" in script


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_tcp_reconnects_do_not_grow_the_station():
    """500 TCP clients connect, send a HEARTBEAT and leave: the station keeps no parser per client."""
    import socket

    from mavbridge.contract import FmuParameter

    port = _free_port()
    autopilot = Autopilot(AutopilotConfig(sysid=1), [FmuParameter("m", "Real", True, 0.468)], None)
    station = Station(autopilot, [(parse_endpoint(f"tcpin:127.0.0.1:{port}"), None)])
    link = station.links[0]
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    heartbeat = bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))

    def reconnect() -> None:
        client = socket.create_connection(("127.0.0.1", port), timeout=5)
        client.sendall(heartbeat)
        deadline = time.monotonic() + 5
        before = station.rx_counters().messages
        while station.rx_counters().messages == before and time.monotonic() < deadline:
            station.receive(link, 0.0, time.monotonic())
        client.close()
        deadline = time.monotonic() + 5
        while link.peers and time.monotonic() < deadline:
            station.receive(link, 0.0, time.monotonic())

    try:
        for _ in range(20):
            reconnect()
        gc.collect()
        tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
        for _ in range(500):
            reconnect()
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - before
        tracemalloc.stop()
        assert station.rx_counters().messages == 520  # every client was heard, none forgotten
        assert len(station._decoders) <= 1
        assert grown < 20_000, f"the station grew by {grown} bytes over 500 reconnects"
    finally:
        station.close()
