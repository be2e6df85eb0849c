"""SIGTERM in flight: a clean exit and a complete tlog; the `mavbridge` command's errors."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mavbridge_gcs import M, free_port
from pymavlink.dialects.v20 import development as dialect

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`


def tlog_records(path: Path) -> list[bytes]:
    """Split a tlog into its packets, insisting that the last record is complete."""
    data = path.read_bytes()
    pos, packets = 0, []
    while pos < len(data):
        assert len(data) - pos >= 8 + 8, f"partial record at byte {pos}"
        start = pos + 8
        magic, length = data[start], data[start + 1]
        assert magic in (0xFD, 0xFE), f"no packet at byte {start}"
        n = (10 + length + 2 + (13 if data[start + 2] & 1 else 0)) if magic == 0xFD else 6 + length + 2
        assert start + n <= len(data), "the last packet is cut short"
        packets.append(data[start:start + n])
        pos = start + n
    assert pos == len(data)
    return packets


def test_sigterm_during_flight_leaves_a_complete_parseable_tlog(start_bridge, ground_station, tmp_path, monkeypatch):
    tlog = tmp_path / "flight.tlog"
    port = free_port()
    gcs = ground_station(port)
    proc = start_bridge(port, "--tlog", str(tlog), speed=4.0)
    gcs.connect(timeout=20)
    assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
    assert gcs.takeoff(5.0).result == M.MAV_RESULT_ACCEPTED
    gcs.wait_position(lambda m: m.z < -2.0, timeout=10)  # climbing
    assert proc.terminate() == 0, proc.output()
    assert "stopped at" in proc.output()
    packets = tlog_records(tlog)
    parser = dialect.MAVLink(None)
    msgs = [parser.decode(bytearray(p)) for p in packets]  # raises on any bad packet
    types = [m.get_type() for m in msgs]
    assert msgs[-1].get_type() == "STATUSTEXT" and msgs[-1].text == "mavbridge shutting down"
    assert "COMMAND_LONG" in types and "COMMAND_ACK" in types and types.count("HEARTBEAT") >= 2
    # and pymavlink's own tlog reader gets through it to the last message
    monkeypatch.setenv("MAVLINK20", "1")
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog), dialect="development")
    count, last = 0, None
    while (m := log.recv_msg()) is not None:
        if m.get_type() != "BAD_DATA":
            count, last = count + 1, m
    assert count == len(packets) and last.get_type() == "STATUSTEXT"
    climbing = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert climbing[-1].z < -2.0


def test_the_command_names_bad_values_and_exits_2(tmp_path):
    exe = Path(sys.executable).parent / "mavbridge"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "mavbridge"]
    env = dict(os.environ)
    for args, named in ((["--speed", "fast"], "fast"), (["--home", "47.3,8.5"], "47.3,8.5"),
                        (["--out", "udpout:localhost"], "udpout:localhost")):
        t0 = time.monotonic()
        r = subprocess.run(cmd + args, capture_output=True, text=True, timeout=30, env=env, cwd=tmp_path)
        assert r.returncode == 2 and named in r.stderr, r.stderr
        assert time.monotonic() - t0 < 30
