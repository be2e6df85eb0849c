"""libcosim hosts quad_native.fmu through `quadfmu cosim`: side by side with quad.fmu in one SSP
system (same final values), and in the ground-station system in place of quad.fmu."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from mavbridge_gcs import free_port

pytest.importorskip("libcosimpy")
from quadfmu.cli import main
from quadfmu.cosim import run_system

REPO = Path(__file__).resolve().parents[2]
GROUND_STATION = REPO / "scenarios" / "ground_station" / "SystemStructure.ssd"
SIDE_BY_SIDE = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription name="side_by_side" version="1.0"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
  <ssd:System name="side_by_side">
    <ssd:Elements>
      <ssd:Component name="python" source="{python}"/>
      <ssd:Component name="native" source="{native}"/>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.01"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""
START = {"phi0": "-0.8", "theta0": "-0.28", "dphi0": "-0.6", "dtheta0": "-2.4", "dpsi0": "3.0", "theta_ref": "0.2",
         "mode": "2", "z_ref": "1.5", "formulation": "2"}


def test_side_by_side_with_quad_fmu_on_libcosim(quad_fmu, native_fmu, tmp_path, capsys):
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(SIDE_BY_SIDE.format(python=quad_fmu, native=native_fmu))
    assignments = [f"{who}.{k}={v}" for who in ("python", "native") for k, v in START.items()]
    run = run_system(ssd, 4.0, None, False, assignments)
    assert run.time == pytest.approx(4.0)
    python, native = run.values["python"], run.values["native"]
    assert set(python) == set(native)
    for name, value in python.items():
        other = native[name]
        assert other == value or (isinstance(value, float) and math.isnan(value) and math.isnan(other)), name
    assert abs(native["z"] - 1.5) < 0.2 and native["z"] != 0.0
    # and through the command line
    args = ["cosim", str(ssd), "--stop-time", "1", "--show", "z,phi,landed"]
    assert main([*args, *(a for s in assignments for a in ("--set", s))]) == 0
    out = capsys.readouterr().out
    python_line = next(s for s in out.splitlines() if s.startswith("python:"))
    assert python_line.replace("python:", "native:") in out.splitlines()


def test_ground_station_system_runs_with_the_native_quad(native_fmu, gateway_fmu, tmp_path):
    text = GROUND_STATION.read_text().replace('source="quad.fmu"', f'source="{native_fmu}"')
    text = text.replace('source="mavlink_gateway.fmu"', f'source="{gateway_fmu}"')
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(text)
    run = run_system(ssd, 2.0, None, False, [f"gateway.links=udpout:127.0.0.1:{free_port()}"])
    quad = run.values["quad"]
    assert quad["landed"] and quad["z"] == 0.0 and quad["psi"] == pytest.approx(math.pi / 2)
    assert run.values["gateway"]["armed"] is False or run.values["gateway"]["armed"] == 0
