"""Fixtures for the hardening tests (issue 12): one quad.fmu instance per test."""

from __future__ import annotations

import fmuhost
import pytest


@pytest.fixture
def quad(quad_fmu):
    """A fresh instance of quad.fmu (its own extraction), freed after the test."""
    instance = fmuhost.Quad(quad_fmu, name="hardened")
    yield instance
    instance.free()
