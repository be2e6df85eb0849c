"""Fixtures for the FMU tests: an extracted quad.fmu and safe FMU logging for the session."""

from __future__ import annotations

import shutil

import fmuhost
import pytest
from fmpy import extract


@pytest.fixture(scope="session")
def quad_dir(quad_fmu):
    """quad.fmu extracted once; instances share it (as libraries loaded from one folder)."""
    path = extract(str(quad_fmu))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def quad(quad_fmu, quad_dir):
    """A fresh instance of quad.fmu, freed after the test."""
    instance = fmuhost.Quad(quad_fmu, name="quad", unzipdir=quad_dir)
    yield instance
    instance.free()
