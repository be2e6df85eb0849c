"""A second, independent FMI host (libcosim, through libcosimpy) gets fmpy's trajectory.

libcosim counts time in integer nanoseconds and hands the FMU step sizes converted from them
(0.0099999999999999985 for 10 ms, say), while fmpy passes differences of multiples of the
step. The FMU puts its internal steps on the grid start + n h whatever it is handed (within
1e-9 h), so both hosts drive the very same internal steps: the deviation measured is 0. The
bound asserted, 1e-9 relative, is what an FMU that took the handed step sizes literally (a
1e-16 s mismatch per step, amplified by the closed loop over 500 steps) still meets, while any
real difference between the hosts (a dropped or late input, a one-step offset) is > 1e-3.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from fmuhost import max_deviation, simulate

libcosimpy = pytest.importorskip("libcosimpy")
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

NS = 1_000_000_000
TOL = 1e-9
START = {"phi0": -0.8, "theta0": -0.28, "dphi0": -0.6, "dtheta0": -2.4, "dpsi0": 3.0, "phi_ref": 0.1}
NAMES = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "qw", "qx", "qy", "qz",
         "omega1_out", "omega2_out", "omega3_out", "omega4_out", "thrust", "tau_x", "tau_y", "tau_z",
         "rotor1_z", "rotor3_x", "energy"]


def _libcosim_run(fmu, start, stop, dt, override_at=None, override=None):
    log_output_level(CosimLogLevel.WARNING)
    n = int(round(stop / dt))
    ex = CosimExecution.from_step_size(step_size=int(round(dt * NS)))
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=os.path.abspath(fmu), instance_name="quad"))
    variables = {v.name.decode(): v for v in ex.slave_variables(index)}
    for name, value in start.items():
        ref = variables[name].reference
        if isinstance(value, bool):
            assert ex.boolean_initial_value(index, ref, value)
        elif isinstance(value, int):
            assert ex.integer_initial_value(index, ref, value)
        else:
            assert ex.real_initial_value(index, ref, float(value))
    series = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(series)
    for name in NAMES:
        series.start_time_series(index, variables[name].reference, CosimVariableType.REAL)
    manipulator = CosimManipulator.create_override()
    ex.add_manipulator(manipulator)
    if override_at is None:
        assert ex.step(n)
    else:
        first = int(round(override_at / dt))
        assert ex.step(first)
        for name, value in override.items():
            assert manipulator.slave_real_values(index, [variables[name].reference], [float(value)])
        assert ex.step(n - first)
    out = {}
    for name in NAMES:
        t_ns, steps, values = series.time_series_real_samples(index, variables[name].reference, from_step=1,
                                                              sample_count=n)
        assert len(values) == n
        out["time"] = np.array(t_ns) / NS
        out[name] = np.array(values)
    return out


@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_libcosim_matches_fmpy(quad_fmu, dt):
    stop = 5.0 if dt == 0.01 else 1.0
    cosim = _libcosim_run(quad_fmu, START, stop, dt)
    ref = simulate(quad_fmu, stop_time=stop, output_interval=dt, start_values=START, output=NAMES)
    assert len(ref) == len(cosim["time"]) + 1
    assert np.allclose(cosim["time"], ref["time"][1:], rtol=0, atol=1e-12)
    deviation = max_deviation(cosim, {n: ref[n][1:] for n in NAMES}, NAMES)
    print(f"libcosim vs fmpy, dt {dt}: max relative deviation {deviation:.3g} over {len(ref) - 1} samples")
    assert deviation <= TOL
    assert np.ptp(cosim["phi"]) > 0.5  # the step response really happened


def test_libcosim_input_change_mid_run_matches_fmpy(quad_fmu):
    """An input set by libcosim's override manipulator acts from the same step as fmpy's input table."""
    stop, dt, at = 3.0, 0.01, 1.0
    cosim = _libcosim_run(quad_fmu, START, stop, dt, override_at=at, override={"theta_ref": 0.25})
    signal = np.array([(0.0, 0.0), (at, 0.0), (at, 0.25), (stop, 0.25)], dtype=[("time", float), ("theta_ref", float)])
    ref = simulate(quad_fmu, stop_time=stop, output_interval=dt, start_values=START, output=NAMES, input=signal)
    deviation = max_deviation(cosim, {n: ref[n][1:] for n in NAMES}, NAMES)
    print(f"libcosim vs fmpy with an input step at {at} s: max relative deviation {deviation:.3g}")
    assert deviation <= TOL
    assert abs(ref["theta"][int(at / dt)]) < 0.05 < 0.15 < ref["theta"][-1]  # the pitch step acted
