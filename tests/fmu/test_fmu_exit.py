"""A process that ran quad.fmu exits cleanly: pythonfmu's exit-time use-after-free is repaired.

pythonfmu 0.7.0's ELF destructor `onLibraryUnload` resets the interpreter state's shared_ptr
after that shared_ptr's own destructor has freed it (quadfmu/fmu/exit_hook.py). It reaches
`finalizePythonInterpreter` through the PLT, so a preloaded library that defines that symbol
sees every call: with pythonfmu's binary as shipped it is called at exit, with quad.fmu's never.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmuhost import shipped_pythonfmu_binary

from quadfmu.fmu import exit_hook

PROBE_C = r"""
#include <unistd.h>
void finalizePythonInterpreter(void) {
    static const char said[] = "PROBE: finalizePythonInterpreter called\n";
    write(2, said, sizeof said - 1);
}
"""
RUN = """
import sys, fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=0.5, output=["z"])
print("ROWS", len(result))
"""


@pytest.fixture(scope="module")
def probe(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("needs a C compiler for the probe library")
    folder = tmp_path_factory.mktemp("probe")
    (folder / "probe.c").write_text(PROBE_C)
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(folder / "probe.so"), str(folder / "probe.c")],
                   check=True, timeout=60)
    return folder / "probe.so"


def _run_and_exit(fmu: Path, probe: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", RUN, str(fmu)], capture_output=True, text=True, timeout=120,
                          cwd=cwd, env={"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(probe)})


def _with_binary(fmu: Path, binary: bytes, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item, binary if exit_hook.is_linux_library(item.filename) else data)
    return dest


def test_the_shipped_binary_resets_freed_state_at_exit_and_quad_fmus_does_not(quad_fmu, probe, tmp_path):
    shipped_fmu = _with_binary(quad_fmu, shipped_pythonfmu_binary(), tmp_path / "shipped.fmu")
    shipped = _run_and_exit(shipped_fmu, probe, tmp_path)
    assert "ROWS 51" in shipped.stdout, shipped.stderr[-2000:]
    assert "finalizePythonInterpreter called" in shipped.stderr  # the probe sees the bug's call

    repaired = _run_and_exit(quad_fmu, probe, tmp_path)
    assert repaired.returncode == 0, repaired.stderr[-2000:]
    assert "ROWS 51" in repaired.stdout
    assert "finalizePythonInterpreter" not in repaired.stderr


def test_the_repair_changes_five_bytes_and_is_idempotent():
    shipped = shipped_pythonfmu_binary()
    repaired = exit_hook.without_exit_hook(shipped)
    changed = [i for i, (a, b) in enumerate(zip(shipped, repaired, strict=True)) if a != b]
    assert len(changed) == 5 and changed[-1] - changed[0] == 4
    assert repaired[changed[0] - 4:changed[0] + 1] == exit_hook.ENDBR64 + b"\xc3"
    assert exit_hook.without_exit_hook(repaired) == repaired


def test_an_unknown_binary_is_refused_with_the_reason():
    with pytest.raises(exit_hook.UnknownBinary, match="not a little-endian 64-bit ELF"):
        exit_hook.without_exit_hook(b"MZ\x90\x00" + bytes(200))
    elf_without_it = Path(sys.executable).resolve().read_bytes()
    with pytest.raises(exit_hook.UnknownBinary, match="no symbol"):
        exit_hook.without_exit_hook(elf_without_it)


@pytest.mark.parametrize("which", ["quad_fmu", "gateway_fmu"])
def test_every_fmu_the_builder_makes_carries_the_repaired_binary(which, request):
    fmu = request.getfixturevalue(which)
    with zipfile.ZipFile(fmu) as z:
        libraries = [n for n in z.namelist() if exit_hook.is_linux_library(n)]
        assert libraries
        for name in libraries:
            binary = z.read(name)
            assert binary != shipped_pythonfmu_binary()
            assert exit_hook.without_exit_hook(binary) == binary  # nothing left to repair
