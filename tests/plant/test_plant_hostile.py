"""Other programs on the machine do not block or fool the plant (real sockets, scripted peers).

PX4's port: a client holding it with half a MAVLink frame, and hundreds more connections, do not
keep a PX4 out; whoever never speaks MAVLink is closed after the probation. ArduPilot's port:
one forged servo packet from another address is not answered and does not restart the flight; a
real restart (a new SITL, from a new port, while the old one is silent) is followed.
"""

from __future__ import annotations

import json
import socket
import struct
import time

import pytest
import test_plant_protocols
from test_plant_protocols import FakePx4

from mavbridge.plant.ardupilot import RESTART_SILENCE
from mavbridge.plant.px4 import PROBATION
from mavbridge.wire.codec import Encoder
from mavbridge.wire.dialect import mavlink as M

running = test_plant_protocols.running  # the same fixture: a plant in a thread on a free port


def _wait(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def _closed_by_peer(sock: socket.socket, timeout: float) -> bool:
    sock.settimeout(timeout)
    try:
        return sock.recv(100) == b""
    except ConnectionResetError:  # closed with our bytes unread
        return True


def _half_a_heartbeat() -> bytes:
    frame = Encoder(1, 1).encode(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
    return frame[:len(frame) // 2]


@pytest.mark.slow  # waits out the probation
def test_px4_is_served_while_a_half_frame_and_200_silent_connections_hold_the_port(running):
    p = running(autopilot="px4", speed=0)
    port = p.vehicle.port()
    holder = socket.create_connection(("127.0.0.1", port), timeout=5)
    holder.sendall(_half_a_heartbeat())
    crowd = [socket.create_connection(("127.0.0.1", port), timeout=5) for _ in range(200)]
    try:
        time.sleep(0.3)
        started = time.monotonic()
        px4 = FakePx4(port)
        first = px4.sensor()  # served at once: the first connection that speaks as PX4
        assert time.monotonic() - started < PROBATION
        px4.answer(first)
        for _ in range(10):
            m = px4.sensor()
            px4.answer(m)
        assert m.time_usec > first.time_usec
        # The ones that never spoke MAVLink are closed after the probation (or to make room).
        assert _closed_by_peer(holder, PROBATION + 5)
        _wait(lambda: p.vehicle.link.refused >= 201, PROBATION + 5, "silent connections closed")
        assert not p.vehicle.link.candidates
        # PX4's lockstep went on meanwhile.
        m = px4.sensor()
        px4.answer(m)
        assert px4.sensor().time_usec == m.time_usec + 4000
        px4.close()
    finally:
        holder.close()
        for c in crowd:
            c.close()
    stats = p.close()["vehicles"][0]
    assert stats["connections"] == 1 and stats["restarts"] == 0


def test_a_second_client_that_speaks_mavlink_does_not_take_over_a_served_px4(running):
    p = running(autopilot="px4", speed=0)
    port = p.vehicle.port()
    px4 = FakePx4(port)
    m = px4.sensor()
    px4.answer(m)
    intruder = FakePx4(port)  # a valid HEARTBEAT, while PX4 is served
    for _ in range(5):
        m = px4.sensor()
        px4.answer(m)
    intruder.sock.settimeout(0.5)
    with pytest.raises(TimeoutError):
        intruder.sock.recv(100)  # nothing is sent to it
    assert p.vehicle.link.connections == 1 and p.vehicle.restarts == 0
    px4.close()  # PX4 goes away: the one waiting, which spoke as PX4, is served (a new flight)
    assert intruder.sensor().time_usec == 0
    intruder.close()
    stats = p.close()["vehicles"][0]
    assert stats["connections"] == 2 and stats["restarts"] == 1


def _servo(count: int, pwm=(1000,) * 4) -> bytes:
    return struct.pack("<HHI16H", 18458, 1200, count, *pwm, *([0] * 12))


def _exchange(sock: socket.socket, port: int, count: int) -> dict:
    sock.sendto(_servo(count), ("127.0.0.1", port))
    sock.settimeout(5)
    return json.loads(sock.recvfrom(65536)[0])


def test_one_forged_servo_packet_from_another_port_is_not_answered_and_restarts_nothing(running):
    p = running(autopilot="ardupilot", speed=0)
    port = p.vehicle.port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap, socket.socket(socket.AF_INET,
                                                                               socket.SOCK_DGRAM) as forger:
        for count in range(1, 101):
            frame = _exchange(ap, port, count)
        forger.sendto(_servo(1), ("127.0.0.1", port))  # a lower frame_count: would look like a restart
        forger.settimeout(0.3)
        with pytest.raises(TimeoutError):
            forger.recvfrom(65536)
        after = _exchange(ap, port, 101)
    assert after["timestamp"] == pytest.approx(101 / 1200) and after["timestamp"] > frame["timestamp"]
    v = p.vehicle
    assert (v.restarts, v.foreign, v.resends) == (0, 1, 0)


def test_a_restarted_arducopter_from_a_new_port_starts_a_new_flight_once_the_old_one_is_silent(running):
    p = running(autopilot="ardupilot", speed=0)
    port = p.vehicle.port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as old:
        for count in range(1, 201):
            _exchange(old, port, count)
    time.sleep(RESTART_SILENCE)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as new:
        # A SITL that waits for its first reply sends its first frame again (every ~1.1 s).
        new.sendto(_servo(1), ("127.0.0.1", port))
        new.settimeout(0.3)
        with pytest.raises(TimeoutError):
            new.recvfrom(65536)  # one frame from a new source is not enough
        first = _exchange(new, port, 1)
        assert first["timestamp"] == pytest.approx(1 / 1200)  # a new flight from t = 0
        assert _exchange(new, port, 2)["timestamp"] == pytest.approx(2 / 1200)
    v = p.vehicle
    assert v.restarts == 1 and v.foreign == 1
