"""The campaign's report: one self-contained HTML file (figures embedded as PNG data URIs).

Figures: pass rate per condition, landing points on the plan, errors against wind speed, the
worst runs' tracks over the planned path, the estimator's error. Then the table of runs and,
for each failed run, why and the last lines of its logs.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from .flight import TRAJECTORY
from .metrics import METRICS
from .plan import Mission
from .spec import Campaign
from .store import Store, table_row

FIGURES = ("pass_rate", "landing_points", "error_vs_wind", "worst_tracks", "estimator_error")
WORST = 3


def _png(fig) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _value(row: dict, name: str) -> float:
    v = row.get("metrics", {}).get(name)
    return float(v) if isinstance(v, int | float) and v is not None and math.isfinite(v) else math.nan


def _wind(row: dict) -> float:
    return float(row["conditions"].get("wind_speed", 0.0))


def _worst(rows: list[dict]) -> list[dict]:
    def badness(r):
        e = _value(r, "landing_error")
        return (r["passed"], -(e if math.isfinite(e) else 1e9))
    return sorted(rows, key=badness)[:WORST]


def pass_rate_figure(rows, campaign: Campaign):
    import matplotlib.pyplot as plt

    factors = [f for f in campaign.varied() if len({str(r["conditions"].get(f)) for r in rows}) > 1] or ["(all runs)"]
    fig, axes = plt.subplots(1, len(factors), figsize=(3.2 * len(factors) + 1, 3), squeeze=False)
    for ax, factor in zip(axes[0], factors):
        groups: dict = {}
        for r in rows:
            key = r["conditions"].get(factor, "all") if factor != "(all runs)" else "all"
            key = round(key, 3) if isinstance(key, float) else key
            groups.setdefault(key, []).append(r["passed"])
        keys = sorted(groups, key=lambda k: (isinstance(k, str), k))
        rates = [100.0 * sum(groups[k]) / len(groups[k]) for k in keys]
        ax.bar([str(k) for k in keys], rates, color=["tab:green" if v == 100 else "tab:orange" for v in rates])
        for i, k in enumerate(keys):
            ax.text(i, 2, f"{sum(groups[k])}/{len(groups[k])}", ha="center", va="bottom", fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_xlabel(factor)
        ax.set_ylabel("passed (%)")
    fig.suptitle("Pass rate per condition")
    return fig


def _plan_axes(ax, mission: Mission) -> None:
    path = np.array(mission.path())
    ax.plot(path[:, 1], path[:, 0], "k--", lw=1, label="planned path")
    n, e = mission.landing_point()
    ax.plot([e], [n], "k*", ms=12, label="planned landing")
    ax.plot([0], [0], "ks", ms=6, label="home")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")


def landing_figure(rows, campaign: Campaign, store: Store):
    import matplotlib.pyplot as plt

    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(10, 4.2))
    _plan_axes(ax, campaign.mission)
    n0, e0 = campaign.mission.landing_point()
    for r in rows:
        truth, _ = store.arrays(r["run_id"])
        if len(truth) == 0:
            continue
        north, east = truth[-1, 2], truth[-1, 1]
        style = {"color": "tab:green" if r["passed"] else "tab:red", "marker": "o" if r["passed"] else "x"}
        for a in (ax, zoom):
            a.scatter([east], [north], s=25, **style)
    limit = campaign.thresholds.get("landing_error")
    zoom.plot([e0], [n0], "k*", ms=12)
    if limit:
        circle = plt.Circle((e0, n0), limit, fill=False, ls=":", color="gray")
        zoom.add_patch(circle)
        zoom.set_xlim(e0 - 2 * limit, e0 + 2 * limit)
        zoom.set_ylim(n0 - 2 * limit, n0 + 2 * limit)
    zoom.set_aspect("equal")
    zoom.set_title(f"around the planned landing point (circle: {limit} m)" if limit else "around the landing point")
    zoom.set_xlabel("east (m)")
    ax.set_title("where each run came to rest (green passed, red failed)")
    ax.legend(fontsize=7, loc="best")
    return fig


def wind_figure(rows, campaign: Campaign):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, name in zip(axes, ("landing_error", "cross_track_error")):
        for passed, color in ((True, "tab:green"), (False, "tab:red")):
            chosen = [r for r in rows if r["passed"] == passed]
            ax.scatter([_wind(r) for r in chosen], [_value(r, name) for r in chosen], color=color, s=20,
                       label="passed" if passed else "failed")
        limit = campaign.thresholds.get(name)
        if limit:
            ax.axhline(limit, color="gray", ls=":", label=f"threshold {limit} m")
        ax.set_xlabel("wind speed (m/s)")
        ax.set_ylabel(f"{name.replace('_', ' ')} (m)")
        ax.legend(fontsize=7)
    fig.suptitle("Errors against wind speed")
    return fig


def tracks_figure(rows, campaign: Campaign, store: Store):
    import matplotlib.pyplot as plt

    worst = _worst(rows)
    fig, (ax, side) = plt.subplots(1, 2, figsize=(10, 4.2))
    _plan_axes(ax, campaign.mission)
    path = np.array(campaign.mission.path())
    distance = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(path[:, :2], axis=0).T))])
    side.plot(distance, path[:, 2], "k--", lw=1, label="planned")
    for r in worst:
        truth, estimate = store.arrays(r["run_id"])
        if len(truth) == 0:
            continue
        label = f"{r['run_id']} ({'passed' if r['passed'] else 'failed'})"
        line, = ax.plot(truth[:, 1], truth[:, 2], lw=1.2, label=label)
        if len(estimate):
            ax.plot(estimate[:, 2], estimate[:, 1], lw=0.8, ls=":", color=line.get_color())
        along = np.hypot(truth[:, 1], truth[:, 2])
        side.plot(along, truth[:, 3], lw=1.2, color=line.get_color(), label=label)
    ax.set_title("worst runs: true track (solid), the autopilot's estimate (dotted)")
    ax.legend(fontsize=7)
    side.set_xlabel("horizontal distance from home (m)")
    side.set_ylabel("height (m)")
    side.legend(fontsize=7)
    return fig


def estimator_figure(rows, store: Store):
    import matplotlib.pyplot as plt

    fig, (bars, series) = plt.subplots(1, 2, figsize=(10, 3.5))
    values = [_value(r, "estimator_error") for r in rows]
    bars.bar(range(len(rows)), [v if math.isfinite(v) else 0 for v in values],
             color=["tab:blue" if r["passed"] else "tab:red" for r in rows])
    bars.set_xticks(range(len(rows)), [r["run_id"].split("-")[0] for r in rows], rotation=90, fontsize=7)
    bars.set_ylabel("largest estimator error (m)")
    bars.set_xlabel("run")
    finite = [(v, r) for v, r in zip(values, rows) if math.isfinite(v)]
    if finite:
        _, worst = max(finite, key=lambda p: p[0])
        truth, estimate = store.arrays(worst["run_id"])
        if len(truth) > 1 and len(estimate):
            t = truth[:, 0]
            e = estimate[(estimate[:, 0] >= t[0]) & (estimate[:, 0] <= t[-1])]
            north, east, up = (np.interp(e[:, 0], t, truth[:, TRAJECTORY.index(k) + 1]) for k in ("y", "x", "z"))
            series.plot(e[:, 0], np.hypot(e[:, 1] - north, e[:, 2] - east), label="horizontal")
            series.plot(e[:, 0], np.abs(-e[:, 3] - up), label="vertical")
            series.set_title(f"run {worst['run_id']}: estimate minus truth")
            series.legend(fontsize=7)
    series.set_xlabel("simulated time (s)")
    series.set_ylabel("error (m)")
    fig.suptitle("The autopilot's position estimate against the FMU's true state")
    return fig


def _table(rows: list[dict], campaign: Campaign) -> str:
    cells = [table_row(r) for r in rows]
    columns = ["run_id", *campaign.varied(), *METRICS, "passed", "wall_time", "sim_time", "reasons"]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = []
    for c in cells:
        tds = []
        for name in columns:
            v = c.get(name, "")
            text = f"{v:.3g}" if isinstance(v, float) else str(v) if v is not None else "-"
            tds.append(f"<td>{html.escape(text)}</td>")
        body.append(f"<tr class=\"{'pass' if c['passed'] else 'fail'}\">{''.join(tds)}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def write_report(campaign: Campaign, store: Store, rows: list[dict], path: Path | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    path = path or store.folder / "report.html"
    figures = {}
    if rows:
        figures = {"pass_rate": pass_rate_figure(rows, campaign),
                   "landing_points": landing_figure(rows, campaign, store),
                   "error_vs_wind": wind_figure(rows, campaign),
                   "worst_tracks": tracks_figure(rows, campaign, store),
                   "estimator_error": estimator_figure(rows, store)}
    passed = sum(r["passed"] for r in rows)
    versions = sorted({r.get("autopilot_version", "unknown") for r in rows if r.get("autopilot_version")})
    fmus = sorted({r.get("fmu", "") for r in rows if r.get("fmu")})
    thresholds = "".join(f"<li>{html.escape(k)}: {html.escape(str(v))} {METRICS[k][0]} "
                         f"<small>({html.escape(METRICS[k][1])})</small></li>" for k, v in campaign.thresholds.items())
    images = "".join(f'<h2>{name.replace("_", " ")}</h2><img id="{name}" alt="{name}" '
                     f'src="data:image/png;base64,{_png(fig)}">' for name, fig in figures.items())
    failures = "".join(
        f"<details><summary>{html.escape(r['run_id'])}: {html.escape('; '.join(r.get('reasons', []))[:300])}</summary>"
        f"<pre>{html.escape(r.get('log_tail', '') or '(no log: the run flew to its end)')}</pre></details>"
        for r in rows if not r["passed"])
    page = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>Campaign {html.escape(campaign.name)}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1100px}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 5px}} tr.fail{{background:#fdd}} img{{max-width:100%}}
pre{{font-size:11px;background:#f4f4f4;padding:.5em;overflow-x:auto}}</style></head><body>
<h1>Campaign {html.escape(campaign.name)}</h1>
<p id="summary">{len(rows)} runs of {html.escape(campaign.autopilot)} ({html.escape(', '.join(versions) or 'unknown')})
on {html.escape(', '.join(fmus) or 'no FMU')}: <b>{passed} passed, {len(rows) - passed} failed</b>.
Judged on the FMU's true state.</p>
<h2>Pass criteria</h2><ul>{thresholds}</ul>
{images}
<h2>Runs</h2>{_table(rows, campaign)}
<h2>Failed runs</h2>{failures or '<p>none</p>'}
</body></html>
"""
    path.write_text(page)
    return path
