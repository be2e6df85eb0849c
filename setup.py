"""Packaging that pyproject.toml cannot say: the top-level scenarios/ folder ships as package data.

The scenario files stay where a reader looks for them (scenarios/, data next to the code, not
inside it); the wheel installs them as quadfmu/scenarios/data/, found with importlib.resources
(quadfmu/scenarios/shipped.py). pyproject.toml's package discovery cannot add a package-dir
mapping, hence these few lines; everything else is in pyproject.toml.
"""

from setuptools import find_packages, setup

DATA = "quadfmu.scenarios.data"

setup(
    packages=[*find_packages(include=["quadfmu", "quadfmu.*", "mavbridge", "mavbridge.*"]), DATA],
    package_dir={DATA: "scenarios"},
)
