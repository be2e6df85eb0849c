"""The figures of docs/air.md: the air scenarios (run through fmpy) against their formulas, the
Dryden spectrum, and a batch sweep over wind speed x turbulence intensity.

    python -m quadfmu.scenarios.air_figures [--fmu quad.fmu] [--dir docs]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..core import Params
from ..core.ground_effect import ground_effect_gain
from ..core.turbulence import Turbulence
from .batch_engine import run_batch
from .design import grid, parse_vary
from .plots import _new_figure, _save
from .runner import run_scenario
from .spec import load_scenario

SCENARIOS = ("air/wind_hover", "air/dash", "air/ground_effect")


def wind_hover_figure(fmu, path):
    on = run_scenario("air/wind_hover", fmu=fmu).result
    steady = run_scenario("air/wind_hover", fmu=fmu, overrides={"turbulence_intensity": 0.0,
                                                              "turbulence_intensity_z": 0.0}).result
    p = Params(rotor_drag=8e-5, drag_area_x=0.012)
    force = 8e-5 * 4.0 * p.hover_omega * 4.0 + 0.5 * p.air_density * 0.012 * 16.0
    fig = _new_figure(12.0, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    t = on["time"]
    axes[0].plot(t, on["gust_x"], lw=0.8, label="gust_x (along the wind)")
    axes[0].plot(t, on["gust_y"], lw=0.8, label="gust_y (across)")
    axes[0].plot(t, on["gust_z"], lw=0.8, label="gust_z")
    axes[0].set(ylabel="m/s", title="Dryden gusts on a 4 m/s east wind (sigma 1 m/s, vertical 0.5 m/s)")
    axes[1].plot(t, on["theta"], label="pitch, with gusts")
    axes[1].plot(t, steady["theta"], "--", label="pitch, steady wind")
    axes[1].axhline(-math.atan(force / (p.m * p.g)), color="0.4", lw=0.8, ls=":",
                    label="-atan(F / m g), drag at rest in the wind")
    axes[1].set(ylabel="rad", title="leaning into the wind (nose west)")
    axes[2].plot(t, on["x"], label="x, with gusts")
    axes[2].plot(t, steady["x"], "--", label="x, steady wind")
    axes[2].plot(t, on["z"] - 2.0, label="z - z_ref, with gusts")
    axes[2].axhline(force / (p.m * p.kp_xy), color="0.4", lw=0.8, ls=":", label="F / (m kp_xy), PD offset")
    axes[2].set(xlabel="t (s)", ylabel="m", title="position hold (mode 2): bounded offset downwind")
    for ax in axes:
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def dash_figure(fmu, path):
    r = run_scenario("air/dash", fmu=fmu).result
    p = Params()
    v_terminal = math.sqrt(2.0 * p.m * p.g * math.tan(0.3) / (p.air_density * 0.02))
    fig = _new_figure(10.0, 5.0)
    a1, a2 = fig.subplots(1, 2)
    a1.plot(r["time"], r["vx"], label="vx (FMU)")
    a1.axhline(v_terminal, color="k", ls=":", label=f"closed form {v_terminal:.3f} m/s")
    a1.set(xlabel="t (s)", ylabel="m/s", title="dash at pitch 0.3 rad: terminal speed")
    a2.plot(r["time"], r["drag_x"], label="drag_x")
    a2.axhline(-p.m * p.g * math.tan(0.3), color="k", ls=":", label="-m g tan(theta)")
    a2.set(xlabel="t (s)", ylabel="N", title="drag balances the thrust's horizontal part")
    for ax in (a1, a2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def ground_effect_figure(fmu, path):
    on = run_scenario("air/ground_effect", fmu=fmu).result
    off = run_scenario("air/ground_effect", fmu=fmu, overrides={"rotor_radius": 0.0}).result
    fig = _new_figure(12.0, 5.0)
    a1, a2, a3 = fig.subplots(1, 3)
    t = on["time"]
    a1.plot(t, on["z"], label="ground effect on")
    a1.plot(t, off["z"], "--", label="off")
    a1.set(xlabel="t (s)", ylabel="m", title="takeoff, 5 cm hover, landing")
    a2.plot(t, on["thrust"], label="rotor thrust, on")
    a2.plot(t, off["thrust"], "--", label="off")
    a2.set(xlabel="t (s)", ylabel="N", title="thrust the controller asks for")
    heights = np.linspace(0.0, 0.6, 300)
    a3.plot(heights / 0.12, ground_effect_gain(heights, 0.12, _array()), label="model (held below z/R = 0.5)")
    z_over_r = np.linspace(0.3, 5.0, 300)
    a3.plot(z_over_r, 1.0 / (1.0 - (1.0 / (4.0 * z_over_r)) ** 2), ":", label="Cheeseman-Bennett")
    a3.scatter((on["z"] + 0.05) / 0.12, on["ground_effect_gain"], s=4, color="C3", label="FMU output")
    a3.set(xlabel="z / R", ylabel="T / T_inf", ylim=(0.95, 1.6), xlim=(0, 5), title="gain vs rotor height")
    for ax in (a1, a2, a3):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def dryden_figure(path, seconds: float = 2000.0):
    from scipy.signal import welch

    p = Params(h=0.01, turbulence_intensity=2.0, turbulence_intensity_z=0.8, turbulence_length=10.0,
               turbulence_length_z=5.0, turbulence_airspeed=10.0, turbulence_seed=7)
    turbulence = Turbulence(p)
    g = np.array([turbulence.gust_at(n, 1.0, 0.0) for n in range(int(seconds / p.h))])
    fig = _new_figure(10.0, 4.5)
    ax = fig.subplots()
    for column, label, sigma, tau, order in ((0, "u (along)", 2.0, 1.0, 1), (1, "v (across)", 2.0, 1.0, 2),
                                             (2, "w (vertical)", 0.8, 0.5, 2)):
        f, psd = welch(g[:, column], fs=1.0 / p.h, nperseg=8192)
        w = 2.0 * np.pi * f
        if order == 1:
            model = 2.0 * np.pi * sigma**2 * (2.0 * tau / np.pi) / (1.0 + (tau * w) ** 2)
        else:
            model = 2.0 * np.pi * sigma**2 * (tau / np.pi) * (1.0 + 3.0 * (tau * w) ** 2) / (1.0 + (tau * w) ** 2) ** 2
        line = ax.loglog(f[1:], psd[1:], lw=0.8, label=f"{label}: Welch, std {g[:, column].std():.3f} m/s")[0]
        ax.loglog(f[1:], model[1:], color=line.get_color(), ls="--", lw=1.2, label=f"{label}: Dryden, sigma {sigma}")
    ax.set(xlabel="f (Hz)", ylabel="PSD (m2/s2/Hz)", title=f"Dryden turbulence, {seconds:g} s at h = 0.01 s",
           xlim=(5e-3, 50))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return _save(fig, path)


def sweep_rows(stop_time: float = 20.0) -> list[dict]:
    """wind_x 0..8 m/s x turbulence_intensity 0..2 m/s on wind_hover, all in one batch-engine call."""
    scenario = load_scenario("air/wind_hover").with_stop_time(stop_time)
    runs = grid([parse_vary("wind_x=0:8:5", scenario), parse_vary("turbulence_intensity=0:2:5", scenario)])
    return run_batch(scenario, list(enumerate(runs)))


def sweep_figure(path, rows=None):
    rows = rows or sweep_rows()
    winds = sorted({r["wind_x"] for r in rows})
    sigmas = sorted({r["turbulence_intensity"] for r in rows})
    fig = _new_figure(11.0, 4.5)
    for k, (metric, title) in enumerate((("final_position_error", "position error at 20 s (m)"),
                                         ("max_tilt", "largest tilt (rad)"))):
        ax = fig.add_subplot(1, 2, k + 1)
        table = np.full((len(sigmas), len(winds)), np.nan)
        for r in rows:
            table[sigmas.index(r["turbulence_intensity"]), winds.index(r["wind_x"])] = r[metric]
        image = ax.imshow(table, origin="lower", aspect="auto", cmap="viridis",
                          extent=(winds[0] - 1, winds[-1] + 1, sigmas[0] - 0.25, sigmas[-1] + 0.25))
        for i, s in enumerate(sigmas):
            for j, w in enumerate(winds):
                ax.text(w, s, f"{table[i, j]:.2f}", ha="center", va="center", fontsize=7, color="w")
        ax.set(xlabel="wind_x (m/s)", ylabel="turbulence_intensity (m/s)", title=title)
        fig.colorbar(image, ax=ax)
    fig.suptitle("position hold in wind: batch sweep (25 runs, one simulate_batch call)")
    fig.tight_layout()
    return _save(fig, path)


def _array():
    from ..core.backend import ARRAY

    return ARRAY


def main(argv=None) -> int:
    from ..fmu.build import build_quad
    from .plots import plot_scenario

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", help="quad.fmu (default: build one into the output folder's tmp)")
    parser.add_argument("--dir", default="docs", help="output folder (default: ./docs, run from the repository root)")
    args = parser.parse_args(argv)
    out = Path(args.dir)
    fmu = args.fmu
    if fmu is None:
        import tempfile

        fmu = build_quad(Path(tempfile.mkdtemp()) / "quad.fmu")
    for name in SCENARIOS:
        outcome = run_scenario(name, fmu=fmu)
        print(plot_scenario(outcome.result, outcome.scenario, out / f"{outcome.scenario.name}.png", outcome.check))
    print(wind_hover_figure(fmu, out / "air_wind_hover.png"))
    print(dash_figure(fmu, out / "air_dash.png"))
    print(ground_effect_figure(fmu, out / "air_ground_effect.png"))
    print(dryden_figure(out / "air_dryden.png"))
    print(sweep_figure(out / "air_sweep.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
