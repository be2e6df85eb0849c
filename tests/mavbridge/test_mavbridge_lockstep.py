"""Autopilot + quad.fmu stepped in lockstep, without sockets: flight behaviour with real physics."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import development as M

from mavbridge.autopilot import modes
from mavbridge.bridge import BridgeOptions, BridgeVehicle
from mavbridge.wire.codec import Decoder
from quadfmu.core.frames import quaternion_from_euler

STEP = 0.004
DEG = math.pi / 180
NAN = math.nan


class Recorder:
    """A link that keeps what the vehicle sends, decoded."""

    stream = False
    name = "recorder"

    def __init__(self):
        self.decoder = Decoder()
        self.messages = []

    def filenos(self):
        return []

    def receive(self, budget):
        return []

    def send(self, data):
        self.messages += self.decoder.datagram(data)

    def close(self):
        pass

    def of(self, mtype):
        return [m for m in self.messages if m.get_type() == mtype]


class Sim:
    def __init__(self, fmu):
        self.v = BridgeVehicle(0, 1, fmu, BridgeOptions(outs=[], step=STEP), None, None)
        self.rec = Recorder()
        self.v.station.links = [self.rec]
        self.gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)

    @property
    def t(self):
        return self.v.host.time

    @property
    def s(self):
        return self.v.state

    def send(self, msg):
        data = bytes(msg.pack(self.gcs))
        self.gcs.seq = (self.gcs.seq + 1) % 256
        (m,) = Decoder().datagram(data)
        self.v.autopilot.handle(m, self.t, self.t)
        self.v.flush()

    def command(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        n = len(self.rec.of("COMMAND_ACK"))
        self.send(M.MAVLink_command_long_message(1, 1, command, 0, *p))
        (ack,) = self.rec.of("COMMAND_ACK")[n:]
        assert ack.command == command
        return ack.result

    def run(self, seconds, each=None):
        for _ in range(round(seconds / STEP)):
            if each is not None:
                each(self)
            self.v.tick(self.t)

    def run_until(self, pred, timeout, each=None):
        for _ in range(round(timeout / STEP)):
            if pred(self):
                return self.t
            if each is not None:
                each(self)
            self.v.tick(self.t)
        raise AssertionError(f"not within {timeout} s (t = {self.t:.2f})")

    def close(self):
        self.v.close()


@pytest.fixture
def sim(quad_fmu):
    s = Sim(quad_fmu)
    yield s
    s.close()


def hover(sim, altitude=5.0):
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, altitude) == M.MAV_RESULT_ACCEPTED
    sim.run_until(lambda s: s.v.autopilot.mode is modes.POSITION, 15)


@pytest.mark.slow
def test_takeoff_holds_then_lands_and_disarms(sim):
    assert sim.s["landed"] and not sim.v.autopilot.armed
    hover(sim, 5.0)
    zs = []
    sim.run(3.0, lambda s: zs.append(s.s["z"]))
    assert max(abs(z - 5.0) for z in zs) < 0.3
    assert abs(sim.s["x"]) < 1e-6 and abs(sim.s["y"]) < 1e-6
    assert sim.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN) == M.MAV_RESULT_ACCEPTED
    states = set()
    sim.run_until(lambda s: not s.v.autopilot.armed, 20,
                  lambda s: states.add(s.rec.of("EXTENDED_SYS_STATE")[-1].landed_state))
    assert sim.s["landed"] and M.MAV_LANDED_STATE_LANDING in states
    sim.run(0.1)
    assert all(sim.s[f"omega{i}_out"] == 0.0 for i in range(1, 5))  # disarmed: rotors stopped
    texts = [m.text for m in sim.rec.of("STATUSTEXT")]
    assert "Landed: disarmed" in texts


@pytest.mark.slow
def test_offboard_roll_10_deg_settles_within_3_s_and_accelerates_right(sim):
    hover(sim, 5.0)
    q = list(quaternion_from_euler(10 * DEG, 0.0, 0.0))  # FRD roll +10 deg, facing north

    def stream(s, always=False):
        if always or s.v.host.n % 5 == 0:
            s.send(M.MAVLink_set_attitude_target_message(0, 1, 1, 0b111 | 64, q, 0, 0, 0, 0))

    stream(sim, always=True)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, modes.OFFBOARD.custom_mode) == M.MAV_RESULT_ACCEPTED
    t0, vx0 = sim.t, sim.s["vx"]
    samples = []
    sim.run(4.5, lambda s: (stream(s), samples.append((s.t - t0, s.s["phi"], s.s["vx"], s.s["vy"]))))
    outside = [t for t, phi, _, _ in samples if abs(phi / DEG - 10.0) > 1.0]
    settle = max(outside) if outside else 0.0
    print(f"roll 10 deg: last outside 10 +- 1 deg at {settle:.3f} s")
    assert settle < 3.0
    _, _, vx, vy = samples[-1]
    assert vx - vx0 > 3.0 and abs(vy) < 0.05  # facing north, rolled right: accelerates east


def test_param_set_changes_the_running_fmu_and_rejected_values_leave_it_alone(sim):
    host = sim.v.host
    kp = host.vars["kp"]
    sim.send(M.MAVLink_param_set_message(1, 1, b"QUAD_KP", 10.0, M.MAV_PARAM_TYPE_REAL32))
    sim.run(0.008)
    assert host._get(kp) == 10.0 and sim.rec.of("PARAM_VALUE")[-1].param_value == 10.0
    for name, bad, fmu_name in ((b"QUAD_M", -1.0, "m"), (b"QUAD_IZZ", 1.0, "Izz")):
        old = host._get(host.vars[fmu_name])
        sim.send(M.MAVLink_param_set_message(1, 1, name, bad, M.MAV_PARAM_TYPE_REAL32))
        sim.run(0.008)
        pv = sim.rec.of("PARAM_VALUE")[-1]
        assert pv.param_id == name.decode() and pv.param_value == pytest.approx(old)
        assert host._get(host.vars[fmu_name]) == old
    hover(sim, 2.0)  # and it still flies
    assert sim.s["z"] == pytest.approx(2.0, abs=0.3)


@pytest.mark.slow
def test_ground_station_loss_while_flying_lands_and_disarms(sim):
    sim.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    hover(sim, 3.0)  # takes more than 5 s of silence? then it is already landing
    t_lost = sim.run_until(lambda s: s.v.autopilot.mode is modes.LAND, 10)
    assert any("GCS lost" in m.text for m in sim.rec.of("STATUSTEXT"))
    sim.run_until(lambda s: not s.v.autopilot.armed, 15)
    assert sim.s["landed"] and t_lost >= 5.0


@pytest.mark.slow
def test_offboard_position_and_velocity_setpoints(sim):
    hover(sim, 3.0)
    target = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b1001_1111_1000,
                                                             2.0, -1.0, -4.0, NAN, NAN, NAN, NAN, NAN, NAN, 0.0, NAN)
    sim.send(target)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, modes.OFFBOARD.custom_mode) == M.MAV_RESULT_ACCEPTED
    sim.run(15.0, lambda s: s.send(target) if s.v.host.n % 25 == 0 else None)
    assert (sim.s["y"], sim.s["x"], sim.s["z"]) == pytest.approx((2.0, -1.0, 4.0), abs=0.15)  # NED (2, -1, -4)
    up = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b1101_1100_0111,
                                                         NAN, NAN, NAN, 0.0, 0.0, -0.5, NAN, NAN, NAN, NAN, NAN)
    sim.run(4.0, lambda s: s.send(up) if s.v.host.n % 25 == 0 else None)
    assert sim.s["z"] == pytest.approx(6.0, abs=0.5) and sim.s["vz"] == pytest.approx(0.5, abs=0.15)


def test_actuator_targets_drive_the_rotors_directly(sim):
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    ctl = M.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.3, 0.3, 0.3, 0.3, 0, 0, 0, 0])
    sim.send(ctl)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, modes.OFFBOARD.custom_mode) == M.MAV_RESULT_ACCEPTED
    sim.run(0.2, lambda s: s.send(ctl) if s.v.host.n % 25 == 0 else None)
    assert all(sim.s[f"omega{i}_out"] == pytest.approx(300.0) for i in range(1, 5)) and sim.s["landed"]


def test_an_fmu_that_cannot_step_refuses_arming_until_a_reboot(sim, monkeypatch):
    host = sim.v.host
    real = host.apply_inputs

    def broken(inputs):  # an input the FMU refuses (mode 7): doStep -> Discard
        real(inputs)
        host.slave.setInteger([host.vars["mode"].valueReference], [7])
        host._last_inputs = {}

    monkeypatch.setattr(host, "apply_inputs", broken)
    sim.run(0.02)
    assert sim.v.autopilot.fault and "mode" in sim.v.autopilot.fault
    monkeypatch.setattr(host, "apply_inputs", real)
    sim.run(0.02)
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_DENIED
    assert sim.rec.of("HEARTBEAT")[-1].system_status == M.MAV_STATE_CRITICAL
    assert sim.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_ACCEPTED
    sim.run(0.02)
    assert not sim.v.autopilot.fault
    assert sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


@pytest.mark.slow
def test_sticks_move_the_position_setpoint_and_fly_stabilized(sim):
    hover(sim, 3.0)
    forward_up = M.MAVLink_manual_control_message(1, 500, 0, 1000, 0, 0)  # half forward, full climb
    sim.run(3.0, lambda s: s.send(forward_up) if s.v.host.n % 10 == 0 else None)
    assert sim.v.autopilot.mode is modes.POSITION
    hold = sim.v.autopilot.guidance.hold
    assert hold.y > 4.0 and abs(hold.x) < 1e-9 and hold.z > 6.0  # facing north: forward is north
    assert sim.s["y"] > 1.0 and abs(sim.s["x"]) < 0.05 and sim.s["z"] > 5.0
    right = M.MAVLink_manual_control_message(1, 0, 300, 500, 0, 0)  # 30 % right roll, mid throttle (hover)
    sim.send(right)
    assert sim.command(M.MAV_CMD_DO_SET_MODE, 1, modes.STABILIZED.custom_mode) == M.MAV_RESULT_ACCEPTED
    vx0 = sim.s["vx"]
    sim.run(3.0, lambda s: s.send(right) if s.v.host.n % 10 == 0 else None)
    assert sim.s["phi"] == pytest.approx(0.3 * 35 * DEG, abs=1.5 * DEG) and sim.s["vx"] - vx0 > 2.0
    sim.run(0.7)  # sticks stop: STABILIZED falls back to POSITION hold
    assert sim.v.autopilot.mode is modes.POSITION
    assert any("sticks lost" in m.text for m in sim.rec.of("STATUSTEXT"))
