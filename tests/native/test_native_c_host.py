"""The C host of docs/c_host/ runs quad_native.fmu with nothing preloaded (no libpython, no
PYTHONPATH): a compiled FMU in a host that has never heard of Python."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmuhost import core_run

C_HOST = Path(__file__).resolve().parents[2] / "docs" / "c_host" / "c_host.c"


def build_c_host(folder: Path) -> Path:
    exe = folder / "c_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(C_HOST), "-ldl", "-I", str(headers)], check=True)
    return exe


def run_c_host(exe: Path, fmu: Path, folder: Path, steps: int = 500) -> subprocess.CompletedProcess:
    unzipped = folder / "unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipped)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(exe), str(unzipped), md.guid, md.coSimulation.modelIdentifier, str(vr["phi0"]), str(vr["z"]),
            str(vr["phi"]), str(steps)]
    return subprocess.run(args, env={"PATH": "/usr/bin:/bin"}, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_c_host_runs_native_fmu_without_python(native_fmu, tmp_path):
    exe = build_c_host(tmp_path)
    out = run_c_host(exe, native_fmu, tmp_path)
    assert out.returncode == 0, out.stderr
    line = next(s for s in out.stdout.splitlines() if s.startswith("t=5 "))
    z, phi = (float(part.split("=")[1]) for part in line.split()[1:3])
    expected = core_run({"phi0": 0.3}, 5.0, 0.01, ["z", "phi"])
    assert abs(z - expected["z"][-1]) < 1e-6 and abs(phi - expected["phi"][-1]) < 1e-6  # printed with 6 decimals
    assert abs(0.3 - phi) > 0.1  # the controller acted
    assert "terminated" in out.stderr and "freed" in out.stderr
    # the library needs libm and libc only
    libs = subprocess.run(["ldd", str(tmp_path / "unzipped/binaries/linux64/quad_native.so")], capture_output=True,
                          text=True).stdout if shutil.which("ldd") else ""
    assert "python" not in libs
