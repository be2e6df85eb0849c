"""The documentation/ folder inside quad.fmu: what the model is, its variables, and a plot."""

from __future__ import annotations

import html
from pathlib import Path

from .variables import QUAD_VARIABLES, Var


def variables_table(variables: tuple[Var, ...]) -> str:
    """An HTML table of the variables (name, causality, variability, unit, start, description)."""
    rows = []
    for v in variables:
        start = "" if v.start is None else str(v.start)
        cells = (v.name, v.type, v.causality, v.variability, v.unit or "", start, v.description)
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    head = "".join(f"<th>{h}</th>" for h in ("name", "type", "causality", "variability", "unit", "start",
                                             "description"))
    return f"<table border='1' cellspacing='0' cellpadding='3'><tr>{head}</tr>{''.join(rows)}</table>"


def _step_response_plot(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..core import InitialConditions, Inputs, Params
    from ..core.simulate import simulate

    rec = simulate(Params(), InitialConditions(euler=(-0.8, -0.28, 0.0), euler_rates=(-0.6, -2.4, 3.0)),
                   Inputs(mode=1), 8.0, 0.01, names=("phi", "theta", "psi", "x", "y", "z"))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.2))
    for name in ("phi", "theta", "psi"):
        a1.plot(rec["time"], rec[name], label=name)
    a1.set(xlabel="t (s)", ylabel="rad", title="step response: attitude")
    a1.legend()
    for name in ("x", "y", "z"):
        a2.plot(rec["time"], rec[name], label=name)
    a2.set(xlabel="t (s)", ylabel="m", title="position (x/y drift, z held)")
    a2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_quad_documentation(folder: Path) -> None:
    """Write index.html and step_response.png into folder."""
    _step_response_plot(folder / "step_response.png")
    (folder / "index.html").write_text(f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>quad.fmu</title></head><body>
<h1>quad.fmu: quadcopter (Coleman 2022, corrected)</h1>
<p>A rigid quadcopter in plus layout (rotor i at body angle i&middot;90&deg; from +x; rotors 1 and 3
clockwise). Inertial frame ENU (z up), body frame FLU, ZYX Euler angles. Two formulations:
Euler-Lagrange with the corrected W (Omega = W eta_dot), J = W<sup>T</sup> I W, the appendix Coriolis
matrix and generalised torque W<sup>T</sup> tau (formulation 1, the paper's, corrected), and quaternion
Newton-Euler (formulation 2, no gimbal lock). Integrators: explicit Euler, semi-implicit Euler, RK4,
adaptive Dormand-Prince RK45. doStep sub-cycles at the fixed internal step h; the controller
samples once per h.</p>
<p>Modes (input <code>mode</code>): 0 rotor speeds omega1..4; 1 the paper's attitude PID with hover
thrust m g / (cos theta cos phi) and the corrected mixer; 2 position hold around it. Errors (bad
parameters, non-finite inputs, negative rotor commands, Euler singularity, divergence) make doStep
return fmi2Discard with the reason logged (category logStatusError).</p>
<p>Runs in any Python 3 host process (fmpy, libcosimpy), or in a C host that loads libpython first
(LD_PRELOAD); it needs only the Python standard library: the model's code and pythonfmu are inside
resources/.</p>
<h2>The paper's step response</h2>
<p>Start at attitude (-0.8, -0.28, 0) rad with rates (-0.6, -2.4, 3.0) rad/s; the PID levels the
vehicle within 5 s while z stays put and x/y drift.</p>
<img src="step_response.png" alt="step response">
<h2>Variables</h2>
{variables_table(QUAD_VARIABLES)}
</body></html>
""")
