"""--instances 2: two vehicles, system ids 1 and 2, each on its own port, each deaf to the other's commands."""

from __future__ import annotations

import time

import pytest
from mavbridge_gcs import M, free_port_pair

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`


def test_two_instances_are_separate_vehicles(start_bridge, ground_station):
    port = free_port_pair()
    g1, g2 = ground_station(port), ground_station(port + 1)
    proc = start_bridge(port, "--instances", "2", speed=2.0)
    try:
        h1, h2 = g1.connect(timeout=20), g2.connect(timeout=20)
    except AssertionError:
        raise AssertionError(proc.output()) from None
    assert h1.get_srcSystem() == 1 and h2.get_srcSystem() == 2
    g1.spin(0.3)
    g2.spin(0.1)
    assert {m.get_srcSystem() for _, m in g1.log} == {1} and {m.get_srcSystem() for _, m in g2.log} == {2}
    uids = []
    for g, sysid in ((g1, 1), (g2, 2)):
        assert g.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, target=sysid).result == 0
        uids.append(g.wait("AUTOPILOT_VERSION", since=0.0).uid)
    assert uids[0] != uids[1] and 0 not in uids
    # a command for system 2 reaching system 1 is ignored: no answer, no arming
    since = time.monotonic()
    g1.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    g1.spin(1.5)
    assert not [m for t, m in g1.log if t >= since and m.get_type() == "COMMAND_ACK"]
    assert not g1.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    g2.spin(0.1)
    assert not g2.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # system 2 on its own link does arm; system 1 stays disarmed
    assert g2.arm(target=2).result == M.MAV_RESULT_ACCEPTED
    g2.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=3)
    g1.spin(0.6)
    assert not g1.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
