"""What the built-in autopilot and the FMU host exchange, so that neither imports the other.

The autopilot (and the gateway FMU) fill FMU_INPUTS and read FmuParameter lists; the host
(hosting.py) sets those inputs on quad.fmu, reports its parameters and answers each change
with a ParamResult. Plain data: this module imports nothing of mavbridge or fmpy.
"""

from __future__ import annotations

from dataclasses import dataclass

# The FMU inputs a MAVLink vehicle drives: the autopilot's setpoints fill them, the host sets them.
FMU_INPUTS = ("mode", "omega1", "omega2", "omega3", "omega4", "phi_ref", "theta_ref", "psi_ref",
              "thrust_ref", "x_ref", "y_ref", "z_ref")


@dataclass(frozen=True)
class FmuParameter:
    """One FMU parameter as the host reports it."""

    name: str
    type: str  # Real | Integer | Boolean
    tunable: bool
    value: float
    unit: str | None = None
    description: str = ""


@dataclass(frozen=True)
class ParamResult:
    """The host's verdict on one parameter change."""

    name: str  # FMU name
    accepted: bool
    value: float  # the value the FMU runs with now
    reason: str = ""
