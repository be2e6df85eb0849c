"""The sweep's FMU engine runs either FMU: quad_native.fmu gives quad.fmu's rows, its invalid
run included (refused at initialisation, with the parameter named)."""

from __future__ import annotations

import pytest
from borrowed import borrow

from quadfmu.scenarios import load_scenario
from quadfmu.scenarios.design import design
from quadfmu.scenarios.sweep import run_sweep

dask_client = borrow("conftest", folder="scenarios").dask_client


@pytest.mark.slow
def test_fmu_engine_accepts_either_fmu(dask_client, quad_fmu, native_fmu):
    scenario = load_scenario("takeoff_recovery").with_stop_time(1.0).with_overrides({"control_start_time": 0.25})
    runs = design(scenario, ["kp=6:10:2", "efficiency1=0.99:1:2", "phi0=-0.2:0:2"])
    runs.append({"kp": -1.0, "efficiency1": 1.0, "phi0": 0.0})
    python, native = (run_sweep(scenario, runs, engine="fmu", fmu=f, client=dask_client, progress=False,
                                deadline=180.0) for f in (quad_fmu, native_fmu))
    assert len(native.rows) == len(python.rows) == len(runs)
    for a, b in zip(python.rows, native.rows):
        assert a["status"] == b["status"], (a, b)
        if a["status"] != "ok":
            assert "kp=-1.0" in b["error"] and "must be >= 0" in b["error"], b["error"]
            continue
        for metric in ("passed", "max_tilt", "final_position_error", "settling_time"):
            assert b[metric] == a[metric], metric
    assert sum(r["status"] == "ok" for r in native.rows) == len(runs) - 1
