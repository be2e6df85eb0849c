"""The build backend: setuptools', plus what a wheel needs to carry a prebuilt quad_native binary.

Building a wheel (not an editable install, not an sdist) generates quad_native's C from the
core and compiles it (setup.py), so the build environment needs what the generator imports:
numpy and pymap3d (the core), fmpy (the FMI headers). Everything else is setuptools.build_meta.
"""

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403 - the PEP 517 hooks this backend does not change

GENERATOR_REQUIRES = ["numpy>=1.26", "pymap3d>=3.1", "fmpy>=0.3.20,<0.4"]


def get_requires_for_build_wheel(config_settings=None):
    return [*_setuptools.get_requires_for_build_wheel(config_settings), *GENERATOR_REQUIRES]
