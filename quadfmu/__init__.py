"""quadfmu: a quadcopter FMU (FMI 2.0 Co-Simulation) from Coleman (2022), corrected."""

__version__ = "0.1.0"
