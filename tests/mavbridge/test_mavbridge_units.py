"""The bridge's pieces on their own, without sockets or FMU: frames, validation, codec, protocols."""

from __future__ import annotations

import logging
import math
import time

import pytest
from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot import modes, telemetry
from mavbridge.autopilot.core import ZERO_STATE, Autopilot, AutopilotConfig
from mavbridge.autopilot.param_service import mavlink_name
from mavbridge.autopilot.setpoints import (
    SetpointError,
    attitude_setpoint,
    position_setpoint,
    rotor_setpoint,
    sticks_from_manual_control,
    sticks_from_rc_override,
)
from mavbridge.clock import Pacer
from mavbridge.contract import FmuParameter, ParamResult
from mavbridge.wire.codec import Decoder, Encoder, signing_timestamp
from quadfmu.core.frames import euler_from_quaternion, quaternion_from_euler
from quadfmu.fmu.variables import QUAD_VARIABLES

DEG = math.pi / 180
KEY = bytes(range(32))
NAN = math.nan


# --- helpers ------------------------------------------------------------------------------------
def fmu_parameters():
    return [FmuParameter(v.name, v.type, v.variability == "tunable", float(v.start))
            for v in QUAD_VARIABLES if v.causality == "parameter"]


def gcs(sysid=255, compid=190, key=None):
    mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = signing_timestamp()
    return mav


def wire(msg, mav=None) -> bytes:
    mav = mav or gcs()
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def decoded(msg, mav=None):
    (m,) = Decoder().datagram(wire(msg, mav))
    return m


def state(**kw):
    s = dict(ZERO_STATE)
    s["psi"] = math.pi / 2  # facing north
    s["qw"], s["qx"], s["qy"], s["qz"] = quaternion_from_euler(0.0, 0.0, math.pi / 2)
    s.update(kw)
    return s


class Rig:
    """An Autopilot driven by hand: messages in, outgoing messages collected."""

    def __init__(self, **config):
        self.ap = Autopilot(AutopilotConfig(**config), fmu_parameters())
        self.t = 0.0
        self.out: list = []
        self.update(state())
        self.out.clear()

    def send(self, msg, mav=None, link=None):
        self.ap.handle(decoded(msg, mav), self.t, link)
        self.out += self.ap.take_outgoing()

    def update(self, s, dt=0.004, link=None):
        cmd = self.ap.update(s, self.t, link)
        self.t += dt
        self.out += self.ap.take_outgoing()
        return cmd

    def applied(self, results):
        self.ap.parameters_applied(results)
        self.out += self.ap.take_outgoing()

    def of(self, mtype):
        return [m for m in self.out if m.get_type() == mtype]

    def take(self, mtype):
        found = self.of(mtype)
        self.out = [m for m in self.out if m.get_type() != mtype]
        return found


def cmd_long(command, *params, target=1, component=1, confirmation=0):
    p = list(params) + [0.0] * (7 - len(params))
    return M.MAVLink_command_long_message(target, component, command, confirmation, *p)


# --- setpoints: frames and validation ----------------------------------------------------------
def q_ned(roll, pitch, yaw):
    return list(quaternion_from_euler(roll, pitch, yaw))


def att_target(q, thrust=0.5, mask=0b111):
    return M.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, 0, 0, 0, thrust)


def test_attitude_target_frd_ned_to_flu_enu():
    sp = attitude_setpoint(att_target(q_ned(10 * DEG, 0, 0)))
    assert sp.phi == pytest.approx(10 * DEG) and sp.theta == pytest.approx(0, abs=1e-12)
    assert sp.psi == pytest.approx(math.pi / 2)  # yaw 0 NED = north = psi 90 deg ENU
    sp = attitude_setpoint(att_target(q_ned(0, 5 * DEG, 30 * DEG)))  # nose up 5 deg, heading 30 deg
    assert sp.theta == pytest.approx(-5 * DEG) and sp.psi == pytest.approx(60 * DEG)
    assert sp.thrust == 0.5


def test_attitude_target_quaternion_normalised_or_refused_and_thrust_clamped():
    q = q_ned(10 * DEG, 0, 0)
    sp = attitude_setpoint(att_target([1.2 * v for v in q], thrust=1.7))
    assert sp.phi == pytest.approx(10 * DEG) and sp.thrust == 1.0
    assert attitude_setpoint(att_target(q, thrust=-0.3)).thrust == 0.0
    assert attitude_setpoint(att_target(q, thrust=NAN, mask=0b111 | 64)).thrust is None  # ignore throttle
    for bad in ([0.1, 0, 0, 0], [NAN, 0, 0, 0], [math.inf, 0, 0, 0], [0, 0, 0, 0]):
        with pytest.raises(SetpointError):
            attitude_setpoint(att_target(bad))
    with pytest.raises(SetpointError):
        attitude_setpoint(att_target(q, thrust=NAN))
    with pytest.raises(SetpointError):
        attitude_setpoint(att_target(q_ned(70 * DEG, 0, 0)))  # beyond 60 deg tilt
    with pytest.raises(SetpointError):
        attitude_setpoint(att_target(q, mask=128))  # attitude ignored (rates only)


def pos_target(x=NAN, y=NAN, z=NAN, vx=NAN, vy=NAN, vz=NAN, yaw=NAN, frame=M.MAV_FRAME_LOCAL_NED, mask=None):
    if mask is None:
        mask = 0b1001_1100_0000  # accelerations and yaw rate ignored
        for i, v in enumerate((x, y, z, vx, vy, vz)):
            if math.isnan(v):
                mask |= 1 << i
        if math.isnan(yaw):
            mask |= 1024
    return M.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, x, y, z, vx, vy, vz,
                                                           NAN, NAN, NAN, yaw, NAN)


def test_position_target_ned_to_enu_per_axis():
    sp = position_setpoint(pos_target(1.0, 2.0, -3.0, yaw=0.0), state())
    assert sp.position == pytest.approx((2.0, 1.0, 3.0))  # east, north, up
    assert sp.velocity == (None, None, None) and sp.psi == pytest.approx(math.pi / 2)
    sp = position_setpoint(pos_target(vx=1.0, vy=0.0, vz=-0.5), state())
    assert sp.position == (None, None, None) and sp.velocity == pytest.approx((0.0, 1.0, 0.5))
    # body offset while facing east: 1 m forward is 1 m east
    sp = position_setpoint(pos_target(1.0, 0.0, 0.0, frame=M.MAV_FRAME_BODY_OFFSET_NED),
                           state(psi=0.0, x=10.0, y=20.0, z=5.0))
    assert sp.position == pytest.approx((11.0, 20.0, 5.0))


def test_position_target_rejects_non_finite_and_out_of_range_but_not_ignored_nans():
    with pytest.raises(SetpointError):
        position_setpoint(pos_target(1.0, math.inf, -3.0, mask=0b1111_1111_1000), state())
    with pytest.raises(SetpointError):
        position_setpoint(pos_target(1e6, 0.0, -3.0), state())
    with pytest.raises(SetpointError):
        position_setpoint(pos_target(vx=50.0, vy=0.0, vz=0.0), state())
    with pytest.raises(SetpointError):
        position_setpoint(pos_target(1.0, 0.0, 0.0, frame=M.MAV_FRAME_GLOBAL), state())


def test_actuator_targets():
    def ctl(c, g=0):
        return M.MAVLink_set_actuator_control_target_message(0, g, 1, 1, c + [0.0] * (8 - len(c)))

    assert rotor_setpoint(ctl([0.5, 0.6, -0.2, 1.0]), 1000.0).omega == pytest.approx((500, 600, 0, 1000))
    for bad in (ctl([1.5, 0, 0, 0]), ctl([NAN, 0, 0, 0]), ctl([0.5] * 4, g=1)):
        with pytest.raises(SetpointError):
            rotor_setpoint(bad, 1000.0)


def test_sticks():
    s = sticks_from_manual_control(M.MAVLink_manual_control_message(1, 500, -250, 1000, 32767, 0), None)
    assert (s.pitch, s.roll, s.throttle, s.yaw) == (0.5, -0.25, 1.0, 0.0)
    with pytest.raises(SetpointError):
        sticks_from_manual_control(M.MAVLink_manual_control_message(1, 5000, 0, 0, 0, 0), None)
    rc = M.MAVLink_rc_channels_override_message(1, 1, 2000, 1500, 1000, 0, 0, 0, 0, 0)
    s = sticks_from_rc_override(rc, None)
    assert (s.roll, s.pitch, s.throttle, s.yaw) == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(SetpointError):
        sticks_from_rc_override(M.MAVLink_rc_channels_override_message(1, 1, 3000, 0, 0, 0, 0, 0, 0, 0), None)


# --- telemetry: ENU/FLU state -> NED/FRD messages ----------------------------------------------
def test_telemetry_frames_have_physical_meaning():
    ctx = telemetry.Context()
    # facing north, rolled right 10 deg, nose down 5 deg, moving east and climbing
    phi, theta, psi = 10 * DEG, 5 * DEG, math.pi / 2
    qw, qx, qy, qz = quaternion_from_euler(phi, theta, psi)
    s = state(phi=phi, theta=theta, psi=psi, qw=qw, qx=qx, qy=qy, qz=qz, x=3.0, y=4.0, z=5.0,
              vx=2.0, vy=0.0, vz=1.0, p=0.1, q=0.2, r=0.3)
    a = telemetry.attitude(s, ctx)
    assert (a.roll, a.pitch, a.yaw) == pytest.approx((10 * DEG, -5 * DEG, 0.0), abs=1e-12)
    assert (a.rollspeed, a.pitchspeed, a.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    aq = telemetry.attitude_quaternion(s, ctx)
    assert euler_from_quaternion(aq.q1, aq.q2, aq.q3, aq.q4) == pytest.approx((a.roll, a.pitch, a.yaw), abs=1e-6)
    lp = telemetry.local_position_ned(s, ctx)
    assert (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz) == pytest.approx((4.0, 3.0, -5.0, 0.0, 2.0, -1.0))
    g = telemetry.global_position_int(s, ctx)
    assert g.relative_alt == 5000 and g.alt == 493000 and g.hdg == 0
    assert (g.lat / 1e7 - ctx.home.lat) * math.pi / 180 * 6378137 == pytest.approx(4.0, abs=0.02)
    assert g.vy == 200 and g.vz == -100
    hil = telemetry.hil_state_quaternion(state(), ctx)
    assert hil.zacc == pytest.approx(-1000, abs=2)  # at rest an FRD accelerometer reads -1 g on z


def test_schedule_runs_in_simulation_time():
    sch = telemetry.Schedule()
    counts = {}
    for n in range(250):  # 1 s of 4 ms steps
        for name in sch.due(n * 0.004):
            counts[name] = counts.get(name, 0) + 1
    assert counts["ATTITUDE"] == 50 and counts["LOCAL_POSITION_NED"] == 50 and counts["HEARTBEAT"] == 1
    assert "HIL_STATE_QUATERNION" not in counts
    assert sch.set_interval_us(M.MAVLINK_MSG_ID_ATTITUDE, 100_000, 1.0)
    assert sch.interval_us(M.MAVLINK_MSG_ID_ATTITUDE) == 100_000
    att = M.MAVLINK_MSG_ID_ATTITUDE
    assert sch.set_interval_us(att, -1, 1.0) and sch.interval_us(att) == -1
    assert sch.set_interval_us(att, 0, 1.0) and sch.interval_us(att) == 20000
    assert not sch.set_interval_us(9999, 1000, 1.0) and not sch.set_interval_us(M.MAVLINK_MSG_ID_ATTITUDE, -5, 1.0)


# --- codec: robust parsing and signing --------------------------------------------------------
def test_parser_survives_garbage_truncation_and_bit_flips():
    hb = wire(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    ping = wire(cmd_long(M.MAV_CMD_REQUEST_MESSAGE, 148))
    d = Decoder()
    msgs = d.datagram(b"\x00garbage\xfd\x09" + hb + b"\xfe\x01" + ping + hb[:7])
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "COMMAND_LONG"]
    assert d.counters.bad >= 2 and d.counters.messages == 2
    assert d.datagram(hb[5:]) == []  # the rest of a packet never completes another datagram's part
    flipped = bytearray(ping)
    flipped[15] ^= 0x10
    assert d.datagram(bytes(flipped)) == []
    assert [m.get_type() for m in d.datagram(hb)] == ["HEARTBEAT"]
    stream = Decoder()
    assert stream.stream(ping[:9]) == [] and [m.get_type() for m in stream.stream(ping[9:] + hb)] == [
        "COMMAND_LONG", "HEARTBEAT"]


def test_a_dropped_packet_is_counted_and_logged_at_debug_with_its_traceback(caplog):
    flipped = bytearray(wire(cmd_long(M.MAV_CMD_REQUEST_MESSAGE, 148)))
    flipped[15] ^= 0x10  # the CRC no longer matches
    d = Decoder()
    with caplog.at_level(logging.DEBUG, logger="mavbridge"):
        assert d.datagram(bytes(flipped)) == []
    assert d.counters.bad >= 1
    (record,) = [r for r in caplog.records if r.name == "mavbridge.wire.codec"]
    assert record.levelno == logging.DEBUG and record.exc_info is not None
    assert "Traceback" in caplog.text


def test_signing_rejects_unsigned_bad_and_replayed_and_cannot_be_locked_out():
    d = Decoder(KEY)
    signer = gcs(key=KEY)
    good = wire(cmd_long(400, 1), signer)
    assert len(d.datagram(good)) == 1
    assert d.datagram(good) == [] and d.counters.replayed == 1  # replay
    assert d.datagram(wire(cmd_long(400, 1))) == [] and d.counters.unsigned == 1
    assert d.datagram(wire(cmd_long(400, 1), gcs(key=bytes(32)))) == [] and d.counters.bad_signature == 1
    # a forged packet with a far-future time stamp does not lock the genuine stream out
    forged = bytearray(wire(cmd_long(400, 1), signer))
    forged[-12:-6] = (2**47).to_bytes(6, "little")
    assert d.datagram(bytes(forged)) == [] and d.counters.bad_signature == 2
    assert len(d.datagram(wire(cmd_long(400, 0), signer))) == 1
    # the encoder signs with a wall-clock time stamp a pymavlink receiver accepts
    enc = Encoder(1, 1, KEY)
    rx = M.MAVLink(None)
    rx.signing.secret_key = KEY
    m = rx.parse_buffer(enc.encode(M.MAVLink_heartbeat_message(2, 0, 0, 0, 3, 3)))[0]
    assert m._signed and abs(rx.signing.stream_timestamps[(0, 1, 1)] - signing_timestamp()) < 2e5


# --- the autopilot: commands, arming, modes, parameters, missions, failsafes -------------------
def test_exactly_one_ack_per_command_with_the_right_results():
    r = Rig()
    sent = [
        (cmd_long(M.MAV_CMD_DO_SET_SERVO, 1, 1500), M.MAV_RESULT_UNSUPPORTED),
        (cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 2), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, NAN), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 5.0), M.MAV_RESULT_DENIED),  # disarmed
        (cmd_long(M.MAV_CMD_DO_SET_MODE, 1, 12345), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_ORBIT), M.MAV_RESULT_FAILED),
        (cmd_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -7), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_RAW_IMU, 1000), M.MAV_RESULT_UNSUPPORTED),
        (cmd_long(M.MAV_CMD_REQUEST_MESSAGE, 395), M.MAV_RESULT_UNSUPPORTED),  # COMPONENT_INFORMATION
        (cmd_long(M.MAV_CMD_REQUEST_MESSAGE, -1), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_REQUEST_MESSAGE, NAN), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION), M.MAV_RESULT_ACCEPTED),
        (cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, component=0), M.MAV_RESULT_ACCEPTED),
        (cmd_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 500.0), M.MAV_RESULT_DENIED),
        (cmd_long(M.MAV_CMD_DO_SET_MODE, 1, modes.OFFBOARD.custom_mode), M.MAV_RESULT_DENIED),  # no setpoints
        (cmd_long(M.MAV_CMD_DO_SET_MODE, 1, modes.PX4_POSCTL), M.MAV_RESULT_ACCEPTED),  # PX4 main mode
        (M.MAVLink_command_int_message(1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_TAKEOFF, 0, 0,
                                       0, 0, 0, NAN, 0, 0, NAN), M.MAV_RESULT_ACCEPTED),  # NaN: MIS_TAKEOFF_ALT
    ]
    for msg, _ in sent:
        r.send(msg)
    acks = r.of("COMMAND_ACK")
    assert [(a.command, a.result) for a in acks] == [(m.command, res) for m, res in sent]
    assert all((a.target_system, a.target_component) == (255, 190) for a in acks)
    assert r.ap.mode is modes.TAKEOFF and r.ap.guidance.takeoff.z == pytest.approx(2.5)
    assert len(r.of("HOME_POSITION")) == 1


def test_retries_are_acted_on_once_and_answered_again():
    r = Rig()
    req = (M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    r.send(cmd_long(*req))
    r.send(cmd_long(*req, confirmation=1))
    r.send(cmd_long(*req, confirmation=2))
    assert len(r.of("COMMAND_ACK")) == 3 and len(r.of("AUTOPILOT_VERSION")) == 1
    r.send(cmd_long(*req))  # a new command (confirmation 0) is acted on again
    assert len(r.of("AUTOPILOT_VERSION")) == 2


def test_messages_for_other_systems_and_components_are_ignored():
    r = Rig()
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=2))
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, component=100))
    r.send(M.MAVLink_param_request_list_message(3, 1))
    assert r.out == [] and not r.ap.armed and r.ap.counters["ignored"] == 3


def test_arming_refused_while_not_landed_or_with_an_invalid_fmu_state():
    r = Rig()
    r.update(state(z=3.0, landed=False))
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert r.take("COMMAND_ACK")[0].result == M.MAV_RESULT_DENIED and not r.ap.armed
    r.update(state())
    r.ap.fmu_fault("state is not finite")
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert r.take("COMMAND_ACK")[0].result == M.MAV_RESULT_DENIED
    r.ap.fmu_reset()
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    assert r.take("COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED and r.ap.armed
    hb = r.of("HEARTBEAT")[-1]
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == r.ap.mode.custom_mode
    cmd = r.update(state())
    assert cmd.inputs["mode"] == 2 and cmd.inputs["z_ref"] < 0  # armed on the ground: idle, pressed down


def test_disarmed_means_rotors_stopped_and_disarm_in_flight_needs_force():
    r = Rig()
    assert r.update(state()).inputs == {**r.update(state()).inputs, "mode": 0, "omega1": 0.0, "omega4": 0.0}
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    r.update(state(z=2.0, landed=False))
    r.take("COMMAND_ACK")
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0))
    assert r.take("COMMAND_ACK")[0].result == M.MAV_RESULT_DENIED and r.ap.armed
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196))
    assert r.take("COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED and not r.ap.armed


def test_standard_modes_and_do_set_mode_forms():
    r = Rig()
    r.send(cmd_long(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0))
    avail = r.of("AVAILABLE_MODES")
    assert sorted(a.mode_name for a in avail) == sorted(["STABILIZED", "POSITION", "OFFBOARD", "TAKEOFF", "LAND"])
    assert [a.mode_index for a in avail] == [1, 2, 3, 4, 5] and all(a.number_modes == 5 for a in avail)
    by_name = {a.mode_name: a for a in avail}
    assert by_name["LAND"].standard_mode == M.MAV_STANDARD_MODE_LAND
    assert by_name["POSITION"].standard_mode == M.MAV_STANDARD_MODE_POSITION_HOLD
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    r.send(cmd_long(M.MAV_CMD_DO_SET_MODE, 1, by_name["LAND"].custom_mode))
    assert r.ap.mode is modes.LAND
    r.send(cmd_long(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_POSITION_HOLD))
    assert r.ap.mode is modes.POSITION
    r.send(cmd_long(M.MAV_CMD_DO_SET_MODE, 1, modes.PX4_AUTO, modes.PX4_AUTO_LAND))  # PX4 main + sub mode
    assert r.ap.mode is modes.LAND
    r.update(state())
    cm = r.of("CURRENT_MODE")[-1]
    assert (cm.standard_mode, cm.custom_mode) == (M.MAV_STANDARD_MODE_LAND, modes.LAND.custom_mode)


def test_parameter_protocol():
    r = Rig()
    r.send(M.MAVLink_param_request_list_message(1, 1))
    for _ in range(10):
        r.update(state())
    values = r.take("PARAM_VALUE")
    n = len(values)
    assert [v.param_index for v in values] == list(range(n)) and {v.param_count for v in values} == {n}
    names = [v.param_id for v in values]
    assert len(set(names)) == n and "QUAD_KP" in names and "MIS_TAKEOFF_ALT" in names
    assert all(len(name) <= 16 for name in names) and mavlink_name("control_start_time") == "QUAD_CTRL_START"
    r.send(M.MAVLink_param_request_read_message(1, 1, b"", 3))
    assert r.take("PARAM_VALUE")[0].param_id == names[3]
    # tunable FMU parameter: handed to the host, answered after the host's verdict
    r.send(M.MAVLink_param_set_message(1, 1, b"QUAD_KP", 9.5, M.MAV_PARAM_TYPE_REAL32))
    assert r.of("PARAM_VALUE") == []
    assert r.update(state()).parameters == [("kp", 9.5)]
    r.applied([ParamResult("kp", True, 9.5)])
    assert r.take("PARAM_VALUE")[0].param_value == 9.5
    r.send(M.MAVLink_param_set_message(1, 1, b"QUAD_IXX", 0.0625, M.MAV_PARAM_TYPE_REAL32))  # plausible alone
    assert r.update(state()).parameters == [("Ixx", 0.0625)]
    r.applied([ParamResult("Ixx", False, 4.856e-3, "inertia violates the triangle inequality")])
    assert r.take("PARAM_VALUE")[0].param_value == pytest.approx(4.856e-3)  # rejected: the old value
    # fixed, non-finite, out of range: rejected at once with the old value
    for name, value in ((b"QUAD_H", 0.01), (b"QUAD_KD", NAN), (b"MIS_TAKEOFF_ALT", 1000.0), (b"QUAD_M", -1.0)):
        r.send(M.MAVLink_param_set_message(1, 1, name, value, M.MAV_PARAM_TYPE_REAL32))
        (pv,) = r.take("PARAM_VALUE")
        assert pv.param_id == name.decode() and math.isfinite(pv.param_value) and pv.param_value != value
    assert r.update(state()).parameters == []
    r.send(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 4.0, M.MAV_PARAM_TYPE_REAL32))
    assert r.take("PARAM_VALUE")[0].param_value == 4.0 and r.ap.params.value("MIS_TAKEOFF_ALT") == 4.0
    r.send(M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1))
    assert r.take("PARAM_ERROR")[0].error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST


def test_empty_mission_and_ftp_nak():
    r = Rig()
    r.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    assert r.take("MISSION_COUNT")[0].count == 0
    r.send(M.MAVLink_mission_count_message(1, 1, 0, 0))
    r.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    r.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert [a.type for a in r.take("MISSION_ACK")] == [M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_NO_SPACE,
                                                        M.MAV_MISSION_ACCEPTED]
    req = [0] * 251
    req[0], req[3] = 5, 4  # seq 5, OpenFileRO
    r.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, req))
    (nak,) = r.take("FILE_TRANSFER_PROTOCOL")
    assert nak.payload[0] == 6 and nak.payload[3] == 129 and nak.payload[12] == 10


def test_failsafes_offboard_loss_and_ground_station_loss():
    r = Rig()
    r.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 0, 3), link=0.0)
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), link=0.0)
    flying = state(z=3.0, landed=False)
    r.send(att_target(q_ned(10 * DEG, 0, 0), mask=0b111 | 64), link=0.1)
    r.send(cmd_long(M.MAV_CMD_DO_SET_MODE, 1, modes.OFFBOARD.custom_mode), link=0.1)
    assert r.ap.mode is modes.OFFBOARD
    cmd = r.update(flying, link=0.5)
    assert cmd.inputs["mode"] == 1 and cmd.inputs["phi_ref"] == pytest.approx(10 * DEG)
    assert cmd.inputs["thrust_ref"] == 0.0  # ignore-throttle: hold the weight
    r.update(flying, link=0.7)
    assert r.ap.mode is modes.POSITION and r.ap.intended_mode is modes.OFFBOARD  # setpoints stopped 0.6 s ago
    r.update(flying, link=4.9)
    assert r.ap.mode is modes.POSITION
    r.update(flying, link=5.1)  # ground station silent for 5.1 s while flying
    assert r.ap.mode is modes.LAND
    assert any("Failsafe" in m.text for m in r.of("STATUSTEXT"))


def test_no_ground_station_failsafe_on_the_ground_or_before_one_was_heard():
    r = Rig()
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1), link=0.0)
    r.update(state(z=3.0, landed=False), link=100.0)
    assert r.ap.mode is modes.POSITION
    r.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, 8, 0, 0, 0, 3), link=100.0)
    r.update(state(), link=200.0)  # landed
    assert r.ap.mode is modes.POSITION


def test_stabilized_sticks_to_attitude_and_thrust():
    r = Rig()
    r.send(cmd_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    r.send(M.MAVLink_manual_control_message(1, 0, 1000, 500, 0, 0))  # full right roll, mid throttle
    r.send(cmd_long(M.MAV_CMD_DO_SET_MODE, 1, modes.STABILIZED.custom_mode))
    assert r.ap.mode is modes.STABILIZED
    cmd = r.update(state(z=2.0, landed=False))
    lim = r.ap.limits()
    assert cmd.inputs["mode"] == 1 and cmd.inputs["phi_ref"] == pytest.approx(35 * DEG)
    assert cmd.inputs["thrust_ref"] == pytest.approx(lim.hover_fraction * lim.max_thrust)


def test_pacer_uses_absolute_deadlines_without_drift():
    now = [100.0]
    p = Pacer(0.004, 2.0, clock=lambda: now[0])
    for n in range(10_000):
        now[0] = p.deadline() + (0.0007 if n % 3 else 0.0)  # every step a little late
        assert p.due(now[0])
        p.stepped(now[0])
    assert p.deadline() == pytest.approx(100.0 + 10_000 * 0.002, abs=1e-9) and p.resyncs == 0
    now[0] = p.deadline() + 5.0  # suspended for 5 s: re-anchor instead of racing
    p.stepped(now[0])
    assert p.resyncs == 1 and p.deadline() == pytest.approx(now[0] + 0.002)
    assert Pacer(0.004, 0.0).due(time.monotonic())


@pytest.mark.parametrize("args, named", [
    (["--speed", "-1"], "-1"), (["--step", "0"], "0"), (["--sysid", "300"], "300"),
    (["--home", "95,8,400"], "95"), (["--out", "udpout:127.0.0.1:99999"], "99999"),
    (["--signing-key", "abc"], "abc"), (["--fmu", "/no/such.fmu"], "/no/such.fmu"), (["--instances", "0"], "0"),
])
def test_cli_bad_values_exit_2_naming_the_value(args, named, capsys):
    from mavbridge.cli import main

    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert named in capsys.readouterr().err
