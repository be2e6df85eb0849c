"""quad_native's compiled libraries are kept by what made them: reused for the same inputs,
compiled again for any other, never kept from a failed compile."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from quadfmu.native.build import FMU_NAMES, build_native
from quadfmu.native.compiled import cc_identity, compiled
from quadfmu.native.platforms import NativeBuildError


def test_one_compile_per_set_of_inputs_and_none_kept_from_a_failure(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADFMU_CACHE", str(tmp_path / "cache"))
    runs = []

    def compile_to(path: Path) -> None:
        runs.append(path)
        path.write_bytes(f"library {len(runs)}".encode())

    def failing(path: Path) -> None:
        path.write_bytes(b"half a library")
        raise NativeBuildError("the compiler failed")

    compiled(("cc", "tag1", "gcc 12"), tmp_path / "a.so", compile_to)
    compiled(("cc", "tag1", "gcc 12"), tmp_path / "b.so", compile_to)
    assert len(runs) == 1 and (tmp_path / "b.so").read_bytes() == b"library 1"
    compiled(("cc", "tag1", "gcc 13"), tmp_path / "c.so", compile_to)  # another compiler
    compiled(("cc", "tag2", "gcc 12"), tmp_path / "d.so", compile_to)  # other sources
    assert len(runs) == 3 and (tmp_path / "d.so").read_bytes() == b"library 3"
    with pytest.raises(NativeBuildError):
        compiled(("cc", "tag3", "gcc 12"), tmp_path / "e.so", failing)
    compiled(("cc", "tag3", "gcc 12"), tmp_path / "e.so", compile_to)
    assert (tmp_path / "e.so").read_bytes() == b"library 4"
    assert len(list((tmp_path / "cache" / "compiled").iterdir())) == 4


def test_cc_identity_names_the_compiler_and_its_version():
    identity = cc_identity("cc")
    assert identity.startswith("/") and len(identity.split(" ", 1)[1]) > 3, identity


@pytest.mark.slow
def test_the_fmi3_build_reuses_the_fmi2_builds_library(native_fmu, fmu_cache, tmp_path):
    """native_fmu (FMI 2.0) was built into this session's cache; FMI 3.0 of the same sources compiles nothing."""
    folder = fmu_cache / "compiled"
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    fmi3 = build_native(tmp_path / FMU_NAMES[3], 3)
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} == before
    with zipfile.ZipFile(native_fmu) as two, zipfile.ZipFile(fmi3) as three:
        library = two.read("binaries/linux64/quad_native.so")
        assert library == three.read("binaries/x86_64-linux/quad_native.so")
    assert library in {p.read_bytes() for p in folder.iterdir()}
