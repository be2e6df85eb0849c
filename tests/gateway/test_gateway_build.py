"""mavlink_gateway.fmu meets quad.fmu's validity bar; the build and cosim commands behave."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from mavbridge.gateway.variables import GATEWAY_COMMANDS, GATEWAY_STATE, GATEWAY_VARIABLES
from quadfmu.fmu.variables import QUAD_VARIABLES

REPO = Path(__file__).resolve().parents[2]


def test_gateway_fmu_is_valid_documented_and_wired_like_quad(gateway_fmu):
    assert validate_fmu(str(gateway_fmu)) == []
    md = read_model_description(str(gateway_fmu))
    units = {u.name for u in md.unitDefinitions}
    variables = {v.name: v for v in md.modelVariables}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    quad = {v.name: v for v in QUAD_VARIABLES}
    for name in GATEWAY_STATE:  # inputs mirror quad.fmu's outputs, same type and unit
        assert variables[name].causality == "input" and quad[name].causality == "output"
        assert variables[name].type == quad[name].type and variables[name].unit == quad[name].unit
    for name in GATEWAY_COMMANDS:  # outputs mirror quad.fmu's inputs
        assert variables[name].causality == "output" and quad[name].causality == "input"
        assert variables[name].type == quad[name].type and variables[name].unit == quad[name].unit
    with zipfile.ZipFile(gateway_fmu) as z:
        page = z.read("documentation/index.html").decode()
        names = z.namelist()
    assert all(f"<td>{v.name}</td>" in page for v in GATEWAY_VARIABLES)
    # it carries mavbridge's protocol modules, not the FMU host or the bridge loop
    assert any(n.endswith("/mavbridge/autopilot/core.py") for n in names)
    assert not any(n.endswith(("/mavbridge/hosting.py", "/mavbridge/bridge.py")) for n in names)


@pytest.mark.slow
def test_build_commands_write_the_fmus(tmp_path):
    run = [sys.executable, str(REPO / "build_fmu.py")]
    out = subprocess.run([*run, "--gateway", "-o", str(tmp_path / "g.fmu")], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert read_model_description(str(tmp_path / "g.fmu")).coSimulation.modelIdentifier == "mavlink_gateway"
    both = tmp_path / "both"
    both.mkdir()
    out = subprocess.run([sys.executable, "-m", "quadfmu.cli", "build", "--all", "-o", str(both)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in both.iterdir()) == ["mavlink_gateway.fmu", "quad.fmu"]
    out = subprocess.run([sys.executable, "-m", "quadfmu.cli", "build", "--all", "-o", str(tmp_path / "x.fmu")],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "give a folder" in out.stderr


@pytest.mark.slow
def test_cosim_command_names_bad_input(tmp_path):
    def cosim(*args):
        return subprocess.run([sys.executable, "-m", "quadfmu.cli", "cosim", *args], capture_output=True, text=True,
                              timeout=120)

    missing = cosim(str(tmp_path / "nothing.ssd"))
    assert missing.returncode == 2 and "no system structure" in missing.stderr
    broken = tmp_path / "broken.ssd"
    broken.write_text("<ssd:System")
    out = cosim(str(broken))
    assert out.returncode == 2 and "not valid XML" in out.stderr
    out = cosim(str(REPO / "scenarios" / "ground_station"), "--stop-time", "0.1", "--set", "nobody.x=1")
    assert out.returncode == 2 and "unknown instance 'nobody'" in out.stderr
    out = cosim(str(REPO / "scenarios" / "ground_station"), "--stop-time", "0.1", "--set", "quad.mass=1")
    assert out.returncode == 2 and "quad has no variable 'mass'" in out.stderr
    out = cosim(str(REPO / "scenarios" / "ground_station"), "--stop-time", "0.1", "--set", "quad.x=1")
    assert out.returncode == 2 and "quad.x is not a parameter or input" in out.stderr
    out = cosim(str(REPO / "scenarios" / "ground_station"), "--stop-time", "-1")
    assert out.returncode == 2 and "stop time" in out.stderr
    out = cosim(str(REPO / "scenarios" / "ground_station"), "--stop-time", "0.1", "--step", "nan")
    assert out.returncode == 2 and "step nan" in out.stderr and "Traceback" not in out.stderr


def test_an_fmu_carries_exactly_its_slaves_imports(tmp_path):
    """The file list is derived: a module the slave (or its imports) starts to import is carried. The
    slave travels in the package too (the entry-point script only imports it: no class leaked per
    instance, docs/robustness.md)."""
    from quadfmu.fmu.build import FmuSpec, imported_sources

    pkg = tmp_path / "demo"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "slave.py").write_text("from .sub import helper\nimport json\n")
    (pkg / "sub" / "helper.py").write_text("def late():\n    from ..extra import thing\n")
    (pkg / "extra.py").write_text("thing = 1\n")
    (pkg / "unused.py").write_text("")
    spec = FmuSpec("demo", "", (), pkg / "slave.py", "demo", packages=(("demo", pkg),))
    assert [dest for _, dest in imported_sources(spec)] == ["__init__.py", "extra.py", "slave.py",
                                                           "sub/__init__.py", "sub/helper.py"]


def test_gateway_fmu_files_are_the_gateway_slaves_imports(gateway_fmu):
    from mavbridge.gateway.build import gateway_spec
    from quadfmu.fmu.build import build_tag, imported_sources

    spec = gateway_spec()
    package = f"resources/_mavlink_gateway_{build_tag(spec)}/"
    with zipfile.ZipFile(gateway_fmu) as z:
        carried = sorted(n.removeprefix(package) for n in z.namelist() if n.startswith(package))
    assert carried == sorted(dest for _, dest in imported_sources(spec))
    assert "mavbridge/gateway/variables.py" in carried and "mavbridge/autopilot/core.py" in carried
