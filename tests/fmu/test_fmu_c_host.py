"""A non-Python FMI host: a small C program (docs/c_host/c_host.c) runs quad.fmu.

pythonfmu's binary is not linked against libpython, so the host preloads it (LD_PRELOAD); the
FMU needs nothing else (its code, pythonfmu included, is in resources/; numpy is not needed).
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle

pytestmark = pytest.mark.slow  # real time, subprocesses or clusters: outside `-m "not slow"`

C_HOST = Path(__file__).resolve().parents[2] / "docs" / "c_host" / "c_host.c"


def libpython() -> Path | None:
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    for folder in (sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LIBPL")):
        if folder and (name.endswith(".so") or ".so." in name):
            candidate = Path(folder) / name
            if candidate.exists():
                return candidate
    return None


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_c_host_runs_quad_fmu_like_the_core(quad_fmu, tmp_path):
    lib = libpython()
    if lib is None:
        pytest.skip(f"this Python ({sys.executable}) has no shared libpython to preload")
    import fmpy

    exe = tmp_path / "c_host"
    subprocess.run(["gcc", "-O1", "-o", str(exe), str(C_HOST), "-ldl",
                    "-I", str(Path(fmpy.__file__).parent / "c-code")], check=True)
    unzipped = tmp_path / "quad"
    with zipfile.ZipFile(quad_fmu) as z:
        z.extractall(unzipped)
    md = read_model_description(str(quad_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    env = {"LD_PRELOAD": str(lib), "PATH": os.environ.get("PATH", "")}  # no PYTHONPATH: stdlib only
    out = subprocess.run([str(exe), str(unzipped), md.guid, "quad", str(vr["phi0"]), str(vr["z"]), str(vr["phi"])],
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = [s for s in out.stdout.splitlines() if s.startswith("t=5")][0]
    z, phi = (float(part.split("=")[1]) for part in line.split()[1:3])
    vehicle = Vehicle(Params(), InitialConditions(euler=(0.3, 0.0, 0.0)))
    for _ in range(500):
        vehicle.advance(Inputs(mode=1), 0.01)
    expected = vehicle.outputs()
    assert abs(z - expected["z"]) < 1e-6 and abs(phi - expected["phi"]) < 1e-6  # printed with 6 decimals
