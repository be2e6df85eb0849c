"""Fixtures for quad_native.fmu: built once per session from the working tree, extracted once."""

from __future__ import annotations

import shutil

import fmuhost
import pytest
from fmpy import extract

from quadfmu.native.build import build_native, compiler


def pytest_collection_modifyitems(items):
    """Every test here needs quad_native.fmu compiled (about 8 s of CPU) or the generator: all are
    `slow`, so `pytest -m "not slow"` stays the fast inner loop; CI runs them."""
    here = str(__file__).rsplit("/", 1)[0]
    for item in items:
        if str(item.fspath).startswith(here):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    try:
        compiler()
    except RuntimeError as error:
        pytest.skip(str(error))
    return build_native(tmp_path_factory.mktemp("native") / "quad_native.fmu")


@pytest.fixture(scope="session")
def native_dir(native_fmu):
    path = extract(str(native_fmu))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def native(native_fmu, native_dir):
    """A fresh instance of quad_native.fmu, freed after the test."""
    instance = fmuhost.Quad(native_fmu, name="quad_native", unzipdir=native_dir)
    yield instance
    instance.free()

