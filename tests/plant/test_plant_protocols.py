"""The plant's two simulator protocols over real sockets, with scripted autopilot peers.

The real autopilots fly in test_plant_sitl.py; here each edge case is made on purpose: re-sent
and restarted ArduPilot frames, garbage on either link, PX4 disconnecting and coming back, and the
motor maps' spin directions.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mavbridge_gcs import free_port

from mavbridge.plant.ardupilot import parse_servo_packet, state_fields, state_json
from mavbridge.plant.lockstep import Plant, PlantOptions
from mavbridge.plant.mavframe import HIL_GPS, HIL_SENSOR, HIL_STATE_QUATERNION, FrameWriter, actuator_frames
from mavbridge.plant.profiles import ARDUPILOT, PLUS, PX4, X
from mavbridge.plant.px4 import hil_gps, hil_sensor, hil_state_quaternion, pressure_altitude
from mavbridge.wire.codec import Decoder, Encoder
from mavbridge.wire.dialect import mavlink as M
from quadfmu.core.motors import command_for_rotor_speed
from quadfmu.core.params import Params
from quadfmu.vehicles import preset


class RunningPlant:
    def __init__(self, **options) -> None:
        self.plant = Plant(PlantOptions(**options))
        self.thread = threading.Thread(target=self.plant.run, daemon=True)
        self.thread.start()
        assert self.plant.running.wait(10)

    @property
    def vehicle(self):
        return self.plant.vehicles[0]

    def close(self) -> dict:
        self.plant.stop()
        self.thread.join(timeout=10)
        stats = self.plant.stats()
        self.plant.close()
        return stats


@pytest.fixture
def running(quad_fmu):
    made = []

    def start(**options) -> RunningPlant:
        p = RunningPlant(fmu=quad_fmu, port=free_port(), **options)
        made.append(p)
        return p

    yield start
    for p in made:
        p.close()


# --- ArduPilot -------------------------------------------------------------------------------------
def _servo(count: int, pwm=(1000,) * 4, rate: int = 1200) -> bytes:
    return struct.pack("<HHI16H", 18458, rate, count, *pwm, *([0] * 12))


def _exchange(sock: socket.socket, port: int, data: bytes, timeout: float = 5.0) -> bytes:
    sock.sendto(data, ("127.0.0.1", port))
    sock.settimeout(timeout)
    reply, _ = sock.recvfrom(65536)
    return reply


def test_servo_packets_parse_and_anything_else_is_refused():
    p = parse_servo_packet(_servo(7, (1100, 1200, 1300, 1400)))
    assert (p.frame_rate, p.frame_count, p.pwm[:4]) == (1200, 7, (1100, 1200, 1300, 1400))
    assert parse_servo_packet(struct.pack("<HHI32H", 29569, 1200, 3, *([1500] * 32))).pwm[0] == 1500
    assert parse_servo_packet(b"\x00" * 40) is None and parse_servo_packet(_servo(1)[:-1]) is None


def test_the_json_frame_is_compact_newline_framed_and_in_ned_frd():
    out = {"qw": 1.0, "qx": 0.0, "qy": 0.0, "qz": 0.0, "gyro_x": 0.1, "gyro_y": 0.2, "gyro_z": 0.3,
           "acc_x": 0.0, "acc_y": 0.0, "acc_z": 9.81, "x": 1.0, "y": 2.0, "z": 3.0, "vx": 4.0, "vy": 5.0, "vz": 6.0}
    text = state_json(state_fields([out[n] for n in ARDUPILOT.outputs], 1.5), no_time_sync=True).decode()
    assert text.startswith("\n{") and text.endswith("}\n") and ": " not in text and ", " not in text
    frame = json.loads(text)
    assert frame["imu"]["accel_body"] == [0.0, -0.0, -9.81] and frame["imu"]["gyro"] == [0.1, -0.2, -0.3]
    assert frame["position"] == [2.0, 1.0, -3.0] and frame["velocity"] == [5.0, 4.0, -6.0]
    assert frame["no_time_sync"] == 1 and frame["timestamp"] == 1.5
    # Facing east in ENU (psi = 0) is yaw 90 deg in NED: q = (cos 45, 0, 0, sin 45) body->NED.
    q = frame["quaternion"]
    assert abs(sum(a * b for a, b in zip(q, (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))))) == pytest.approx(1.0)
    assert "no_time_sync" not in json.loads(state_json(state_fields([out[n] for n in ARDUPILOT.outputs], 1.5), False))


def test_arducopter_frames_step_once_resends_are_answered_again_and_a_restart_starts_over(running):
    p = running(autopilot="ardupilot", speed=0)
    port = p.vehicle.port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap:
        first = json.loads(_exchange(ap, port, _servo(1)))
        assert first["timestamp"] == pytest.approx(1 / 1200)
        assert first["imu"]["accel_body"][2] == pytest.approx(-9.81)  # at rest on the ground: -g on FRD z
        second = _exchange(ap, port, _servo(2))
        again = _exchange(ap, port, _servo(2))  # a re-send: the same answer, no step
        assert again == second and json.loads(second)["timestamp"] == pytest.approx(2 / 1200)
        ap.sendto(b"garbage that is not a servo packet", ("127.0.0.1", port))
        third = json.loads(_exchange(ap, port, _servo(3)))
        assert third["timestamp"] == pytest.approx(3 / 1200)
        restarted = json.loads(_exchange(ap, port, _servo(1)))  # SITL restarted: a new flight at t = 0
        assert restarted["timestamp"] == pytest.approx(1 / 1200)
    v = p.vehicle
    assert (v.resends, v.link.garbage, v.restarts) == (1, 1, 1)


def test_arducopter_hover_pwm_of_copter_parm_holds_the_papers_quad(running):
    """ArduCopter with copter.parm hovers near 1590 us: the plant's curve makes that the weight."""
    p = running(autopilot="ardupilot", speed=0, parameters={"ground_contact": False, "z0": 10.0})
    port = p.vehicle.port()
    params = Params(**{k: v for k, v in preset("paper").items() if not k.startswith("motor_tau")})
    curve = ARDUPILOT.curve
    hover = command_for_rotor_speed(params.hover_omega, params.omega_max, curve["motor_min"], curve["motor_max"],
                                    curve["motor_expo"])
    assert 1580 < 1000 + 1000 * hover < 1600
    pwm = (round(1000 + 1000 * hover),) * 4
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap:
        for count in range(1, 1201):
            frame = json.loads(_exchange(ap, port, _servo(count, pwm)))
    # 1 s later the rotors are up to speed (motor lag) and carry the weight: the IMU reads -g, and
    # the vertical speed it picked up while the motors spun up stays constant.
    assert frame["imu"]["accel_body"][2] == pytest.approx(-9.81, abs=0.05)  # PWM rounding only


# --- PX4 ----------------------------------------------------------------------------------------
def _px4_values(out: dict) -> list[float]:
    return [out.get(n, 0.0) for n in PX4.outputs]


def _decoded(layout, fields):
    """A frame of the plant's MAVLink writer, decoded by mavbridge's (pymavlink's) decoder."""
    messages = Decoder().stream(FrameWriter(1, 51).frame(layout, fields))
    assert len(messages) == 1 and messages[0].get_type() == layout.name
    return messages[0]


def test_hil_sensor_is_in_px4s_units_and_frames():
    out = {"acc_x": 0.0, "acc_y": 0.0, "acc_z": 9.81, "gyro_x": 0.1, "gyro_y": 0.2, "gyro_z": 0.3, "mag_x": 2e-5,
           "mag_y": 1e-6, "mag_z": -4e-5, "baro_pressure": 95598.0, "baro_temperature": 284.978}
    m = _decoded(HIL_SENSOR, hil_sensor(_px4_values(out), 123, with_mag_baro=True))
    assert m.time_usec == 123
    assert (m.xacc, m.yacc, m.zacc) == pytest.approx((0.0, -0.0, -9.81))
    assert (m.xgyro, m.ygyro, m.zgyro) == pytest.approx((0.1, -0.2, -0.3))
    assert (m.xmag, m.ymag, m.zmag) == pytest.approx((0.2, -0.01, 0.4))
    assert m.abs_pressure == pytest.approx(955.98) and m.pressure_alt == pytest.approx(488.0, abs=0.1)
    assert m.temperature == pytest.approx(11.828, abs=1e-4) and m.fields_updated == 0x1BFF  # all but diff. pressure
    assert _decoded(HIL_SENSOR, hil_sensor(_px4_values(out), 123, with_mag_baro=False)).fields_updated == 0x3F
    assert pressure_altitude(101325.0) == 0.0


def test_hil_gps_and_ground_truth_are_in_px4s_units_and_frames():
    out = {"gps_lat": 47.3977420, "gps_lon": 8.5455940, "gps_alt": 488.25, "gps_vn": 3.0, "gps_ve": 4.0, "gps_vd": -1.0,
           "qw": 1.0, "vx": 1.0, "vy": 2.0, "vz": 0.5, "p": 0.1, "q": 0.2, "r": 0.3, "acc_z": 9.80665}
    gps = _decoded(HIL_GPS, hil_gps(_px4_values(out), 7, 0.3, 0.5))
    assert (gps.lat, gps.lon, gps.alt, gps.fix_type) == (473977420, 85455940, 488250, 3)
    assert (gps.vn, gps.ve, gps.vd, gps.vel, gps.eph, gps.epv) == (300, 400, -100, 500, 30, 50)
    assert gps.cog == round(math.degrees(math.atan2(4.0, 3.0)) * 100)
    truth = _decoded(HIL_STATE_QUATERNION, hil_state_quaternion(_px4_values(out), 7))
    assert (truth.vx, truth.vy, truth.vz) == (200, 100, -50)  # NED cm/s from ENU m/s
    assert (truth.rollspeed, truth.pitchspeed, truth.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    assert truth.zacc == -1000  # milli-g, FRD
    # Facing east in ENU (identity) is yaw 90 deg in NED.
    assert abs(sum(a * b for a, b in zip(truth.attitude_quaternion, (math.sqrt(0.5), 0, 0, math.sqrt(0.5))))) \
        == pytest.approx(1.0)


def test_the_plants_mavlink_frames_are_pymavlinks_bytes_and_actuator_frames_are_checked():
    fields = hil_sensor(_px4_values({"acc_z": 9.81, "baro_pressure": 95598.0, "baro_temperature": 284.978}), 99, True)
    message = M.MAVLink_hil_sensor_message(*fields)
    writer, encoder = FrameWriter(1, 51), Encoder(1, 51)
    for _ in range(300):  # the sequence number wraps the same way
        assert writer.frame(HIL_SENSOR, fields) == encoder.encode(message)
    px4 = Encoder(1, 1)
    answer = M.MAVLink_hil_actuator_controls_message(4000, [0.5, 0.25, 0.0, 1.0, *([0.0] * 12)], 0x80, 1)
    data = px4.encode(answer) + px4.encode(M.MAVLink_hil_actuator_controls_message(8000, [0.0] * 16, 0, 1))
    found = actuator_frames(data)
    assert [(a[0], a[1], a[2:6], a[18]) for a in found] == [(4000, 1, (0.5, 0.25, 0.0, 1.0), 0x80),
                                                            (8000, 1, (0.0,) * 4, 0)]
    corrupt = bytearray(data)
    corrupt[20] ^= 0x01
    heartbeat = px4.encode(M.MAVLink_heartbeat_message(1, 12, 0, 0, 3, 3))
    # Anything but whole, CRC-correct actuator frames goes to the general decoder.
    assert actuator_frames(bytes(corrupt)) is None and actuator_frames(data[:-1]) is None
    assert actuator_frames(heartbeat + data) is None


class FakePx4:
    """Connects to the plant like PX4's simulator_mavlink (a HEARTBEAT first) and answers sensors
    in lockstep."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.encoder = Encoder(1, 1)
        self.decoder = Decoder()
        self.pending: list = []
        self.sock.sendall(self.encoder.encode(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR,
                                                                          M.MAV_AUTOPILOT_PX4, 0, 0, 0, 3)))

    def messages(self, timeout: float = 5.0) -> list:
        if self.pending:
            got, self.pending = self.pending, []
            return got
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.sock.settimeout(max(0.01, deadline - time.monotonic()))
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("plant closed the link")
            got = self.decoder.stream(data)
            if got:
                return got
        raise TimeoutError("nothing from the plant")

    def sensor(self):
        """The next HIL_SENSOR; what came after it in the same read stays queued."""
        while True:
            got = self.messages()
            for i, m in enumerate(got):
                if m.get_type() == "HIL_SENSOR":
                    self.pending = got[i + 1:]
                    return m

    def answer(self, m, controls=(0.0,) * 4, armed=False) -> None:
        msg = M.MAVLink_hil_actuator_controls_message(m.time_usec, [*controls, *([0.0] * 12)],
                                                      0x80 if armed else 0, 1)
        self.sock.sendall(self.encoder.encode(msg))

    def close(self) -> None:
        self.sock.close()


def test_px4_lockstep_waits_for_each_answer_survives_garbage_and_a_reconnect(running):
    p = running(autopilot="px4", speed=0)
    port = p.vehicle.port()
    px4 = FakePx4(port)
    first = px4.sensor()
    assert first.time_usec == 0 and first.zacc == pytest.approx(-9.81)
    px4.answer(first)  # PX4's first answer: lockstep from now on
    times = [first.time_usec]
    for _ in range(20):
        m = px4.sensor()
        times.append(m.time_usec)
        px4.answer(m)
    # One sensor message per 4 ms step (250 Hz), each only after the previous one was answered.
    assert times[-10:] == [times[-10] + 4000 * i for i in range(10)]
    m = px4.sensor()
    time.sleep(0.3)  # no answer: the plant must not step
    assert p.vehicle.time == pytest.approx(m.time_usec * 1e-6)
    px4.sock.sendall(b"\xfe\x00 not mavlink at all \x00" * 10)
    px4.answer(m)
    assert px4.sensor().time_usec == m.time_usec + 4000
    px4.close()
    px4 = FakePx4(port)  # PX4 restarted: a new flight from home, time from 0
    assert px4.sensor().time_usec == 0
    px4.close()
    stats = p.close()["vehicles"][0]
    assert stats["connections"] == 2 and stats["restarts"] == 1 and stats["garbage"] > 0


def test_px4_gets_ground_truth_when_it_asks_for_it(running):
    p = running(autopilot="px4", speed=0)
    px4 = FakePx4(p.vehicle.port())
    ask = M.MAVLink_command_long_message(0, 0, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                         M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 20000, 0, 0, 0, 0, 0)
    px4.sock.sendall(px4.encoder.encode(ask))
    kinds = set()
    m = px4.sensor()
    for _ in range(30):
        px4.answer(m)
        for msg in px4.messages():
            kinds.add(msg.get_type())
            if msg.get_type() == "HIL_SENSOR":
                m = msg
    assert {"HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION"} <= kinds
    px4.close()


# --- motor maps ---------------------------------------------------------------------------------
# Which of each autopilot's outputs spin counter-clockwise (shared/sitl/README.md).
CCW_OUTPUTS = {("px4", X): (0, 1), ("px4", PLUS): (1, 3), ("ardupilot", X): (0, 1), ("ardupilot", PLUS): (0, 1)}


@pytest.mark.parametrize(("profile", "frame"), [(PX4, X), (PX4, PLUS), (ARDUPILOT, X), (ARDUPILOT, PLUS)])
def test_the_autopilots_ccw_motors_yaw_the_vehicle_nose_right(quad, profile, frame):
    """More thrust on the outputs the autopilot calls counter-clockwise must turn the nose right."""
    values = profile.fmu_values(frame)
    quad.start(z0=10.0, **values)
    trim = command_for_rotor_speed(Params().hover_omega, Params().omega_max, values["motor_min"],
                                   values["motor_max"], values["motor_expo"])
    commands = [trim] * 4
    for output in CCW_OUTPUTS[(profile.name, frame)]:
        commands[profile.motor_map[frame][output] - 1] = trim + 0.05
    quad.set(**{f"motor{i}": c for i, c in enumerate(commands, start=1)})
    record = quad.run(0.5, 0.01, names=["r", "p", "q"])
    assert record["r"][-1] < -0.1  # FLU yaw rate negative: clockwise seen from above, nose right
    assert max(abs(record["p"]).max(), abs(record["q"]).max()) < 1e-9  # pure yaw: no roll or pitch


# --- command line -------------------------------------------------------------------------------
@pytest.mark.slow
def test_plant_options_without_a_plant_are_refused_by_name():
    proc = subprocess.run([sys.executable, "-m", "mavbridge", "--vehicle", "iris"], capture_output=True, text=True,
                          timeout=30, cwd=str(Path(__file__).resolve().parents[2]))
    assert proc.returncode == 2 and "--vehicle needs --autopilot px4 or ardupilot" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "mavbridge", "--autopilot", "px4", "--out", "udpout:127.0.0.1:9"],
                          capture_output=True, text=True, timeout=30, cwd=str(Path(__file__).resolve().parents[2]))
    assert proc.returncode == 2 and "--out is for the built-in autopilot" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "mavbridge", "--autopilot", "px4", "--frame", "hexa"],
                          capture_output=True, text=True, timeout=30, cwd=str(Path(__file__).resolve().parents[2]))
    assert proc.returncode == 2 and "frame 'hexa' must be one of plus, x" in proc.stderr
