"""quad_native.fmu's own tests: its fixtures (native_fmu, native_dir, native) are the session's,
in tests/conftest.py."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items):
    """Every test here needs quad_native.fmu compiled (about 8 s of CPU) or the generator: all are
    `slow`, so `pytest -m "not slow"` stays the fast inner loop; CI runs them."""
    here = str(__file__).rsplit("/", 1)[0]
    for item in items:
        if str(item.fspath).startswith(here):
            item.add_marker(pytest.mark.slow)
