"""Fixtures for quad_native.fmu: built once per session from the working tree, extracted once."""

from __future__ import annotations

import fmuhost
import pytest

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
    with fmuhost.extracted(native_fmu) as path:
        yield path


@pytest.fixture
def native(native_fmu, native_dir):
    """A fresh instance of quad_native.fmu, freed after the test."""
    with fmuhost.instance(native_fmu, native_dir, "quad_native") as q:
        yield q
