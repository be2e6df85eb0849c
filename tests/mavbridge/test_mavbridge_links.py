"""Connection strings other than udpout: udpin (the ground station talks first) and tcpin / tcp."""

from __future__ import annotations

import socket
import time

import pytest
from mavbridge_gcs import M, free_port

from mavbridge.wire.link import parse_endpoint


def test_connection_strings_parse_and_shift_per_instance():
    ep = parse_endpoint("udpout:127.0.0.1:14550")
    assert (ep.scheme, ep.host, ep.port) == ("udpout", "127.0.0.1", 14550)
    assert ep.shifted(2).port == 14552 and ep.shifted(2).text == "udpout:127.0.0.1:14552"
    assert parse_endpoint("udp::14551").scheme == "udpin" and parse_endpoint("udp::14551").host == "127.0.0.1"
    assert parse_endpoint("/dev/ttyUSB0,57600").scheme == "mavutil"
    for bad in ("udpout:127.0.0.1", "udpout:127.0.0.1:0", "tcp:127.0.0.1:x", "udpout::14550"):
        with pytest.raises(ValueError, match="connection"):
            parse_endpoint(bad)


def _messages(parser, data):
    return [m for m in parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


def test_udpin_link_answers_the_ground_station_that_talks_first(thread_bridge):
    port = free_port()
    tb = thread_bridge(port, outs=[f"udpin:127.0.0.1:{port}"])
    assert tb.bridge.vehicles[0].links[0].local == ("127.0.0.1", port)  # bound to loopback
    gcs = M.MAVLink(None, 255, 190)
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.2)
        s.bind(("127.0.0.1", 0))
        cmd = gcs.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        s.sendto(bytes(cmd.pack(gcs)), ("127.0.0.1", port))
        deadline = time.monotonic() + 5
        got = set()
        while time.monotonic() < deadline and not {"COMMAND_ACK", "HEARTBEAT"} <= got:
            try:
                data, _ = s.recvfrom(65535)
            except TimeoutError:
                continue
            got |= {m.get_type() for m in _messages(parser, data)}
        assert {"COMMAND_ACK", "HEARTBEAT"} <= got


def test_tcpin_link_streams_telemetry_and_takes_commands(thread_bridge):
    port = free_port()
    thread_bridge(port, outs=[f"tcpin:127.0.0.1:{port}"])
    gcs = M.MAVLink(None, 255, 190)
    parser = M.MAVLink(None)
    parser.robust_parsing = True
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.settimeout(0.2)
        deadline = time.monotonic() + 5
        got: list = []
        sent = False
        while time.monotonic() < deadline:
            try:
                data = s.recv(65536)
            except TimeoutError:
                continue
            got += _messages(parser, data)
            if not sent and any(m.get_type() == "HEARTBEAT" for m in got):
                cmd = gcs.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                s.sendall(bytes(cmd.pack(gcs)))
                sent = True
            if any(m.get_type() == "COMMAND_ACK" for m in got):
                break
        acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
        assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED
        assert sum(m.get_type() == "ATTITUDE" for m in got) > 5
