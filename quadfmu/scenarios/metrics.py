"""Numbers computed from a run's time series: derived quantities, check metrics, sweep summaries.

A result is anything indexable by variable name giving 1-D arrays (fmpy's structured array, or
a dict of arrays from the batch engine), with `time` first.
"""

from __future__ import annotations

import math

import numpy as np

from .spec import Scenario

# Sweep summaries: the attitude has settled when the tilt and every Euler-angle rate stay below these.
SETTLE_TILT = 0.02  # rad
SETTLE_RATE = 0.02  # rad/s


class MissingVariable(KeyError):
    """The result does not hold a variable a metric needs (e.g. the batch engine's state-only results)."""


def series(result, name: str, scenario: Scenario) -> np.ndarray:
    """A variable of the result, or a derived quantity (spec.DERIVED)."""
    names = result.dtype.names if hasattr(result, "dtype") else tuple(result)
    if name in names:
        return np.asarray(result[name], dtype=float)
    if name == "tilt":
        return tilt(series(result, "phi", scenario), series(result, "theta", scenario))
    if name == "horizontal_distance":
        x, y = series(result, "x", scenario), series(result, "y", scenario)
        return np.hypot(x - x[0], y - y[0])
    if name == "position_error":
        t = series(result, "time", scenario)
        x, y, z = (series(result, a, scenario) for a in "xyz")
        if _mode(scenario, t) == 2:
            target = [scenario.input_at(f"{a}_ref", t) for a in "xyz"]
        else:
            target = [np.full_like(t, v[0]) for v in (x, y, z)]
        return np.sqrt((x - target[0]) ** 2 + (y - target[1]) ** 2 + (z - target[2]) ** 2)
    raise MissingVariable(name)


def _mode(scenario: Scenario, t: np.ndarray) -> int:
    return int(scenario.input_at("mode", t[-1:])[0])


def tilt(phi, theta):
    """Angle between body z and inertial z: acos(cos(phi) cos(theta)) for ZYX Euler angles."""
    return np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))


def window(time: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    """Boolean mask of the samples in [start, end] (None: open end)."""
    eps = 1e-9 * max(1.0, float(time[-1]) if len(time) else 1.0)
    mask = np.ones(len(time), dtype=bool)
    if start is not None:
        mask &= time >= start - eps
    if end is not None:
        mask &= time <= end + eps
    return mask


def settling_time(time: np.ndarray, values: list[np.ndarray], tolerance, start: float = 0.0) -> float:
    """Time after `start` from which every |value| stays within its tolerance to the end (inf if never).

    `tolerance` is one number or one per value.
    """
    tolerance = np.broadcast_to(np.asarray(tolerance, dtype=float), (len(values),))
    mask = window(time, start, None)
    t = time[mask]
    if len(t) == 0:
        return math.nan
    outside = np.zeros(len(t), dtype=bool)
    for v, tol in zip(values, tolerance):
        v = np.asarray(v, dtype=float)[mask]
        outside |= ~(np.abs(v) <= tol)  # NaN counts as outside
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    if last == len(t) - 1:
        return math.inf
    return float(t[last + 1] - start)


def metric(result, scenario: Scenario, name: str, variables, start=None, end=None, tolerance=None) -> float:
    """One check metric (spec.METRICS) over the window [start, end]."""
    time = series(result, "time", scenario)
    data = [series(result, v, scenario) for v in variables]
    if name == "settling_time":
        upto = window(time, None, end)
        return settling_time(time[upto], [d[upto] for d in data], tolerance, start or 0.0)
    mask = window(time, start, end)
    if not mask.any():
        return math.nan
    values = [d[mask] for d in data]
    if name == "final":
        return float(values[0][-1])
    if name == "max":
        return float(np.max(values[0]))
    if name == "min":
        return float(np.min(values[0]))
    if name == "max_abs":
        return float(max(np.max(np.abs(v)) for v in values))
    if name == "min_step":
        return float(np.min(np.diff(values[0]))) if len(values[0]) > 1 else math.nan
    raise ValueError(f"unknown metric {name!r}")


def control_start(scenario: Scenario) -> float:
    """When the controller takes over (0 in open loop, mode 0: then settling is of the free motion)."""
    t = np.array([scenario.stop_time])
    if _mode(scenario, t) == 0:
        return 0.0
    return float(scenario.parameter("control_start_time"))


def summary(result, scenario: Scenario) -> dict[str, float]:
    """Per-run sweep metrics: max tilt, attitude settling time after control start, final position error."""
    time = series(result, "time", scenario)
    tilts = series(result, "tilt", scenario)
    rates = [series(result, n, scenario) for n in ("dphi", "dtheta", "dpsi")]
    return {
        "max_tilt": float(np.max(tilts)),
        "settling_time": settling_time(time, [tilts, *rates], [SETTLE_TILT] + [SETTLE_RATE] * 3,
                                       control_start(scenario)),
        "final_position_error": float(series(result, "position_error", scenario)[-1]),
        "final_time": float(time[-1]),
    }
