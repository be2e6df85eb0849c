"""The station's memory stays flat under repetition: TCP clients that come and go leave nothing behind."""

from __future__ import annotations

import gc
import time
import tracemalloc

from mavbridge.autopilot.core import Autopilot, AutopilotConfig
from mavbridge.autopilot.station import Station
from mavbridge.wire.dialect import mavlink as M
from mavbridge.wire.link import parse_endpoint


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
