"""The sweep's batch engine: many runs of one scenario at once through the vectorised core.

quadfmu.core.simulate.simulate_batch steps N vehicles together with the same formulas the FMU
uses; its on_step hook records the state at every output point, so each run gets the same
summary metrics and check as an FMU run (on the state variables x .. dpsi and the derived
tilt and distances). It takes constant inputs only (no input tables), fixed-step Euler or
RK4, and the same formulation, integrator, h and ground_contact within one simulate_batch
call (runs are grouped by them). Runs the FMU would refuse fail here with the same reason.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import fields

import numpy as np

from ..core import InitialConditions, Inputs, Params, QuadError, Vehicle
from ..core.dynamics_el import STATE_NAMES
from ..core.params import SINGULARITY_COS
from ..core.simulate import simulate_batch
from ..core.vehicle import MAX_POSITION, MAX_RATE, MAX_SPEED
from ..fmu.variables import INITIAL_NAMES
from .records import failed_row, ok_row
from .spec import Scenario, ScenarioError

ENGINE = "batch"
_GROUP = ("formulation", "integrator", "h", "ground_contact")


def _prepare(scenario: Scenario, overrides: dict):
    """(params, initial state, inputs, control start) of one run, validated as the FMU validates them."""
    spec = scenario.with_overrides(overrides, source="--vary")
    params = Params(**{f.name: spec.parameter(f.name) for f in fields(Params)})
    v = [float(spec.parameter(n)) for n in INITIAL_NAMES]
    initial = InitialConditions(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), tuple(v[9:12]))
    control_start = float(spec.parameter("control_start_time"))
    Vehicle(params, initial, control_start)  # raises what the FMU's initialisation would
    get = lambda n: spec.input_at(n, np.array([0.0]))[0]  # noqa: E731 - constant inputs
    inputs = Inputs(
        mode=int(get("mode")),
        omega=tuple(float(get(f"omega{i}")) for i in range(1, 5)),
        eta_ref=(float(get("phi_ref")), float(get("theta_ref")), float(get("psi_ref"))),
        thrust_ref=float(get("thrust_ref")),
        position_ref=(float(get("x_ref")), float(get("y_ref")), float(get("z_ref"))),
        efficiency=tuple(float(get(f"efficiency{i}")) for i in range(1, 5)),
        wind=tuple(float(get(f"wind_{a}")) for a in "xyz"),
    )
    inputs.validate()
    return spec, params, initial, inputs, control_start


def run_batch(scenario: Scenario, runs: list[tuple[int, dict]]) -> list[dict]:
    """Rows for (index, overrides) runs of the scenario, all through simulate_batch."""
    t0 = _time.perf_counter()
    rows: dict[int, dict] = {}
    if scenario.table:
        reason = (f"the batch engine takes constant inputs only; scenario '{scenario.name}' has an input table "
                  f"({', '.join(scenario.table_inputs)}): use --engine fmu")
        return [failed_row(i, o, ENGINE, reason) for i, o in runs]
    groups: dict[tuple, list] = {}
    for index, overrides in runs:
        try:
            prepared = _prepare(scenario, overrides)
        except (QuadError, ScenarioError) as error:
            rows[index] = failed_row(index, overrides, ENGINE, f"invalid model setup: {error}", 0.0, 0.0)
            continue
        params = prepared[1]
        if params.integrator not in (1, 3):
            rows[index] = failed_row(index, overrides, ENGINE, f"the batch engine supports integrator 1 (Euler) and "
                                                               f"3 (RK4), not {params.integrator}: use --engine fmu")
            continue
        groups.setdefault(tuple(getattr(params, g) for g in _GROUP), []).append((index, overrides, prepared))
    for members in groups.values():
        for index, row in _run_group(scenario, members).items():
            rows[index] = row
    wall = (_time.perf_counter() - t0) / max(1, len(runs))
    for row in rows.values():
        if math.isnan(row["wall_time"]) or row["status"] == "ok":
            row["wall_time"] = wall
    return [rows[i] for i, _ in runs]


def _run_group(scenario: Scenario, members: list) -> dict[int, dict]:
    params = [m[2][1] for m in members]
    h = params[0].h
    ratio = scenario.output_interval / h
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > 1e-9 * ratio:
        reason = f"the batch engine needs output_interval ({scenario.output_interval:g}) a multiple of h ({h:g})"
        return {i: failed_row(i, o, ENGINE, reason) for i, o, _ in members}
    n = len(members)
    initial = np.array([m[2][2].el_state() for m in members], dtype=float).T  # (12, n)
    ins = [m[2][3] for m in members]
    inputs = {
        "mode": np.array([u.mode for u in ins], dtype=float),
        "omega": np.array([u.omega for u in ins], dtype=float).T,
        "eta_ref": np.array([u.eta_ref for u in ins], dtype=float).T,
        "thrust_ref": np.array([u.thrust_ref for u in ins], dtype=float),
        "position_ref": np.array([u.position_ref for u in ins], dtype=float).T,
        "efficiency": np.array([u.efficiency for u in ins], dtype=float).T,
        "wind": np.array([u.wind for u in ins], dtype=float).T,
    }
    control_start = np.array([m[2][4] for m in members], dtype=float)
    # fmpy's grid: every output_interval, plus the stop time when it falls between two of them
    samples = math.ceil(scenario.stop_time / scenario.output_interval * (1.0 - 1e-9))
    record = np.full((samples + 1, len(STATE_NAMES), n), np.nan)
    times = np.full(samples + 1, np.nan)
    record[0], times[0] = initial, 0.0
    count = [0, 0]  # internal steps taken, samples stored

    def on_step(t: float, state) -> None:
        count[0] += 1
        last = abs(t - scenario.stop_time) <= 1e-9 * scenario.stop_time
        if count[0] % k == 0 or last:
            j = min(count[1] + 1, samples)
            if j > count[1]:
                record[j] = np.asarray(state)
                # fmpy's output grid (the batch's own t sums h and drifts by round-off)
                times[j] = scenario.stop_time if last else j * scenario.output_interval
                count[1] = j

    with np.errstate(all="ignore"):
        simulate_batch(params, initial, inputs, scenario.stop_time, control_start, on_step=on_step)
    used = count[1] + 1
    times = times[:used]
    out = {}
    for j, (index, overrides, prepared) in enumerate(members):
        spec = prepared[0]
        result = {"time": times, **{name: record[:used, r, j] for r, name in enumerate(STATE_NAMES)}}
        problem, when = _fault(result, params[j].formulation)
        if problem:
            final = float(times[max(0, when - 1)])
            out[index] = failed_row(index, overrides, ENGINE, f"at t = {float(times[when]):.6g}: {problem}",
                                    final_time=final)
            continue
        out[index] = ok_row(index, overrides, result, spec, ENGINE, math.nan)
    return out


def _fault(result: dict, formulation: int) -> tuple[str, int]:
    """What the FMU would have stopped on (divergence, gimbal lock), and the first sample showing it."""
    pos = np.max(np.abs([result[n] for n in ("x", "y", "z")]), axis=0)
    vel = np.max(np.abs([result[n] for n in ("vx", "vy", "vz")]), axis=0)
    rate = np.max(np.abs([result[n] for n in ("dphi", "dtheta", "dpsi")]), axis=0)
    finite = np.all(np.isfinite([result[n] for n in STATE_NAMES]), axis=0)
    bad = ~finite | (pos > MAX_POSITION) | (vel > MAX_SPEED) | (rate > MAX_RATE)
    if bad.any():
        return "state diverged (not finite or beyond plausible bounds)", int(np.argmax(bad))
    if formulation == 1:
        lock = np.abs(np.cos(result["theta"])) < SINGULARITY_COS
        if lock.any():
            return "Euler-angle singularity (theta at +-90 deg); use formulation 2", int(np.argmax(lock))
    return "", 0
