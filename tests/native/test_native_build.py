"""quad_native.fmu as a file: the same interface as quad.fmu, valid, and rebuildable from its
own sources/ by fmpy's CMake path."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from page_commands import commands, words

from quadfmu.cli import main
from quadfmu.native.build import C_FILES

NATIVE_PAGE = Path(__file__).resolve().parents[2] / "docs" / "native.md"
PAPER = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0}


def _variables(md):
    return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.unit, v.start,
             v.description) for v in md.modelVariables]


def test_same_variables_units_and_experiment_as_quad_fmu(native_fmu, quad_fmu):
    native, python = read_model_description(str(native_fmu)), read_model_description(str(quad_fmu))
    assert _variables(native) == _variables(python)
    assert len(native.modelVariables) > 90
    de_n, de_p = native.defaultExperiment, python.defaultExperiment
    assert (de_n.startTime, de_n.stopTime, de_n.stepSize) == (de_p.startTime, de_p.stopTime, de_p.stepSize)
    assert [(u.name, repr(u.baseUnit)) for u in native.unitDefinitions] == \
           [(u.name, repr(u.baseUnit)) for u in python.unitDefinitions]
    assert [u.variable.name for u in native.outputs] == [u.variable.name for u in python.outputs]
    cs = native.coSimulation
    assert cs.modelIdentifier == "quad_native"
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.needsExecutionTool and python.coSimulation.needsExecutionTool
    assert native.guid != python.guid


def test_valid_and_carries_its_sources(native_fmu):
    assert validate_fmu(str(native_fmu)) == []
    md = read_model_description(str(native_fmu))
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert listed == list(C_FILES)
    with zipfile.ZipFile(native_fmu) as z:
        names = set(z.namelist())
        generated = z.read("sources/quad_model.c").decode()
    assert {f"sources/{f}" for f in listed} <= names
    assert f"binaries/{fmpy.platform}/quad_native{fmpy.sharedLibraryExtension}" in names
    assert {"sources/quad_model.h", "sources/vehicle.h", "sources/quad_guid.h", "sources/fmi2Functions.h",
            "documentation/index.html"} <= names
    assert "resources/" not in {n[:10] for n in names}  # no Python inside
    # the generated C names the core functions it traced
    for origin in ("integrators.rk4_kernel", "attitude_pid.attitude_control", "Vehicle.outputs",
                   "position_hold.position_setpoints", "dynamics_quat.normalise"):
        assert origin in generated, origin


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_rebuilt_from_the_fmu_alone_by_fmpy_runs_identically(native_fmu, tmp_path):
    from fmpy.build import build_platform_binary

    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(unzipped)
    shipped = simulate_dir(str(native_fmu))
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build")
    assert (unzipped / "binaries" / fmpy.platform / f"quad_native{fmpy.sharedLibraryExtension}").is_file()
    rebuilt = simulate_dir(str(unzipped))
    for name in ("x", "z", "phi", "theta", "psi", "omega1_out", "energy"):
        assert np.allclose(rebuilt[name], shipped[name], rtol=1e-12, atol=1e-12), name
    assert np.ptp(rebuilt["phi"]) > 0.5


def simulate_dir(path: str):
    return fmpy.simulate_fmu(path, stop_time=2.0, output_interval=0.01, start_values=PAPER,
                             output=["x", "z", "phi", "theta", "psi", "omega1_out", "energy"])


def test_cli_builds_it_as_the_page_says(tmp_path):
    """The page's `--host-only` line, as typed (its every-platform lines are test_native_platforms.py's)."""
    (command,) = [c for c in commands(NATIVE_PAGE) if words(c) == "quadfmu build --native --host-only"]
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    done = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "quad_native.fmu" in done.stdout
    with zipfile.ZipFile(tmp_path / "quad_native.fmu") as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == [f"binaries/{fmpy.platform}/quad_native.so"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quad_native.fmu"]


@pytest.mark.skipif(fmpy.platform != "linux64" or shutil.which("cc") is None, reason="cc on Linux")
def test_the_pages_compile_command_rebuilds_it_from_its_sources(native_fmu, tmp_path):
    """docs/native.md's `cc ...` line, as typed, in a folder holding the FMU's sources/."""
    (command,) = [c for c in commands(NATIVE_PAGE) if c.startswith("cc ")]
    assert all(f"sources/{name}" in command for name in C_FILES)
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(unzipped)
    shipped = simulate_dir(str(unzipped))
    binary = unzipped / "binaries" / fmpy.platform / f"quad_native{fmpy.sharedLibraryExtension}"
    binary.unlink()
    done = subprocess.run(command, shell=True, cwd=unzipped, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    shutil.move(unzipped / "quad_native.so", binary)
    rebuilt = simulate_dir(str(unzipped))
    for name in ("x", "z", "phi", "theta", "psi", "omega1_out", "energy"):
        assert np.array_equal(rebuilt[name], shipped[name]), name


def test_cli_names_a_missing_compiler(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc")
    monkeypatch.setenv("PATH", str(tmp_path))  # neither cc, gcc nor clang
    assert main(["build", "--native", "-o", str(tmp_path / "x.fmu")]) == 2
    assert "no C compiler" in capsys.readouterr().err
    assert not Path(tmp_path / "x.fmu").exists()
