"""The co-simulation rules a host's calls must keep, as pure functions over numbers.

Every FMU of this model (quad.fmu in Python, quad_native.fmu's FMI 2.0 and 3.0 glue in C, which
reads these numbers and words from its generated header) refuses a step that does not continue
from the last communication point, one that ends after the stop time, and an experiment whose
stop time is before its start, with these reasons (docs/robustness.md).
"""

from __future__ import annotations

import math

# Communication points are compared with this relative slack (a host's t + dt rounds).
SLACK = 1e-9
START_NOT_FINITE = "start time {start} is not finite"
STOP_BEFORE_START = "stop time {stop:g} is before the start time {start:g}"
NOT_CONTINUING = "the communication point does not continue from the last one, t = {last:.9g}"
AFTER_STOP = "the step ends after the stop time {stop:.9g} set by fmi2SetupExperiment"
NOT_INITIALISED = "the instance is not initialised (fmi2ExitInitializationMode first)"
TERMINATED = "the instance is terminated (fmi2Reset or a new instance first)"


def experiment_refusal(start: float, stop: float | None) -> str:
    """Why an experiment from `start` to `stop` (None: open-ended) cannot run ("" if it can)."""
    if not math.isfinite(start):
        return START_NOT_FINITE.format(start=start)
    if stop is not None and not stop >= start:
        return STOP_BEFORE_START.format(stop=stop, start=start)
    return ""


def step_refusal(last: float, t: float, dt: float, stop: float | None) -> str:
    """Why a step from `t` by `dt` may not follow a last communication point `last`, in an
    experiment that stops at `stop` ("" if it may)."""
    slack = SLACK * max(1.0, abs(last), abs(dt))
    if not math.isfinite(t) or abs(t - last) > slack:
        return NOT_CONTINUING.format(last=last)
    if stop is not None and math.isfinite(dt) and t + dt > stop + slack:
        return AFTER_STOP.format(stop=stop)
    return ""

# How an FMU reports a refusal: the setup at initialisation, a tunable parameter change at the
# next step, a step the model could not take, a step the rules above refuse.
SETUP_FAULT = "invalid model setup: {error}"
PARAMETER_CHANGE = "rejected parameter change: {error}"
STEP_FAILED = "doStep at t = {t:.6g}: {error}"
STEP_REFUSED = "fmi2DoStep({t:.9g}, {dt:.9g}) refused: {why}"
