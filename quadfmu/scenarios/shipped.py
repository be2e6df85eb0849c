"""Where the shipped scenario files are: package data, found with importlib.resources.

The repository keeps them in its top-level scenarios/ folder (data, edited without touching
code); setup.py installs that folder as the package data `quadfmu.scenarios.data`. A checkout
on sys.path without being installed has no such package, and reads the folder itself.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_dir() -> Path:
    """The folder holding NAME.toml, fmpy/NAME_in.csv, references/NAME_ref.csv and ground_station/."""
    installed = resources.files("quadfmu.scenarios") / "data"
    if installed.is_dir():
        return Path(str(installed))  # a wheel installs into a folder: a real path (fmpy needs one)
    return Path(__file__).resolve().parents[2] / "scenarios"  # a checkout run without installing
