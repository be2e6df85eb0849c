"""Packaging that pyproject.toml cannot say: the top-level scenarios/ folder ships as package data,
and a wheel built on Linux x86-64 carries a prebuilt quad_native binary.

The scenario files stay where a reader looks for them (scenarios/, data next to the code, not
inside it); the wheel installs them as quadfmu/scenarios/data/, found with importlib.resources
(quadfmu/scenarios/shipped.py). pyproject.toml's package discovery cannot add a package-dir
mapping, hence these lines.

The prebuilt binary: building a wheel on Linux x86-64 with a C compiler generates quad_native's C
and compiles it into quadfmu/native/prebuilt/ (quadfmu.native.build.write_prebuilt), so
`quadfmu build --native` works where the wheel is installed without a compiler. Such a wheel is
platform-specific (py3-none-linux_x86_64); without a compiler the wheel stays pure and says so.
"""

import os
import platform
import sys

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

try:
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:  # setuptools < 70.1
    from wheel.bdist_wheel import bdist_wheel

DATA = "quadfmu.scenarios.data"
HERE = os.path.dirname(os.path.abspath(__file__))


class BuildPyWithNative(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or (sys.platform, platform.machine()) != ("linux", "x86_64"):
            return
        sys.path.insert(0, HERE)
        try:
            from quadfmu.native.build import NativeBuildError, write_prebuilt

            tag = write_prebuilt(os.path.join(self.build_lib, "quadfmu", "native", "prebuilt"))
        except (ImportError, NativeBuildError) as error:
            print(f"quadfmu: the wheel carries no prebuilt quad_native ({error})", file=sys.stderr)
            return
        finally:
            sys.path.remove(HERE)
        self.distribution.native_prebuilt = True
        print(f"quadfmu: prebuilt quad_native for linux64 (sources {tag})")


class PlatformWheel(bdist_wheel):
    def get_tag(self):
        if getattr(self.distribution, "native_prebuilt", False):
            self.root_is_pure = False
            return "py3", "none", super().get_tag()[2]
        return super().get_tag()


setup(
    packages=[*find_packages(include=["quadfmu", "quadfmu.*", "mavbridge", "mavbridge.*"]), DATA],
    package_dir={DATA: "scenarios"},
    cmdclass={"build_py": BuildPyWithNative, "bdist_wheel": PlatformWheel},
)
