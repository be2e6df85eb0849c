"""quad.fmu is self-contained: it runs where quadfmu is not installed, and next to an installed
quadfmu it uses its own private copy of the model code (slave module quad_<tag>, vendored
package _quad_<tag>), never the installed one."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmuhost import core_run, max_deviation, simulate

import quadfmu.core.vehicle

REPO = Path(quadfmu.__file__).resolve().parent.parent
SITE_PACKAGES = Path(fmpy.__file__).resolve().parent.parent
START = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0, "psi_ref": 0.2}
NAMES = ["x", "y", "z", "phi", "theta", "psi", "p", "q", "r", "omega1_out", "energy"]

# Runs under `python -I -S`: no PYTHON* variables, no user site, no cwd on sys.path, and no
# .pth files processed, so the editable install of quadfmu is not active. site-packages is then
# added by hand for fmpy and numpy.
CLEAN = """
import json, sys
sys.path.append(sys.argv[1])
try:
    import quadfmu
except ImportError:
    pass
else:
    raise SystemExit("quadfmu is importable: " + str(quadfmu.__file__))
import fmpy
start, names = json.loads(sys.argv[3]), json.loads(sys.argv[4])
res = fmpy.simulate_fmu(sys.argv[2], stop_time=2.0, output_interval=0.01, start_values=start, output=names)
files = {m: getattr(mod, "__file__", None) for m, mod in sys.modules.items()}
print(json.dumps({"final": {n: float(res[n][-1]) for n in names}, "rows": len(res),
                  "fmu_modules": sorted(m for m in files if m.startswith(("quad_", "_quad_"))),
                  "files": [f for f in files.values() if f]}))
"""


def _tag(fmu) -> str:
    return read_model_description(str(fmu)).version


@pytest.mark.slow
def test_runs_without_quadfmu_installed(quad_fmu, tmp_path):
    proc = subprocess.run([sys.executable, "-I", "-S", "-c", CLEAN, str(SITE_PACKAGES), str(quad_fmu),
                           json.dumps(START), json.dumps(NAMES)],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path, env={"PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    tag = _tag(quad_fmu)
    assert report["rows"] == 201
    assert f"quad_{tag}" in report["fmu_modules"] and f"_quad_{tag}.core.vehicle" in report["fmu_modules"]
    from_repo = [f for f in report["files"]
                 if Path(f).resolve().is_relative_to(REPO) and not Path(f).resolve().is_relative_to(SITE_PACKAGES)]
    assert not from_repo, f"loaded from the repository: {from_repo[:5]}"
    core = core_run(START, 2.0, 0.01, NAMES)
    for name in NAMES:
        assert abs(report["final"][name] - core[name][-1]) <= 1e-12 * max(1.0, abs(core[name][-1])), name


def test_uses_its_private_copy_next_to_an_installed_quadfmu(quad_fmu, monkeypatch):
    assert "quadfmu.core" in sys.modules  # the installed package is imported first
    reference = core_run(START, 2.0, 0.01, NAMES)

    def sabotaged(*args, **kwargs):
        raise AssertionError("the FMU called the installed quadfmu")

    monkeypatch.setattr(quadfmu.core.vehicle.Vehicle, "advance", sabotaged)
    result = simulate(quad_fmu, stop_time=2.0, output_interval=0.01, start_values=START, output=NAMES)
    monkeypatch.undo()
    assert len(result) == 201
    assert max_deviation({n: result[n] for n in NAMES}, reference, NAMES) <= 1e-12

    tag = _tag(quad_fmu)
    entry_point = sys.modules[f"quad_{tag}"]
    slave_module = sys.modules[f"_quad_{tag}.fmu.slave"]
    private = sys.modules[f"_quad_{tag}.core.vehicle"]
    assert entry_point.__name__.startswith("quad_") and private.__name__.startswith("_quad_")
    assert entry_point.QuadSlave is slave_module.QuadSlave
    assert slave_module.Vehicle is private.Vehicle
    assert private.Vehicle is not quadfmu.core.vehicle.Vehicle
    for module in (entry_point, slave_module, private, sys.modules[f"_quad_{tag}.fmu.adapter"]):
        path = Path(module.__file__).resolve()
        assert not path.is_relative_to(REPO), path
        resources = path.parent if path.parent.name == "resources" else path.parent.parent.parent
        assert resources.name == "resources", path  # inside the folder the host extracted the FMU to
    installed = [m for m in sys.modules if m == "quadfmu" or m.startswith("quadfmu.")]
    assert all(not m.startswith(("quad_", "_quad_")) for m in installed)


def test_fmu_bundles_what_it_imports(quad_fmu):
    """Besides the model code, the FMU ships its own pythonfmu: the host needs no pythonfmu installed."""
    with zipfile.ZipFile(quad_fmu) as z:
        names = z.namelist()
    tag = _tag(quad_fmu)
    assert "resources/pythonfmu/__init__.py" in names
    assert f"resources/quad_{tag}.py" in names and f"resources/_quad_{tag}/core/vehicle.py" in names
    assert not [n for n in names if "__pycache__" in n or n.startswith("resources/quadfmu/")]
