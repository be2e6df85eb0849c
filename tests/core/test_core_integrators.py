"""Measured convergence order of the integrators on a smooth open-loop trajectory.

A vehicle with slightly unequal rotor speeds (all torques non-zero, rates of a few rad/s) is run
for 2 s; the error at the end against a fine RK4 reference is fitted as log(err) vs log(h).
"""

import numpy as np
import pytest

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle

T = 2.0
BASE = Params()
W_H = BASE.hover_omega
INPUTS = Inputs(mode=0, omega=(W_H * 1.003, W_H * 1.001, W_H * 0.998, W_H * 1.0))
INITIAL = InitialConditions(position=(1.0, 2.0, 3.0), velocity=(0.5, -0.3, 0.2),
                            euler=(0.2, -0.1, 0.3), euler_rates=(0.4, -0.5, 0.6))
REF_H = T / 8192  # RK4 reference; its error is ~(1/32)^4 of the finest RK4 run below
EULER_HS = [T / 2**k for k in range(8, 13)]  # 7.8 ms ... 0.49 ms
RK4_HS = [T / 2**k for k in range(3, 9)]  # 0.25 s ... 7.8 ms


def final_state(integrator, h, formulation=1, rtol=1e-6):
    p = BASE.with_values(integrator=integrator, h=h, rtol=rtol, formulation=formulation)
    v = Vehicle(p, INITIAL)
    v.advance(INPUTS, T)
    assert abs(v.t - T) <= 1e-12
    return np.array(v.euler_state())


@pytest.fixture(scope="module")
def reference():
    ref = {f: final_state(3, REF_H, f) for f in (1, 2)}
    # the two formulations agree on the reference: it is the trajectory, not an artefact
    assert np.abs(ref[1] - ref[2]).max() <= 1e-10
    # a trajectory that goes somewhere: attitude and rates change by O(1)
    assert np.abs(ref[1][6:12] - np.array(INITIAL.euler + INITIAL.euler_rates)).max() > 0.5
    return ref


def fitted_order(integrator, hs, ref, formulation):
    errors = [np.abs(final_state(integrator, h, formulation) - ref).max() for h in hs]
    assert all(e > 1e-13 for e in errors)  # above round-off, else the fit means nothing
    return np.polyfit(np.log(hs), np.log(errors), 1)[0]


@pytest.mark.parametrize("formulation", [1, 2])
def test_explicit_euler_is_first_order(reference, formulation):
    order = fitted_order(1, EULER_HS, reference[formulation], formulation)
    assert abs(order - 1.0) <= 0.15, order


def test_semi_implicit_euler_is_first_order(reference):
    order = fitted_order(2, EULER_HS, reference[1], 1)
    assert abs(order - 1.0) <= 0.15, order


@pytest.mark.parametrize("formulation", [1, 2])
def test_rk4_is_fourth_order(reference, formulation):
    order = fitted_order(3, RK4_HS, reference[formulation], formulation)
    assert abs(order - 4.0) <= 0.3, order


@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_rk45_meets_its_tolerance(reference, rtol):
    """Integrator 4 with h = 0.25 s as the largest step: the step control, not h, sets the error."""
    ref = reference[1]
    scale = np.abs(ref).max()
    error = np.abs(final_state(4, 0.25, 1, rtol) - ref).max()
    assert error <= 10.0 * rtol * scale, (error, rtol * scale)
    # and the same with fixed RK4 at h = 0.25 s is far worse: the adaptive steps did the work
    assert np.abs(final_state(3, 0.25, 1) - ref).max() > 100.0 * error
