"""pymavlink as a ground station against `mavbridge` in a subprocess, over real UDP sockets."""

from __future__ import annotations

import math
import time

import pytest
from mavbridge_gcs import N_PARAMS, M, Timeout, free_port

from mavbridge.autopilot import modes
from quadfmu.core.frames import quaternion_from_euler

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

NAN = math.nan


@pytest.fixture
def vehicle(start_bridge, ground_station):
    """(bridge process, connected ground station) at speed 4."""

    def make(speed=4.0, *extra):
        port = free_port()
        gcs = ground_station(port)
        proc = start_bridge(port, *extra, speed=speed)
        try:
            gcs.connect(timeout=20)
        except Timeout:
            raise AssertionError("bridge did not start:\n" + proc.output()) from None
        return proc, gcs

    return make


def sim_time(gcs) -> float:
    m = gcs.latest("ATTITUDE")
    return m.time_boot_ms / 1000.0


def test_heartbeat_identity_and_landed_start(vehicle):
    _, gcs = vehicle()
    hb = gcs.wait("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == modes.POSITION.custom_mode and hb.system_status == M.MAV_STATE_STANDBY
    assert hb.mavlink_version == 3 and hb.get_msgbuf()[0] == 0xFD  # MAVLink 2
    assert gcs.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
    lp = gcs.wait("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == (0.0, 0.0, 0.0)
    servo = gcs.wait("SERVO_OUTPUT_RAW")
    assert (servo.servo1_raw, servo.servo4_raw) == (1000, 1000)  # rotors stopped
    ack = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    ver = gcs.wait("AUTOPILOT_VERSION", since=0.0)
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 and ver.uid != 0
    cm = gcs.wait("CURRENT_MODE", timeout=3)
    assert cm.custom_mode == modes.POSITION.custom_mode and cm.standard_mode == M.MAV_STANDARD_MODE_POSITION_HOLD


def test_parameter_list_once_and_param_set_changes_the_running_fmu(vehicle):
    _, gcs = vehicle()
    gcs.mav.param_request_list_send(1, 1)
    deadline = time.monotonic() + 5
    while sum(m.get_type() == "PARAM_VALUE" for _, m in gcs.log) < N_PARAMS and time.monotonic() < deadline:
        gcs.spin(0.05)
    gcs.spin(0.5)  # and nothing more comes
    values = [m for _, m in gcs.log if m.get_type() == "PARAM_VALUE"]
    assert len(values) == N_PARAMS  # each parameter exactly once
    assert sorted(v.param_index for v in values) == list(range(N_PARAMS))
    assert {v.param_count for v in values} == {N_PARAMS}
    by_name = {v.param_id: v for v in values}
    assert len(by_name) == N_PARAMS and by_name["QUAD_KP"].param_value == 8.0
    # the rotor speeds on the ground (armed, pressed down) follow the mass: the FMU takes the change
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
                       20000).result == M.MAV_RESULT_ACCEPTED
    assert gcs.arm().result == M.MAV_RESULT_ACCEPTED
    gcs.spin(0.3)
    before = gcs.wait("ACTUATOR_OUTPUT_STATUS").actuator[0]
    since = time.monotonic()
    gcs.mav.param_set_send(1, 1, b"QUAD_M", 0.6, M.MAV_PARAM_TYPE_REAL32)
    pv = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "QUAD_M", since=since)
    assert pv.param_value == pytest.approx(0.6) and pv.param_index == by_name["QUAD_M"].param_index
    gcs.spin(0.3)
    after = gcs.wait("ACTUATOR_OUTPUT_STATUS").actuator[0]
    assert after / before == pytest.approx(math.sqrt(0.6 / 0.468), rel=2e-3)
    # a rejected value answers with the old one and leaves the FMU as it was
    since = time.monotonic()
    gcs.mav.param_set_send(1, 1, b"QUAD_M", -1.0, M.MAV_PARAM_TYPE_REAL32)
    pv = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "QUAD_M", since=since)
    assert pv.param_value == pytest.approx(0.6)
    gcs.spin(0.2)
    assert gcs.wait("ACTUATOR_OUTPUT_STATUS").actuator[0] == pytest.approx(after, rel=1e-6)
    since = time.monotonic()
    gcs.mav.param_request_read_send(1, 1, b"QUAD_M", -1)
    assert gcs.wait("PARAM_VALUE", since=since).param_value == pytest.approx(0.6)


def test_telemetry_rates_at_real_time(vehicle):
    _, gcs = vehicle(1.0)
    gcs.spin(0.5)
    window = 4.0
    msgs = gcs.collect(window)
    count = {}
    for _, m in msgs:
        count[m.get_type()] = count.get(m.get_type(), 0) + 1
    for name in ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT"):
        assert count[name] / window == pytest.approx(50.0, rel=0.10), name
    assert 3 <= count["HEARTBEAT"] <= 5
    stamps = [m.time_boot_ms for _, m in msgs if m.get_type() == "ATTITUDE"]
    steps = {b - a for a, b in zip(stamps, stamps[1:])}
    assert steps == {20}  # every 20 ms of simulation time
    # SET_MESSAGE_INTERVAL changes a rate; 0 brings the default back
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 100000).result == 0
    n = sum(m.get_type() == "ATTITUDE" for _, m in gcs.collect(2.0))
    assert n / 2.0 == pytest.approx(10.0, rel=0.15)
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0).result == 0
    n = sum(m.get_type() == "ATTITUDE" for _, m in gcs.collect(1.0))
    assert n == pytest.approx(50, rel=0.15)


def test_commands_one_ack_each_retries_once_missions_and_other_systems(vehicle):
    _, gcs = vehicle()
    gcs.spin(0.2)
    since = time.monotonic()
    sent = [(M.MAV_CMD_DO_SET_SERVO, [1, 1500], M.MAV_RESULT_UNSUPPORTED),
            (M.MAV_CMD_COMPONENT_ARM_DISARM, [3], M.MAV_RESULT_DENIED),
            (M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, 5], M.MAV_RESULT_DENIED),  # disarmed
            (M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_HOME_POSITION], M.MAV_RESULT_ACCEPTED),
            (M.MAV_CMD_GET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_ATTITUDE], M.MAV_RESULT_ACCEPTED)]
    for command, params, _ in sent:
        gcs.mav.command_long_send(1, 1, command, 0, *(params + [0] * (7 - len(params))))
    gcs.spin(1.0)
    acks = [m for t, m in gcs.log if t >= since and m.get_type() == "COMMAND_ACK"]
    assert [(a.command, a.result) for a in acks] == [(c, r) for c, _, r in sent]
    assert gcs.wait("MESSAGE_INTERVAL", since=since).interval_us == 20000
    # a retry (higher confirmation) is answered again but acted on once
    since = time.monotonic()
    for confirmation in (0, 1, 2):
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, confirmation,
                                  M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    gcs.spin(1.0)
    recent = [m.get_type() for t, m in gcs.log if t >= since]
    assert recent.count("COMMAND_ACK") == 3 and recent.count("AUTOPILOT_VERSION") == 1
    # COMMAND_INT
    since = time.monotonic()
    gcs.mav.command_int_send(1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                             0, 0, 0, 0, 0, 0)
    assert gcs.wait("COMMAND_ACK", since=since).result == M.MAV_RESULT_ACCEPTED
    # addressed to another system: ignored, not answered
    since = time.monotonic()
    gcs.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    gcs.spin(1.0)
    assert not [m for t, m in gcs.log if t >= since and m.get_type() == "COMMAND_ACK"]
    assert not gcs.latest("HEARTBEAT").base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    # the empty mission
    since = time.monotonic()
    gcs.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
    assert gcs.wait("MISSION_COUNT", since=since).count == 0
    since = time.monotonic()
    gcs.mav.mission_count_send(1, 1, 0, M.MAV_MISSION_TYPE_MISSION)
    assert gcs.wait("MISSION_ACK", since=since).type == M.MAV_MISSION_ACCEPTED


def test_flight_arm_takeoff_roll_right_and_land(vehicle):
    proc, gcs = vehicle(4.0)
    ack = gcs.arm()
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=2)
    assert gcs.takeoff(5.0).result == M.MAV_RESULT_ACCEPTED
    gcs.wait_position(lambda m: abs(m.z + 5.0) < 0.3, timeout=15)
    hold = [m for _, m in gcs.collect(0.5) if m.get_type() == "LOCAL_POSITION_NED"]  # 2 s simulated
    assert len(hold) > 50 and all(abs(m.z + 5.0) < 0.3 for m in hold)
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == modes.POSITION.custom_mode, timeout=3)

    # A loaded machine may starve this client for a tenth of a second (0.4 s simulated at speed 4):
    # the offboard loss time is raised so the attitude phase measures the controller, not the scheduler.
    since = time.monotonic()
    gcs.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 2.0, M.MAV_PARAM_TYPE_REAL32)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T", since=since).param_value == 2.0

    # OFFBOARD attitude: +10 deg roll (FRD), heading north, weight held (ignore throttle)
    q = list(quaternion_from_euler(math.radians(10), 0.0, 0.0))

    def setpoint():
        gcs.mav.set_attitude_target_send(0, 1, 1, 0b111 | M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, q, 0, 0, 0, 0)

    setpoint()
    gcs.spin(0.05)
    ack = gcs.set_mode(modes.OFFBOARD.custom_mode)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    t0 = sim_time(gcs)
    v0 = gcs.latest("LOCAL_POSITION_NED")
    start = time.monotonic()
    while sim_time(gcs) < t0 + 4.2 and time.monotonic() - start < 20:
        setpoint()
        gcs.spin(0.025)
    assert sim_time(gcs) >= t0 + 4.2, "the bridge fell behind"
    offboard = [m.custom_mode for t, m in gcs.log if t >= start and m.get_type() == "HEARTBEAT"]
    assert set(offboard) == {modes.OFFBOARD.custom_mode}, offboard
    att = [m for _, m in gcs.log if m.get_type() == "ATTITUDE" and t0 + 3.0 <= m.time_boot_ms / 1000 <= t0 + 4.0]
    assert len(att) > 40
    rolls = [math.degrees(m.roll) for m in att]
    assert all(abs(r - 10.0) <= 1.0 for r in rolls), (min(rolls), max(rolls))
    v1 = gcs.latest("LOCAL_POSITION_NED")
    assert v1.vy - v0.vy > 3.0 and abs(v1.vx) < 0.1  # right of north is east: NED y
    assert abs(v1.z + 5.0) < 0.5

    # setpoints stop: back to POSITION hold; then LAND, landed and disarmed
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == modes.POSITION.custom_mode, timeout=2)
    assert gcs.land().result == M.MAV_RESULT_ACCEPTED
    gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_LANDING, timeout=2)
    gcs.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=15)
    assert gcs.wait("EXTENDED_SYS_STATE").landed_state == M.MAV_LANDED_STATE_ON_GROUND
    assert gcs.wait("LOCAL_POSITION_NED").z == 0.0
    assert proc.proc.poll() is None
