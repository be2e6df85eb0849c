"""quad_native.fmu against quad.fmu for what plant mode and the air model
added: mode 3 motor commands through the thrust curve with motor lag, the X frame and mirrored
spin, every sensor output ideal and with seeded noise, drag, wind inputs, Dryden turbulence
and ground effect, and a bit-exact rollback of the noise and turbulence state.

Everything agrees bit for bit except gps_lat/gps_lon/gps_alt, which pymap3d computes with
numpy's own arctan/arctan2/tan (not libm's): there the C (libm) differs by about an ulp
(printed; asserted within 1e-12 relative)."""

from __future__ import annotations

import itertools

import fmpy
import numpy as np
import pytest
from fmuhost import Quad, hover_omega

from quadfmu.scenarios import run_scenario

GPS = ("gps_lat", "gps_lon", "gps_alt")
W = hover_omega()
PLANT = {"mode": 3, "frame": 2, "spin_direction": -1, "motor_tau_up": 0.03, "motor_tau_down": 0.015,
         "motor_min": 0.1, "motor_max": 0.95, "motor_expo": 0.65, "motor1": 0.56, "motor2": 0.555, "motor3": 0.565,
         "motor4": 0.56, "phi0": 0.1, "dpsi0": 0.5}
NOISY = {"sensor_noise": True, "seed": 11, "gps_rate": 7.0, "phi_ref": 0.1, "psi_ref": 0.3}
AIR = {"mode": 2, "x_ref": 1.0, "z_ref": 1.0, "ground_contact": True, "rotor_radius": 0.12, "rotor_drag": 8e-5,
       "drag_area_x": 0.012, "drag_area_y": 0.012, "drag_area_z": 0.03, "wind_x": 3.0, "wind_y": -1.5, "wind_z": 0.2,
       "turbulence_intensity": 1.5, "turbulence_intensity_z": 0.8, "turbulence_seed": 5, "sensor_noise": True,
       "seed": 3, "frame": 2, "motor_tau_up": 0.02}
CASES = {
    "mode 3, lag, X frame, mirrored spin": PLANT,
    "X frame position hold": {"mode": 2, "frame": 2, "x_ref": 1.0, "y_ref": -0.5, "z_ref": 1.0, "psi_ref": 0.5},
    "noisy sensors": NOISY,
    "air, noise and lag at once": AIR,
}


def outputs(fmu) -> list[str]:
    return [v.name for v in fmpy.read_model_description(str(fmu)).modelVariables if v.causality == "output"]


def compare(a, b, names) -> tuple[float, list[str]]:
    """(largest relative deviation of the GPS position, the other outputs that are not bit-identical)"""
    gps, differ = 0.0, []
    for n in names:
        x, y = np.asarray(a[n], dtype=float), np.asarray(b[n], dtype=float)
        if n in GPS:
            gps = max(gps, float(np.max(np.abs(x - y) / np.maximum(1.0, np.abs(x)))))
        elif not np.array_equal(x, y, equal_nan=True):
            differ.append(n)
    return gps, differ


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("formulation, integrator", list(itertools.product((1, 2), (1, 2, 3, 4))))
def test_plant_and_air_agree_with_quad_fmu(quad_fmu, native_fmu, case, formulation, integrator):
    start = {**CASES[case], "formulation": formulation, "integrator": integrator}
    names = outputs(quad_fmu)
    dt = 0.0125 if integrator == 4 else 0.01  # an off-grid communication step too
    runs = [fmpy.simulate_fmu(str(f), stop_time=2.0, output_interval=dt, step_size=dt, start_values=start,
                              output=names) for f in (quad_fmu, native_fmu)]
    gps, differ = compare(*runs, names)
    print(f"{case}, formulation {formulation}, integrator {integrator}: GPS {gps:.1e}, not bit-identical {differ}")
    assert sum(np.ptp(runs[0][n]) for n in ("x", "z", "phi", "acc_z")) > 1e-3  # something happened
    assert not differ and gps <= 1e-12


def test_noise_is_on_and_seeded(quad_fmu, native_fmu):
    """The noisy case really is noisy, and another seed gives other readings (so agreeing means something)."""
    names = ["acc_x", "gyro_z", "baro_pressure", "gps_vn", "gust_x"]
    one, other, ideal = (fmpy.simulate_fmu(str(native_fmu), stop_time=1.0, output_interval=0.01, step_size=0.01,
                                           start_values=s, output=names)
                         for s in (AIR, {**AIR, "seed": 4, "turbulence_seed": 6},
                                   {**AIR, "sensor_noise": False, "turbulence_intensity": 0.0,
                                    "turbulence_intensity_z": 0.0}))
    for n in names:
        assert not np.array_equal(one[n], other[n]), n
        assert not np.array_equal(one[n], ideal[n]), n


@pytest.mark.parametrize("name", ["air/wind_hover", "air/dash", "air/ground_effect"])
def test_air_scenarios_agree(quad_fmu, native_fmu, name):
    python, native = (run_scenario(name, fmu=f).result for f in (quad_fmu, native_fmu))
    gps, differ = compare(python, native, [n for n in python.dtype.names if n != "time"])
    print(f"{name}: GPS {gps:.1e}, not bit-identical {differ}")
    assert not differ and gps <= 1e-12


def test_rollback_of_noise_and_turbulence_is_bit_exact(native, quad_fmu):
    native.start(**AIR)
    native.run(0.5, 0.01)
    state = native.slave.getFMUstate()
    blob = native.slave.serializeFMUstate(state)
    clock = native.t, native.n
    first = native.run(0.5, 0.01)
    native.slave.setFMUstate(state)
    native.t, native.n = clock
    again = native.run(0.5, 0.01)
    restored = native.slave.deSerializeFMUstate(blob)
    native.slave.setFMUstate(restored)
    native.slave.freeFMUstate(restored)
    native.slave.freeFMUstate(state)
    native.t, native.n = clock
    third = native.run(0.5, 0.01)
    for name in first:
        assert np.array_equal(first[name], again[name], equal_nan=True), name
        assert np.array_equal(first[name], third[name], equal_nan=True), name
    python = Quad(quad_fmu, name="python_reference")
    try:
        python.start(**AIR)
        python.run(0.5, 0.01)
        gps, differ = compare(python.run(0.5, 0.01), first, list(first))
        assert not differ and gps <= 1e-12
    finally:
        python.free()


def test_turbulence_and_lag_switched_on_mid_run_agree(native, quad_fmu):
    """Tunable air and motor parameters changed between steps: turbulence that starts mid-run
    (its stream from the current grid step on), drag and a motor lag."""
    start = {**NOISY, "mode": 2, "z_ref": 1.0, "wind_x": 2.0}
    schedule = [(0.3, {"turbulence_intensity": 1.2, "turbulence_intensity_z": 0.5, "rotor_drag": 8e-5}),
                (0.6, {"motor_tau_up": 0.02, "motor_tau_down": 0.01, "turbulence_intensity": 0.0})]
    python = Quad(quad_fmu, name="python_reference")
    try:
        runs = []
        for fmu in (python, native):
            fmu.start(**start)
            runs.append(fmu.run(1.0, 0.01, schedule=schedule))
        gps, differ = compare(*runs, list(runs[0]))
        assert np.ptp(runs[0]["gust_x"]) > 0.0
        assert not differ and gps <= 1e-12
    finally:
        python.free()
