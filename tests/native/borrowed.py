"""Tests, case tables and fixtures of the other test folders, reused for quad_native.fmu.

Loaded by path under private names (a plain `import` would depend on which folder pytest put
first on sys.path), so both FMUs face the same tables and tests, written once."""

from __future__ import annotations


def borrow(name: str, folder: str = "fmu"):
    """The module tests/<folder>/<name>.py."""
    import importlib.util
    import sys
    from pathlib import Path

    key = f"_native_uses_{folder}_{name}"
    if key not in sys.modules:
        path = Path(__file__).resolve().parent.parent / folder / f"{name}.py"
        spec = importlib.util.spec_from_file_location(key, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]
