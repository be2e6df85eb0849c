"""quad.fmu's plant-mode surface in fmpy: motor commands (mode 3), motor lag, frames, sensors."""

from __future__ import annotations

import math

import pytest

from quadfmu.core.motors import command_for_rotor_speed
from quadfmu.core.params import Params

P = Params()
SENSORS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "baro_pressure",
           "baro_temperature", "gps_lat", "gps_lon", "gps_alt", "gps_vn", "gps_ve", "gps_vd")


def test_the_imu_at_rest_reads_plus_g_on_body_z_and_the_baro_reads_the_home_altitude(quad):
    quad.start(ground_contact=True, mode=3)
    for _ in range(10):
        quad.step(0.004)
    out = dict(zip(SENSORS, quad.get(*SENSORS)))
    assert (out["acc_x"], out["acc_y"], out["acc_z"]) == (0.0, 0.0, P.g)
    assert (out["gyro_x"], out["gyro_y"], out["gyro_z"]) == (0.0, 0.0, 0.0)
    assert out["baro_pressure"] == pytest.approx(95598, abs=2)  # ISA at the default home, 488 m
    assert (out["gps_lat"], out["gps_lon"], out["gps_alt"]) == pytest.approx((47.397742, 8.545594, 488.0))


def test_mode_3_hovers_at_the_trim_command_and_the_motor_lag_has_its_time_constant(quad):
    trim = command_for_rotor_speed(P.hover_omega, P.omega_max)
    quad.start(mode=3, z0=10.0, motor_tau_up=0.02, motor_tau_down=0.04,
               **{f"motor{i}": trim for i in range(1, 5)})
    record = quad.run(0.02, 0.001, names=["omega1_out", "z"])
    assert record["omega1_out"][-1] / P.hover_omega == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)
    record = quad.run(2.0, 0.01, names=["omega1_out", "z", "acc_z"])
    assert record["omega1_out"][-1] == pytest.approx(P.hover_omega, rel=1e-9)
    assert record["acc_z"][-1] == pytest.approx(P.g, rel=1e-6)  # hovering: the IMU reads one g


def test_the_x_frame_and_spin_direction_are_fixed_parameters_that_change_the_hubs(quad):
    quad.start(frame=2, z0=1.0)
    hubs = quad.get("rotor1_x", "rotor1_y", "rotor4_x", "rotor4_y")
    a = P.l * math.sqrt(0.5)
    assert hubs == pytest.approx([a, a, a, -a])  # rotor 1 front-left, rotor 4 front-right (psi = 0: facing east)


def test_sensor_noise_in_the_fmu_is_seeded(quad_fmu, quad_dir):
    import fmuhost

    series = []
    for seed in (5, 5, 6):
        q = fmuhost.Quad(quad_fmu, name=f"noise{len(series)}", unzipdir=quad_dir)
        try:
            q.start(sensor_noise=True, seed=seed, ground_contact=True, mode=3)
            series.append(q.run(0.4, 0.004, names=["gyro_x", "acc_z", "baro_pressure"]))
        finally:
            q.free()
    assert list(series[0]["gyro_x"]) == list(series[1]["gyro_x"])
    assert list(series[0]["gyro_x"]) != list(series[2]["gyro_x"])
    assert 0.0 < abs(series[0]["acc_z"] - P.g).max() < 1.0
