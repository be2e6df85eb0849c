"""An FMI cross-check entry for quad.fmu (github.com/modelica/fmi-cross-check layout).

`write_crosscheck(root)` writes

    <root>/fmus/2.0/cs/linux64/quadfmu/<version>/quad/
        quad.fmu  quad_in.csv  quad_ref.csv  quad_ref.opt  ReadMe.md

for one experiment that needs nothing but the FMU's default start values and the input table:
an open-loop takeoff (mode 0): all rotors at 110 % of the hover speed for 1 s, then hover speed
(a steady climb), then from 2 s a yaw manoeuvre at unchanged total thrust (the clockwise pair
1/3 faster, the counter-clockwise pair 2/4 slower). Importers replay quad_in.csv and compare
with quad_ref.csv, which fmpy computed here.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import Params

MODEL = "quad"
TOOL = "quadfmu"
START_TIME, STOP_TIME, STEP_SIZE, REL_TOL = 0.0, 3.0, 0.01, 1e-6
REF_NAMES = ("x", "y", "z", "vz", "phi", "theta", "psi", "dpsi", "thrust", "tau_z", "omega1_out", "omega2_out",
             "energy")


def input_table(params: Params | None = None) -> np.ndarray:
    """The experiment's inputs: time, mode, omega1..4 (a step is two rows at one time)."""
    p = params or Params()
    hover = p.hover_omega
    climb = 1.1 * hover
    fast = 1.02 * hover
    slow = math.sqrt(2.0 * hover**2 - fast**2)  # same total thrust: k (2 fast^2 + 2 slow^2) = m g
    rows = [
        (0.0, 0, climb, climb, climb, climb),
        (1.0, 0, climb, climb, climb, climb),
        (1.0, 0, hover, hover, hover, hover),
        (2.0, 0, hover, hover, hover, hover),
        (2.0, 0, fast, slow, fast, slow),
        (STOP_TIME, 0, fast, slow, fast, slow),
    ]
    dtype = [("time", float), ("mode", np.int32), *((f"omega{i}", float) for i in range(1, 5))]
    return np.array(rows, dtype=dtype)


def reference(fmu: Path | str, inputs: np.ndarray | None = None, **kwargs) -> np.ndarray:
    """Simulate the experiment with fmpy (kwargs go to fmpy.simulate_fmu)."""
    import fmpy

    return fmpy.simulate_fmu(str(fmu), start_time=START_TIME, stop_time=STOP_TIME, output_interval=STEP_SIZE,
                             relative_tolerance=REL_TOL, input=input_table() if inputs is None else inputs,
                             output=list(REF_NAMES), **kwargs)


def model_dir(root: Path | str, version: str = __version__, platform: str = "linux64") -> Path:
    return Path(root) / "fmus" / "2.0" / "cs" / platform / TOOL / version / MODEL


def write_crosscheck(root: Path | str, fmu: Path | str | None = None, version: str = __version__) -> Path:
    """Write the cross-check folder under `root` (building quad.fmu unless `fmu` is given); returns it."""
    from fmpy.util import write_csv

    folder = model_dir(root, version)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{MODEL}.fmu"
    if fmu is None:
        from .build import build_quad

        build_quad(target)
    else:
        shutil.copyfile(fmu, target)
    inputs = input_table()
    write_csv(folder / f"{MODEL}_in.csv", inputs)
    write_csv(folder / f"{MODEL}_ref.csv", reference(target, inputs))
    (folder / f"{MODEL}_ref.opt").write_text(
        f"StartTime,{START_TIME!r}\nStopTime,{STOP_TIME!r}\nStepSize,{STEP_SIZE!r}\nRelTol,{REL_TOL!r}\n")
    (folder / "ReadMe.md").write_text(_readme(version))
    return folder


def _readme(version: str) -> str:
    return f"""# quad (quadfmu {version})

Quadcopter of Coleman (2022), corrected: rigid body in plus layout, Euler-Lagrange dynamics
(formulation 1, the default), RK4 with an internal step of 1 ms, FMI 2.0 Co-Simulation.
The FMU's Python code runs in the importing process: the importer must be a Python host
(fmpy, libcosimpy) or load libpython first; the standard library suffices (no numpy).

## Experiment

Open-loop takeoff from rest at the origin, default parameters and start values, inputs from
`{MODEL}_in.csv` (`mode` = 0: rotor speeds `omega1..4` in rad/s, steps at 1 s and 2 s written as
two rows at the same time):

* 0-1 s: all rotors at 110 % of the hover speed sqrt(m g / (4 k)): the vehicle accelerates up;
* 1-2 s: hover speed: it climbs at the speed reached;
* 2-3 s: rotors 1 and 3 at 102 %, rotors 2 and 4 slower at unchanged total thrust: it yaws.

StartTime {START_TIME}, StopTime {STOP_TIME}, StepSize (communication step) {STEP_SIZE} s.
`{MODEL}_ref.csv` was computed by FMPy with `quadfmu.fmu.crosscheck.write_crosscheck`.
Signals: {", ".join(REF_NAMES)}.
"""
