"""Memory stays flat under repetition: 2,000 instantiate/step/free cycles of each FMU grow a
fresh process by less than 5 MB.

pythonfmu 0.7.0 re-executes an FMU's entry-point script at every fmi2Instantiate and keeps what
it defines; 2,000 cycles of quad.fmu grew the process by about 53 MB. The builder's entry point
now defines nothing (build.entry_point_script).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CYCLES = 2000
LIMIT_MB = 5.0
PROBE = Path(__file__).with_name("instance_cycles.py")


def growth_mb(fmu: Path, cycles: int) -> float:
    done = subprocess.run([sys.executable, str(PROBE), str(fmu), str(cycles)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return float(done.stdout.split()[-1])


@pytest.mark.slow
def test_model_fmu_instances_do_not_leak(any_fmu):
    grown = growth_mb(any_fmu, CYCLES)
    print(f"{any_fmu.name}: {CYCLES} instantiate/free cycles grew RSS by {grown:.2f} MB")
    assert grown < LIMIT_MB


@pytest.mark.slow
def test_gateway_fmu_instances_do_not_leak(gateway_fmu):
    grown = growth_mb(gateway_fmu, CYCLES)
    print(f"mavlink_gateway.fmu: {CYCLES} instantiate/free cycles grew RSS by {grown:.2f} MB")
    assert grown < LIMIT_MB


def test_entry_point_defines_no_class(quad_fmu):
    """What pythonfmu re-executes at each instantiation only imports the slave class."""
    import zipfile

    with zipfile.ZipFile(quad_fmu) as z:
        module = z.read("resources/slavemodule.txt").decode().strip()
        script = z.read(f"resources/{module}.py").decode()
    assert "\nclass " not in script and "import QuadSlave" in script
