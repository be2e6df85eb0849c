"""Figures: a scenario run drawn as the seed paper draws it, and a sweep's summary.

The paper shows each trajectory as four rotor traces in 3D, blue at the start turning pink as
time goes on; beside them here: time series of the attitude, its rates and the position.
Figures are drawn on matplotlib's Agg canvas (no display needed) and written as PNG.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from ..core.codes import Mode
from .checks import CheckResult
from .spec import Scenario

BLUE_PINK = LinearSegmentedColormap.from_list("blue_pink", ["#1f3fff", "#8a4dff", "#ff5fc8"])


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def scenario_figure(result, scenario: Scenario, check: CheckResult | None = None) -> Figure:
    """The rotor traces in 3D (blue -> pink over time) beside attitude, rates and position."""
    t = np.asarray(result["time"], dtype=float)
    fig = _new_figure(14.0, 7.5)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.25, 1.0), left=0.02, right=0.97, top=0.9, bottom=0.1,
                            hspace=0.35, wspace=0.12)
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    norm = Normalize(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    points = []
    for i in range(1, 5):
        xyz = np.column_stack([np.asarray(result[f"rotor{i}_{a}"], dtype=float) for a in "xyz"])
        points.append(xyz)
        if len(xyz) > 1:
            segments = np.stack([xyz[:-1], xyz[1:]], axis=1)
            lines = Line3DCollection(segments, cmap=BLUE_PINK, norm=norm, linewidths=1.6)
            lines.set_array(0.5 * (t[:-1] + t[1:]))
            ax3.add_collection(lines)
    for k, colour in ((0, BLUE_PINK(0.0)), (len(t) - 1, BLUE_PINK(1.0))):  # the frame at start and end
        hubs = [p[k] for p in points]
        for a, b in ((0, 2), (1, 3)):
            ax3.plot(*zip(hubs[a], hubs[b]), color="0.15", linewidth=1.2)
        ax3.scatter(*np.array(hubs).T, color=colour, s=14, depthshade=False)
    _limits_3d(ax3, np.concatenate(points))
    ax3.set_xlabel("x (m, east)")
    ax3.set_ylabel("y (m, north)")
    ax3.set_zlabel("z (m, up)")
    ax3.set_title("rotor traces (blue = start, pink = end)", fontsize=10)
    bar = fig.colorbar(_mappable(norm), ax=ax3, shrink=0.55, pad=0.08, location="bottom")
    bar.set_label("time (s)")

    start = scenario.parameter("control_start_time")
    mode = Mode(int(scenario.input_at("mode", np.array([t[-1]]))[0]))
    panels = (
        ("Euler angles (rad)", (("phi", "φ (roll)"), ("theta", "θ (pitch)"), ("psi", "ψ (yaw)"))),
        ("Euler-angle rates (rad/s)", (("dphi", "φ'"), ("dtheta", "θ'"), ("dpsi", "ψ'"))),
        ("position (m)", (("x", "x"), ("y", "y"), ("z", "z"))),
    )
    colours = ("#d62728", "#2ca02c", "#1f77b4")
    for row, (title, signals) in enumerate(panels):
        ax = fig.add_subplot(grid[row, 1])
        for (name, label), colour in zip(signals, colours):
            ax.plot(t, np.asarray(result[name], dtype=float), color=colour, linewidth=1.3, label=label)
        if row == 2 and mode == Mode.POSITION:
            for a, colour in zip("xyz", colours):
                ax.plot(t, scenario.input_at(f"{a}_ref", t), color=colour, linewidth=0.9, linestyle="--")
        if mode != Mode.ROTOR_SPEEDS and 0.0 < start < t[-1]:
            ax.axvline(start, color="0.4", linestyle=":", linewidth=1.0)
            ax.annotate("controller on", (start, 1.0), xycoords=("data", "axes fraction"), fontsize=8,
                        xytext=(3, -10), textcoords="offset points", color="0.3")
        ax.set_ylabel(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=3)
        ax.set_xlim(t[0], t[-1])
        if row == 2:
            ax.set_xlabel("time (s)")
    heading = f"{scenario.name}: {scenario.description}"
    fig.suptitle(heading, fontsize=12)
    if check is not None:
        verdict = "PASS" if check.passed else "FAIL"
        fig.text(0.5, 0.012, f"check {verdict}: {check.behaviour}", ha="center", fontsize=9,
                 color="#1a7f37" if check.passed else "#cf222e")
    return fig


def _mappable(norm):
    from matplotlib.cm import ScalarMappable

    return ScalarMappable(norm=norm, cmap=BLUE_PINK)


def _limits_3d(ax, xyz: np.ndarray, min_span: float = 0.6) -> None:
    finite = xyz[np.all(np.isfinite(xyz), axis=1)]
    if len(finite) == 0:
        return
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    centre, span = 0.5 * (lo + hi), np.maximum(hi - lo, min_span) * 1.08
    for setter, c, s in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, span):
        setter(c - s / 2, c + s / 2)


def plot_scenario(result, scenario: Scenario, path: str | Path, check: CheckResult | None = None) -> Path:
    """Draw the scenario figure and write it as a PNG."""
    return _save(scenario_figure(result, scenario, check), path)


# --- sweeps --------------------------------------------------------------------------------
SUMMARY_METRICS = (("max_tilt", "max tilt (rad)"), ("settling_time", "settling time (s; ▲ never)"),
                   ("final_position_error", "final position error (m)"))


def sweep_figure(rows: list[dict], varied: list[str], title: str = "") -> Figure:
    """Each summary metric against each varied quantity; check passes green, fails orange, errors red."""
    cols = max(1, len(varied))
    fig = _new_figure(4.2 * cols + 0.6, 8.0)
    axes = fig.subplots(len(SUMMARY_METRICS), cols, squeeze=False)
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    for j, name in enumerate(varied or ["run"]):
        scale = _axis_scale([r[name] for r in rows])
        for i, (metric, label) in enumerate(SUMMARY_METRICS):
            ax = axes[i][j]
            for passed, colour, text in ((True, "#2da44e", "check passed"), (False, "#fb8f44", "check failed")):
                sel = [r for r in ok if bool(r["passed"]) == passed]
                y = np.array([_number_or_nan(r[metric]) for r in sel])
                x = np.array([r[name] for r in sel], dtype=float) / scale
                if len(sel):
                    ax.scatter(x, y, s=14, color=colour, label=text, alpha=0.85)
                    never = ~np.isfinite(y)
                    if metric == "settling_time" and never.any():  # never settled: on the top edge
                        ax.scatter(x[never], np.ones(never.sum()), s=14, marker="^", color=colour,
                                   transform=ax.get_xaxis_transform(), clip_on=False)
            if failed:
                ax.scatter(np.array([r[name] for r in failed], dtype=float) / scale, np.zeros(len(failed)),
                           marker="x", s=30, color="#cf222e",
                           transform=ax.get_xaxis_transform(), clip_on=False, label="run failed")
            xs = np.array([r[name] for r in rows], dtype=float) / scale
            if len(xs):
                lo, hi = float(np.nanmin(xs)), float(np.nanmax(xs))
                pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 0.5)
                ax.set_xlim(lo - pad, hi + pad)
            if j == 0:
                ax.set_ylabel(label, fontsize=9)
            if i == len(SUMMARY_METRICS) - 1:
                ax.set_xlabel(name if scale == 1.0 else f"{name} (x {scale:.0e})")
            ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.95), fontsize=8, ncol=3,
                   frameon=False)
    n_pass = sum(1 for r in ok if r["passed"])
    fig.suptitle(f"{title}  ({len(rows)} runs: {n_pass} passed the check, {len(ok) - n_pass} did not, "
                 f"{len(failed)} failed)", fontsize=11, y=0.985)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.9, bottom=0.08, hspace=0.3, wspace=0.25)
    return fig


def _axis_scale(values: list) -> float:
    """1, or the power of ten that brings huge values (a sweep up to 1e308) to a range matplotlib
    can put ticks on (its tick arithmetic overflows near the largest floats)."""
    finite = [abs(float(v)) for v in values if math.isfinite(float(v))]
    biggest = max(finite, default=0.0)
    return 1.0 if biggest < 1e100 else 10.0 ** math.floor(math.log10(biggest))


def _number_or_nan(v: object) -> float:
    """A metric as a float; infinities stay (a settling time that never came is drawn on the edge)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def plot_sweep(rows: list[dict], varied: list[str], path: str | Path, title: str = "") -> Path:
    return _save(sweep_figure(rows, varied, title), path)
