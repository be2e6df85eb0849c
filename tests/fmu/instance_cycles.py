"""Instantiate, initialise, step, terminate and free one FMU N times in a fresh process; print
the growth of its resident memory in MB (after a warm-up). Used by test_memory.py.

    python instance_cycles.py FMU N
"""

from __future__ import annotations

import gc
import os
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

WARM_UP = 20


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def main(fmu: str, cycles: int) -> float:
    folder = extract(fmu)
    md = read_model_description(folder)

    def cycle() -> None:
        slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="cycle")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.004)
        slave.terminate()
        slave.freeInstance()

    for _ in range(WARM_UP):
        cycle()
    gc.collect()
    before = rss_mb()
    for _ in range(cycles):
        cycle()
    gc.collect()
    return rss_mb() - before


if __name__ == "__main__":
    print(f"{main(sys.argv[1], int(sys.argv[2])):.3f}")
