"""`fmpy simulate quad.fmu` works as a user would type it, with nothing but the FMU's defaults."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

FMPY = str(Path(sys.executable).with_name("fmpy"))
OUTPUTS = [
    "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi", "p", "q", "r",
    "qw", "qx", "qy", "qz", *(f"omega{i}_out" for i in range(1, 5)), "thrust", "tau_x", "tau_y", "tau_z",
    *(f"rotor{i}_{a}" for i in range(1, 5) for a in "xyz"), "energy", "saturated", "landed",
    # sensors (plant mode)
    "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "baro_pressure",
    "baro_temperature", "gps_lat", "gps_lon", "gps_alt", "gps_vn", "gps_ve", "gps_vd",
    # air: drag, wind, turbulence, ground effect
    "gust_x", "gust_y", "gust_z", "drag_x", "drag_y", "drag_z", "ground_effect_gain",
]


def _fmpy(*args, cwd):
    return subprocess.run([FMPY, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


@pytest.mark.slow
def test_simulate_with_no_options_exits_zero(quad_fmu, tmp_path):
    proc = _fmpy("simulate", str(quad_fmu), cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "[ERROR]" not in proc.stdout and "[FATAL]" not in proc.stdout


@pytest.mark.slow
def test_simulate_output_file_has_the_documented_columns(quad_fmu, tmp_path):
    out = tmp_path / "out.csv"
    proc = _fmpy("simulate", str(quad_fmu), "--output-file", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    header = out.read_text().splitlines()[0]
    columns = [c.strip('"') for c in header.split(",")]
    assert columns[0] == "time"
    assert sorted(columns[1:]) == sorted(OUTPUTS)
    data = np.genfromtxt(out, delimiter=",", names=True, deletechars="", dtype=None, encoding="utf-8")
    # DefaultExperiment: 0..10 s every 0.01 s; default inputs (mode 1, level) hold the hover.
    assert len(data) == 1001 and data["time"][-1] == 10.0
    for name in ("x", "y", "z", "phi", "theta", "psi"):
        assert np.all(np.abs(data[name]) < 1e-6), name
    hover = np.sqrt(0.468 * 9.81 / (4 * 2.98e-6))
    assert abs(data["omega1_out"][-1] - hover) < 1e-6 * hover
    assert abs(data["qw"][-1] - 1.0) < 1e-12
