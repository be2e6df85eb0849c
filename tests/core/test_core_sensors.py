"""Sensors: what an IMU, barometer, magnetometer and GPS read for known states."""

from __future__ import annotations

import math

import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle
from quadfmu.core.frames import rotation_matrix
from quadfmu.core.sensors import SensorConfig, barometer, earth_field, gps_position, magnetometer, specific_force

P = Params(ground_contact=True)
HOVER = Inputs(mode=0, omega=(P.hover_omega,) * 4)


def test_an_imu_at_rest_on_the_ground_reads_one_g_upward_and_no_rotation():
    v = Vehicle(P)
    v.advance(Inputs(mode=0), 0.5)
    out = v.outputs()
    assert (out["acc_x"], out["acc_y"], out["acc_z"]) == (0.0, 0.0, P.g)
    assert (out["gyro_x"], out["gyro_y"], out["gyro_z"]) == (0.0, 0.0, 0.0)
    assert out["landed"]


def test_an_imu_in_hover_reads_one_g_and_in_free_fall_reads_nothing():
    v = Vehicle(Params(), InitialConditions(position=(0.0, 0.0, 10.0)))
    v.advance(HOVER, 0.2)
    assert v.outputs()["acc_z"] == pytest.approx(P.g, abs=1e-9)
    v.advance(Inputs(mode=0), 0.2)  # rotors stopped: free fall
    out = v.outputs()
    assert math.hypot(out["acc_x"], out["acc_y"], out["acc_z"]) < 1e-12


def test_specific_force_is_the_non_gravitational_acceleration_in_the_body_frame():
    # Rolled +90 deg about body x (right side up, phi = +pi/2): body +y (left) points up, so the
    # ground's or the rotors' push against gravity reads along +y.
    rot = rotation_matrix(math.pi / 2, 0.0, 0.0)
    f = specific_force((0.0, 0.0, 0.0), 9.81, rot)
    assert f == pytest.approx((0.0, 9.81, 0.0), abs=1e-12)
    # Accelerating east at 2 m/s2 while facing east (psi = 0): +2 along body x.
    f = specific_force((2.0, 0.0, -9.81), 9.81, rotation_matrix(0.0, 0.0, 0.0))
    assert f == pytest.approx((2.0, 0.0, 0.0), abs=1e-12)


def test_the_accelerometer_agrees_with_the_finite_difference_of_velocity_in_flight():
    v = Vehicle(Params(formulation=2), InitialConditions(position=(0.0, 0.0, 10.0), euler=(0.1, -0.2, 0.3)))
    u = Inputs(mode=0, omega=(640.0, 600.0, 610.0, 630.0))
    v.advance(u, 0.1)
    out = v.outputs()
    r = rotation_matrix(out["phi"], out["theta"], out["psi"])
    body = (out["acc_x"], out["acc_y"], out["acc_z"])
    world = tuple(sum(r[i][j] * body[j] for j in range(3)) for i in range(3))
    before = (out["vx"], out["vy"], out["vz"])
    v.advance(u, 1e-4)
    after = v.outputs()
    dv = tuple((after[n] - b) / 1e-4 for n, b in zip(("vx", "vy", "vz"), before))
    assert world[0] == pytest.approx(dv[0], abs=2e-3) and world[1] == pytest.approx(dv[1], abs=2e-3)
    assert world[2] - P.g == pytest.approx(dv[2], abs=2e-3)


def test_barometer_follows_the_international_standard_atmosphere():
    assert barometer(0.0) == (101325.0, 288.15)
    pressure, temperature = barometer(488.0)
    assert pressure / 100.0 == pytest.approx(955.98, abs=0.02)  # shared/sitl/README.md: PX4's home
    assert temperature == pytest.approx(288.15 - 0.0065 * 488.0)
    assert barometer(11000.0)[0] == pytest.approx(22632.0, rel=1e-3)  # ISA table at the tropopause


def test_the_default_earth_field_is_the_world_magnetic_model_at_px4s_home():
    c = SensorConfig()
    north, east, down = earth_field(c.home_lat, c.home_lon, c.home_alt, 2026.0)
    assert (c.mag_north, c.mag_east, c.mag_down) == pytest.approx((north, east, down), rel=1e-4)
    # PX4's own table at that home (shared/sitl/README.md): about (0.2174, 0.0129, 0.4304) gauss.
    assert (north * 1e4, east * 1e4, down * 1e4) == pytest.approx((0.2174, 0.0129, 0.4304), abs=0.005)


def test_the_magnetometer_reads_the_field_rotated_into_the_body():
    field = (2e-5, 1e-6, 4e-5)  # N, E, D
    # Facing north (psi = pi/2 in ENU): body x = north, body y = west, body z = up.
    m = magnetometer(field, rotation_matrix(0.0, 0.0, math.pi / 2))
    assert m == pytest.approx((2e-5, -1e-6, -4e-5), abs=1e-15)
    v = Vehicle(Params(), InitialConditions(euler=(0.2, -0.1, 1.0)))
    out = v.outputs()
    c = SensorConfig()
    assert (out["mag_x"], out["mag_y"], out["mag_z"]) == pytest.approx(
        magnetometer((c.mag_north, c.mag_east, c.mag_down), rotation_matrix(0.2, -0.1, 1.0)), abs=1e-15)
    assert math.hypot(out["mag_x"], out["mag_y"], out["mag_z"]) == pytest.approx(
        math.hypot(c.mag_north, c.mag_east, c.mag_down), rel=1e-12)


def test_gps_gives_wgs84_positions_and_ned_velocity_at_its_own_rate():
    c = SensorConfig()
    lat, lon, alt = gps_position(0.0, 100.0, 5.0, c)  # 100 m north, 5 m up
    assert lat - c.home_lat == pytest.approx(100.0 / 111_200.0, rel=2e-3) and lon == pytest.approx(c.home_lon)
    assert alt == pytest.approx(c.home_alt + 5.0, abs=1e-3)
    v = Vehicle(Params(), InitialConditions(position=(0.0, 0.0, 10.0), velocity=(1.0, 2.0, 0.5)))
    first = v.outputs()
    assert (first["gps_vn"], first["gps_ve"], first["gps_vd"]) == (2.0, 1.0, -0.5)
    v.advance(Inputs(mode=0, omega=(P.hover_omega,) * 4), 0.05)  # within the 0.1 s GPS period: held
    assert v.outputs()["gps_lat"] == first["gps_lat"]
    v.advance(Inputs(mode=0, omega=(P.hover_omega,) * 4), 0.05)  # 0.1 s: a new fix
    assert v.outputs()["gps_lat"] > first["gps_lat"]


def _noisy(seed: int) -> list[float]:
    v = Vehicle(P, sensor_config=SensorConfig(sensor_noise=True, seed=seed))
    series = []
    for _ in range(400):
        v.advance(Inputs(mode=0), 0.004)
        series.append(v.outputs()["gyro_x"])
    return series


def test_sensor_noise_is_seeded_reproducible_and_of_the_documented_size():
    a, b, c = _noisy(1), _noisy(1), _noisy(2)
    assert a == b and a != c
    sd = math.sqrt(sum(x * x for x in a) / len(a))
    expected = SensorConfig().gyro_noise / math.sqrt(0.004)
    assert 0.8 * expected < sd < 1.3 * expected  # white noise plus a slowly walking bias


def test_noise_state_survives_snapshot_and_restore_bit_for_bit():
    v = Vehicle(P, sensor_config=SensorConfig(sensor_noise=True, seed=3))
    v.advance(Inputs(mode=0), 0.2)
    snap = v.snapshot()
    v.advance(Inputs(mode=0), 0.2)
    first = v.outputs()
    v.restore(snap)
    v.advance(Inputs(mode=0), 0.2)
    assert v.outputs() == first


@pytest.mark.parametrize(("field", "value"), [("home_lat", 95.0), ("gps_rate", 0.0), ("baro_noise", -1.0),
                                              ("mag_north", math.nan), ("home_alt", 1e300), ("home_alt", 11001.0)])
def test_bad_sensor_settings_are_refused_by_name(field, value):
    from quadfmu.core import ParameterError

    with pytest.raises(ParameterError, match=field):
        SensorConfig(**{field: value})
