"""mavlink_gateway.fmu in an fmpy master loop written here: flight, rollback, bad input, budget."""

from __future__ import annotations

import math
import socket

import pytest
from fmpy.fmi1 import FMICallException
from gateway_loop import STEP, Lockstep, fly_takeoff_hold_land
from mavbridge_gcs import free_port as free_udp_port
from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot.station import RECEIVE_BUDGET

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

FLIGHTS: dict = {}  # final positions, compared with libcosim's flight in test_gateway_libcosim.py


@pytest.fixture
def loop(quad_fmu, gateway_fmu):
    lock = Lockstep(quad_fmu, gateway_fmu, free_udp_port())
    yield lock
    lock.close()


def test_lockstep_flight_arm_takeoff_hold_land(loop):
    result = fly_takeoff_hold_land(loop)
    FLIGHTS["fmpy"] = result
    assert abs(result["z"]) < 0.05 and math.hypot(result["x"], result["y"]) < 0.5, result
    assert loop.gateway.get("armed") == [False]


def test_rollback_neither_resends_nor_loses_acknowledged_commands(loop):
    assert loop.run_until(lambda: loop.gcs.peer is not None, 2.0)
    loop.run(0.5)
    quad_state = loop.quad.slave.getFMUstate()
    gateway_state = loop.gateway.slave.getFMUstate()
    blob = loop.gateway.slave.serializeFMUstate(gateway_state)
    t_snapshot, n_snapshot = loop.quad.t, loop.quad.n
    assert loop.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    loop.run(0.5)
    acks_before = len(loop.acks(M.MAV_CMD_COMPONENT_ARM_DISARM))
    assert acks_before == 1
    for restore in (gateway_state, loop.gateway.slave.deSerializeFMUstate(blob)):
        loop.quad.slave.setFMUstate(quad_state)
        loop.gateway.slave.setFMUstate(restore)
        for host in (loop.quad, loop.gateway):
            host.t, host.n = t_snapshot, n_snapshot
        loop.run(1.0)
        assert loop.gateway.get("armed") == [True], "the acknowledged ARM was lost by the rollback"
        assert loop.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert len(loop.acks(M.MAV_CMD_COMPONENT_ARM_DISARM)) == acks_before, "an ACK was sent again"
    loop.quad.slave.freeFMUstate(quad_state)
    loop.gateway.slave.freeFMUstate(gateway_state)


def _closed_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BAD_SETUPS = {
    "port out of range": ({"links": "udpout:127.0.0.1:99999"}, "out of range"),
    "no port": ({"links": "udpout:127.0.0.1"}, "expected udpout:HOST:PORT"),
    "not a network link": ({"links": "/dev/ttyUSB9"}, "udpin/udpout/udpbcast/tcp/tcpin only"),
    "no link at all": ({"links": " , "}, "no connection string"),
    "tcp server refuses": ({"links": "tcp:127.0.0.1:{closed}"}, "cannot reach"),
    "key not hex": ({"signing_key": "zz" * 32}, "not hexadecimal"),
    "key too short": ({"signing_key": "00" * 16}, "needs 32"),
    "sysid 0": ({"sysid": 0}, "out of range 1..255"),
}


@pytest.mark.parametrize("case", sorted(BAD_SETUPS))
def test_bad_setup_is_an_error_with_its_reason_and_the_instance_recovers(gateway_fmu, case):
    import fmuhost

    values, reason = BAD_SETUPS[case]
    values = {k: v.format(closed=_closed_tcp_port()) if isinstance(v, str) else v for k, v in values.items()}
    host = fmuhost.Quad(gateway_fmu, name=f"bad_{case.replace(' ', '_')}")
    try:
        host.start(**{"links": f"udpout:127.0.0.1:{free_udp_port()}", **values})
        logged = [m.text for m in host.messages() if m.status == fmuhost.FMI_ERROR]
        assert any(reason in text for text in logged), logged
        with pytest.raises(FMICallException) as failed:
            host.step(STEP)
        assert failed.value.status == fmuhost.FMI_DISCARD
        host.reset()
        host.start(links=f"udpout:127.0.0.1:{free_udp_port()}")
        host.step(STEP)  # a good setup steps normally after the reset
    finally:
        host.free()


def test_garbage_is_dropped_and_socket_work_is_bounded(quad_fmu, gateway_fmu):
    loop = Lockstep(quad_fmu, gateway_fmu, free_udp_port(), name="budget", io_budget=0.0)
    try:
        assert loop.run_until(lambda: loop.gcs.peer is not None, 2.0)
        for i in range(300):
            loop.gcs.send_raw(bytes([0xFD, i % 256, 0, 0]) + bytes(range(i % 40)))
        loop.run(0.5)
        assert loop.gateway.get("messages_rejected")[0] >= 300
        received = loop.gateway.get("messages_received")[0]
        for _ in range(1000):
            loop.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        loop.gateway.set(**dict(zip(("x",), loop.quad.get("x"))))
        loop.gateway.step(STEP)
        first = loop.gateway.get("messages_received")[0] - received
        # io_budget 0: one pass of at most RECEIVE_BUDGET datagrams per link, the rest waits
        assert 0 < first <= RECEIVE_BUDGET, first
        loop.run(1.0)
        assert loop.gateway.get("messages_received")[0] - received >= 1000
        assert loop.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    finally:
        loop.close()
