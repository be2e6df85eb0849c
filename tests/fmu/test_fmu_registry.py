"""One registry of FMUs (quadfmu.registry): what this installation builds, from where hosts take them,
and which FMU a flight host flies by default: quad_native.fmu where a C compiler is, quad.fmu otherwise."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from mavbridge_gcs import free_port

from quadfmu.cli import main
from quadfmu.fmu.cache import cached_path
from quadfmu.registry import QUAD, QUAD_NATIVE, cached_fmu, can_provide, default_vehicle_fmu, fmu_kind, fmu_kinds


@pytest.fixture
def no_compiler(monkeypatch, tmp_path, quad_fmu):
    """A PATH without any C compiler and no $CC, and a user cache holding quad.fmu alone: what a
    machine without a compiler looks like to the builder (whatever this session's cache holds)."""
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("QUADFMU_CACHE", str(tmp_path / "cache"))
    cached_path(QUAD, fmu_kind(QUAD).tag()).parent.mkdir()
    shutil.copyfile(quad_fmu, cached_path(QUAD, fmu_kind(QUAD).tag()))
    return {**os.environ}


def test_the_registry_knows_the_three_fmus():
    kinds = fmu_kinds()
    assert {QUAD, QUAD_NATIVE, "mavlink_gateway"} <= set(kinds)
    assert all(kind.file_name == f"{name}.fmu" for name, kind in kinds.items())
    with pytest.raises(KeyError, match="no FMU named 'quad_nativ' is installed .*quad_native"):
        fmu_kind("quad_nativ")


def test_without_a_compiler_native_is_refused_with_the_reason_and_quad_is_flown(no_compiler, quad_fmu):
    assert "no C compiler" in can_provide(QUAD_NATIVE)
    with pytest.raises(RuntimeError, match="quad_native.fmu cannot be built here: no C compiler"):
        cached_fmu(QUAD_NATIVE)
    path, line = default_vehicle_fmu()
    assert zipfile.ZipFile(path).read("modelDescription.xml").count(b'modelIdentifier="quad"') >= 1
    assert line.startswith("flying quad.fmu (quad_native.fmu cannot be built here: no C compiler")


def test_quadfmu_run_native_without_a_compiler_is_bad_input(no_compiler, capsys):
    assert main(["run", "hover", "--native"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--native" in err and "no C compiler" in err, err


def test_native_and_an_fmu_file_together_are_bad_input(quad_fmu, capsys):
    assert main(["run", "hover", "--native", "--fmu", str(quad_fmu)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--native" in err and str(quad_fmu) in err, err


def _mavbridge(env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mavbridge", "--duration", "0.2", "--speed", "0",
                           "--out", f"udpout:127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=300,
                          env={k: v for k, v in env.items() if k != "QUADFMU_FMU"}, cwd=cwd)


@pytest.mark.slow
def test_mavbridge_flies_quad_fmu_where_no_compiler_is_and_says_so(no_compiler, quad_fmu, tmp_path):
    r = _mavbridge(no_compiler, tmp_path)
    assert r.returncode == 0, r.stderr
    (said,) = [line for line in r.stderr.splitlines() if "flying" in line]
    assert said.startswith("mavbridge: flying quad.fmu (quad_native.fmu cannot be built here: no C compiler"), said
    assert f"quad.fmu: {cached_path(QUAD, fmu_kind(QUAD).tag())}" in r.stderr


@pytest.mark.slow
def test_mavbridge_flies_quad_native_where_a_compiler_is_and_says_so(tmp_path):
    if can_provide(QUAD_NATIVE):
        pytest.skip(can_provide(QUAD_NATIVE))
    r = _mavbridge(dict(os.environ), tmp_path)
    assert r.returncode == 0, r.stderr
    (said,) = [line for line in r.stderr.splitlines() if "flying" in line]
    assert said == "mavbridge: flying quad_native.fmu (the model compiled to C; --fmu for another)"
    native = cached_path(QUAD_NATIVE, fmu_kind(QUAD_NATIVE).tag())
    assert native.is_file() and str(native) in r.stderr
    assert b'modelIdentifier="quad_native"' in zipfile.ZipFile(native).read("modelDescription.xml")


@pytest.mark.slow
def test_quadfmu_run_native_runs_the_scenario_on_quad_native(tmp_path, capsys):
    if can_provide(QUAD_NATIVE):
        pytest.skip(can_provide(QUAD_NATIVE))
    out = tmp_path / "hover.csv"
    assert main(["run", "hover", "--native", "--output", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "PASS" in printed and out.is_file()
    assert cached_path(QUAD_NATIVE, fmu_kind(QUAD_NATIVE).tag()).is_file()
