"""Every bad parameter or input is refused with the reason logged, in the same words by quad.fmu
and quad_native.fmu (`any_quad`), and the instance (and its host process) lives on: fmi2Reset and
a normal run work right after.

A step that cannot be taken answers fmi2Discard, the state as before. A setup that cannot be built:
quad_native.fmu answers fmi2Error at fmi2ExitInitializationMode and at every doStep after; quad.fmu,
limited by pythonfmu, logs it there and answers fmi2Discard at the first doStep. Statuses are
asserted as fmpy reports them (FMICallException.status) and the reason as the FMU logs it (status
fmi2Error, category logStatusError).
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmuhost import FMI_DISCARD, FMI_ERROR, MESSAGES, Quad, core_run, core_vehicle, hover_omega, max_deviation

from quadfmu.core import Params, QuadError
from quadfmu.core.sensors import SensorConfig

NAN, INF = math.nan, math.inf
W = hover_omega(extra_newton=1.0)
OPEN = {"mode": 0, **{f"omega{i}": W for i in range(1, 5)}}
DIVERGE = {"mode": 0, "integrator": 1, "h": 0.05, "omega_max": 1e300, "omega1": 1e150}

# name -> (start values, communication step, steps before the failure is expected (the failing
# step is the last one), substrings of the logged reason: all of the first tuple, any of the second)
CASES: dict[str, tuple] = {
    "m_zero": ({"m": 0.0}, 0.01, 1, ("parameter m=0.0", "must be > 0"), ()),
    "m_negative": ({"m": -1.0}, 0.01, 1, ("parameter m=-1.0", "must be > 0"), ()),
    "Ixx_zero": ({"Ixx": 0.0}, 0.01, 1, ("parameter ixx=0.0", "must be > 0"), ()),
    "Ixx_negative": ({"Ixx": -4.856e-3}, 0.01, 1, ("parameter ixx=-0.004856",), ()),
    "h_zero": ({"h": 0.0}, 0.01, 1, ("parameter h=0.0", "must be > 0"), ()),
    "h_negative": ({"h": -0.001}, 0.01, 1, ("parameter h=-0.001", "must be > 0"), ()),
    "formulation_7": ({"formulation": 7}, 0.01, 1, ("parameter formulation=7", "must be one of [1, 2]"), ()),
    "integrator_9": ({"integrator": 9}, 0.01, 1, ("parameter integrator=9", "must be one of [1, 2, 3, 4]"), ()),
    "inertia_triangle": ({"Izz": 0.1}, 0.01, 1, ("triangle inequality",), ()),
    "initial_nan": ({"phi0": NAN}, 0.01, 1, ("phi0=nan",), ()),
    "initial_singular": ({"theta0": math.pi / 2}, 0.01, 1, ("singularity",), ()),
    "omega1_nan": ({**OPEN, "omega1": NAN}, 0.01, 1, ("input omega1=nan", "finite"), ()),
    "omega4_inf": ({**OPEN, "omega4": INF}, 0.01, 1, ("input omega4=inf", "finite"), ()),
    "phi_ref_nan": ({"phi_ref": NAN}, 0.01, 1, ("input phi_ref=nan", "finite"), ()),
    "phi_ref_inf": ({"phi_ref": INF}, 0.01, 1, ("input phi_ref=inf",), ()),
    "z_ref_minus_inf": ({"mode": 2, "z_ref": -INF}, 0.01, 1, ("input z_ref=-inf",), ()),
    "omega3_negative": ({**OPEN, "omega3": -5.0}, 0.01, 1, ("input omega3=-5.0", ">= 0"), ()),
    "efficiency2_negative": ({"efficiency2": -0.5}, 0.01, 1, ("input efficiency2=-0.5", ">= 0"), ()),
    "thrust_ref_negative": ({"thrust_ref": -1.0}, 0.01, 1, ("input thrust_ref=-1.0",), ()),
    "mode_5": ({"mode": 5}, 0.01, 1, ("input mode=5", "must be one of"), ()),
    # an absurd home altitude used to give NaN barometer, GPS and z outputs with no error
    "home_alt_absurd": ({"home_alt": 1e300}, 0.01, 1, ("parameter home_alt=1e+300", "[-1000, 11000] m"), ()),
    "wind_nan": ({"wind_y": NAN}, 0.01, 1, ("input wind_y=nan", "finite"), ()),
    "mass_implausible": ({"m": 1e308}, 0.01, 1, ("parameter m=1e+308", "must be <= 1000 kg"), ()),
    # gimbal lock: pitch driven through 90 deg in the Euler-Lagrange formulation
    "euler_singularity": ({**OPEN, "formulation": 1, "theta0": 1.4, "dtheta0": 2.0}, 0.01, 9,
                          ("euler singularity", "formulation 2"), ()),
    # numerical divergence: enormous rotor speeds, explicit Euler, big steps
    "divergence_not_finite": (DIVERGE, 1.0, 1, ("numerical divergence",), ("not finite", "beyond")),
    "divergence_bounds": (DIVERGE, 0.05, 1, ("numerical divergence",), ("beyond",)),
    # (an angle that explodes within one step also "crosses 90 deg": still a divergence)
    "divergence_not_gimbal_lock": ({**DIVERGE, "omega1": 1e6}, 1.0, 1,
                                         ("numerical divergence",), ("not finite", "beyond")),
}


def exercise(quad: Quad, name: str) -> str:
    """Run one bad case on `quad`; return the logged reason. Asserts status and reason."""
    start, dt, steps, needed, any_of = CASES[name]
    quad.reset()
    mark = len(MESSAGES)
    try:
        quad.start(**start)
        built = True
    except FMICallException as failure:  # quad_native.fmu refuses a setup at once
        assert quad.native and failure.status == FMI_ERROR, f"{name}: status {failure.status}"
        built = False
    for _ in range(steps - 1 if built else 0):
        quad.step(dt)
    t_before, before = quad.t, quad.get("x", "phi", "omega1_out")
    with pytest.raises(FMICallException) as failure:
        quad.step(dt)
    assert failure.value.status == (FMI_DISCARD if built else FMI_ERROR), f"{name}: status {failure.value.status}"
    assert np.array_equal(quad.get("x", "phi", "omega1_out"), before, equal_nan=True)  # as before the call
    quad.t = t_before
    errors = [m for m in MESSAGES[mark:] if m.instance == quad.name and m.category == "logStatusError"]
    assert errors, f"{name}: no reason logged"
    assert all(m.status == FMI_ERROR for m in errors)
    reason = errors[-1].text
    if quad.native:
        assert built == ("invalid model setup" not in reason), f"{name}: a setup refused at the step: {reason}"
    if not built:
        assert quad.get("x") != quad.get("x")  # no model: outputs read NaN
    low = reason.lower()
    for part in needed:
        assert part.lower() in low, f"{name}: {part!r} not in {reason!r}"
    assert not any_of or any(p.lower() in low for p in any_of), f"{name}: none of {any_of} in {reason!r}"
    if name.startswith("divergence"):
        assert "singularity" not in low, reason
    return reason


def normal_run_after(quad: Quad) -> float:
    """fmi2Reset and the paper's step response for 0.3 s; returns its deviation from the core."""
    start = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0}
    quad.reset()
    quad.start(**start)
    run = quad.run(0.3, 0.01)
    reals = [n for n in quad.outputs if quad.vars[n].type == "Real"]
    return max_deviation(run, core_run(start, 0.3, 0.01, reals), reals)


@pytest.mark.parametrize("name", list(CASES))
def test_bad_value_is_refused_with_reason_then_reset_works(any_quad, name):
    reason = exercise(any_quad, name)
    print(f"{name}: {reason[:160]}")
    assert normal_run_after(any_quad) == 0.0


SENSOR_NAMES = {f.name for f in fields(SensorConfig)}


def _bad_setups() -> list[dict]:
    """One bad value at a time for every parameter and initial value the core validates."""
    cases = []
    for f in fields(Params):
        if f.type in ("float", float):
            cases += [{f.name: v} for v in (0.0, -1.0, math.nan, math.inf, 2.0, 1e308)]
    cases += [{"formulation": 0}, {"formulation": 3}, {"integrator": 0}, {"integrator": 5}, {"Ixx": 0.02},
              {"Iyy": 0.02}, {"max_tilt": 1.6}, {"rtol": 1.0}, {"theta0": -math.pi / 2}, {"dpsi0": math.inf},
              {"control_start_time": math.nan}]
    # plant mode and air rules, and the sensors' configuration (SensorConfig, checked first)
    cases += [{"frame": 0}, {"frame": 3}, {"spin_direction": 0}, {"spin_direction": 2}, {"turbulence_seed": -1},
              {"motor_min": 0.99, "motor_max": 0.5}, {"motor_max": 1.5}, {"motor_expo": 1.5}, {"rotor_radius": 0.1},
              {"home_lat": 95.0}, {"home_lon": -200.0}, {"home_alt": 1e300}, {"home_alt": -1e4}, {"gps_rate": 0.0},
              {"gps_rate": 0.0, "m": 0.0}, {"rotor_radius": 20.0, "ground_contact": True}]
    for f in fields(SensorConfig):
        if f.type in ("float", float):
            cases += [{f.name: v} for v in (math.nan, -1.0)]
    return cases


def core_refusal(start: dict) -> str | None:
    """The core's reason for refusing this setup, as the FMUs build it (SensorConfig first), or None."""
    try:
        SensorConfig(**{k: v for k, v in start.items() if k in SENSOR_NAMES})
        core_vehicle(start)
    except QuadError as error:
        return str(error)
    return None


def test_every_setup_the_core_refuses_each_fmu_refuses_in_the_same_words(any_quad):
    """The C's validation (rule tables generated from the core, the few relations by hand) and
    quad.fmu's against the core's, value by value: names the case an FMU lacks."""
    refused = 0
    for start in _bad_setups():
        expected = core_refusal(start)
        any_quad.reset()
        mark = len(MESSAGES)
        if expected is None:
            any_quad.start(**start)
            assert not any_quad.errors_since(mark), start
            continue
        try:
            any_quad.start(**start)
        except FMICallException as failure:
            assert any_quad.native and failure.status == FMI_ERROR
        assert any_quad.errors_since(mark)[-1] == f"invalid model setup: {expected}", start
        refused += 1
    assert refused > 60


def test_quaternion_formulation_flies_through_90_degrees(any_quad):
    quad = any_quad
    start = {**OPEN, "formulation": 2, "theta0": 1.4, "dtheta0": 2.0}
    mark = len(MESSAGES)
    quad.start(**start)
    run = quad.run(1.0, 0.01)
    assert np.all(np.isfinite(run["theta"])) and np.all(np.isfinite(run["qw"]))
    assert run["theta"].max() > 1.55  # it went (nearly) straight up in pitch ...
    top = int(np.argmax(run["theta"]))
    assert run["theta"][-1] < run["theta"][top] - 0.5  # ... and over the top, pitch decreasing again
    assert np.abs(run["q"]).min() > 1.0  # body pitch rate kept going: no stop at the singularity
    assert not [m for m in MESSAGES[mark:] if m.category == "logStatusError"]


def test_failed_step_leaves_the_state_unchanged(any_quad):
    """A non-finite setpoint mid-run: Discard, and after fixing the input the run continues as if
    the failed call had never happened."""
    quad = any_quad
    start = {"phi0": 0.3, "theta_ref": 0.1}
    quad.start(**start)
    quad.run(0.3, 0.01)
    quad.set(phi_ref=NAN)
    with pytest.raises(FMICallException) as failure:
        quad.step(0.01)
    assert failure.value.status == FMI_DISCARD
    assert "phi_ref=nan" in quad.messages()[-1].text
    quad.set(phi_ref=0.0)
    continued = quad.run(0.6, 0.01)
    reference = core_run(start, 0.6, 0.01, ["phi", "theta", "x", "z"])
    assert max_deviation(continued, reference, ["phi", "theta", "x", "z"], slice(None), slice(30, None)) == 0.0


@pytest.mark.slow
def test_host_process_survives_all_failures_and_exits_cleanly(any_fmu, tmp_path):
    """All cases in one fresh interpreter, then a normal exit: no crash at any later call or at exit.

    (pythonfmu turns an escaped exception into fmi2Fatal and may crash the process later, even at
    interpreter shutdown; an FMU that let one through would fail here with a signal exit.)
    """
    here = Path(__file__).resolve().parent
    code = (
        "import sys; sys.path[:0] = [sys.argv[1], sys.argv[3]]; import test_fmu_errors as t, fmuhost\n"
        "q = fmuhost.Quad(sys.argv[2])\n"
        "for name in t.CASES:\n"
        "    t.exercise(q, name)\n"
        "    assert t.normal_run_after(q) == 0.0, name\n"
        "q.free(); print('survived', len(t.CASES))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(here), str(any_fmu), str(here.parent)],
                          capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, f"rc {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    assert f"survived {len(CASES)}" in proc.stdout
