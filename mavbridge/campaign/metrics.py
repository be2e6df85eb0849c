"""What a run is judged on: numbers from its true trajectory (the FMU's state), its plan and the
autopilot's estimate. Plain functions over arrays.

Truth is ENU from home (x east, y north, z up), as the FMU outputs it; plans and the autopilot's
LOCAL_POSITION_NED are NED. Every metric is named here, with its unit and which way is good.
"""

from __future__ import annotations

import math

import numpy as np

# name: (unit, description); all of them "smaller is better" but the booleans, which must be true.
METRICS = {
    "landing_error": ("m", "horizontal distance from where it came to rest to the planned landing point"),
    "cross_track_error": ("m", "largest horizontal distance from the planned path while airborne"),
    "mission_time": ("s", "simulated time from the mission's start to disarming"),
    "estimator_error": ("m", "largest distance between the autopilot's position estimate and the true position, "
                             "from arming to touchdown"),
    "failsafe": ("", "the autopilot announced a failsafe (STATUSTEXT)"),
    "disarmed_on_ground": ("", "the run ended disarmed and at rest on the ground"),
}
BOOLEAN = {"failsafe": False, "disarmed_on_ground": True}  # the value a passing run has by default


def distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Horizontal distance of each point (rows north, east) to the polyline `path` (rows north, east)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(path) == 1:
        return np.hypot(*(points - path[0]).T)
    best = np.full(len(points), np.inf)
    for a, b in zip(path[:-1], path[1:]):
        ab = b - a
        length2 = float(ab @ ab)
        s = np.zeros(len(points)) if length2 == 0 else np.clip((points - a) @ ab / length2, 0.0, 1.0)
        nearest = a + s[:, None] * ab
        best = np.minimum(best, np.hypot(*(points - nearest).T))
    return best


def cross_track_error(truth: dict, path: list[tuple[float, float, float]]) -> float:
    """Largest horizontal distance from the planned path over the samples above 0.5 m."""
    airborne = np.asarray(truth["z"]) > 0.5
    if not airborne.any():
        return math.nan
    points = np.column_stack([np.asarray(truth["y"])[airborne], np.asarray(truth["x"])[airborne]])
    return float(distance_to_path(points, np.array([(n, e) for n, e, _ in path])).max())


def landing_error(truth: dict, planned: tuple[float, float]) -> float:
    """Horizontal distance from the last true position to the planned landing point (north, east)."""
    if len(truth["x"]) == 0:
        return math.nan
    return float(math.hypot(truth["y"][-1] - planned[0], truth["x"][-1] - planned[1]))


def touchdown(truth: dict) -> float:
    """Simulated time of the first sample at rest on the ground after the vehicle was above 0.5 m (NaN: never)."""
    z, vz, t = (np.asarray(truth[k]) for k in ("z", "vz", "time"))
    up = np.flatnonzero(z > 0.5)
    if len(up) == 0:
        return math.nan
    down = np.flatnonzero((z[up[0]:] == 0.0) & (vz[up[0]:] == 0.0))
    return float(t[up[0] + down[0]]) if len(down) else math.nan


def estimator_error(truth: dict, estimate: np.ndarray, since: float = 0.0, until: float = math.inf) -> float:
    """Largest distance between the estimate (rows: time s, north, east, down, ...) and the truth
    interpolated at the estimate's times, from `since` to `until` (s of simulation time)."""
    if len(truth["time"]) < 2 or len(estimate) == 0:
        return math.nan
    t = np.asarray(truth["time"])
    e = np.asarray(estimate, dtype=float)
    e = e[(e[:, 0] >= max(since, t[0])) & (e[:, 0] <= min(until, t[-1]))]
    if len(e) == 0:
        return math.nan
    north, east, up = (np.interp(e[:, 0], t, np.asarray(truth[k])) for k in ("y", "x", "z"))
    return float(np.sqrt((e[:, 1] - north) ** 2 + (e[:, 2] - east) ** 2 + (e[:, 3] + up) ** 2).max())


def judge(metrics: dict, thresholds: dict) -> tuple[bool, list[str]]:
    """(passed, reasons it failed). A threshold of a numeric metric is its largest passing value; a
    missing (NaN) value fails; a boolean metric's threshold is the value it must have."""
    reasons = []
    for name, limit in thresholds.items():
        value = metrics.get(name)
        if name in BOOLEAN:
            if bool(value) != bool(limit):
                reasons.append(f"{name} is {bool(value)}")
        elif value is None or not math.isfinite(value):
            reasons.append(f"{name} not measured")
        elif value > limit:
            reasons.append(f"{name} {value:.3g} > {limit:g} {METRICS[name][0]}".rstrip())
    return not reasons, reasons
