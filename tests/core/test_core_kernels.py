"""The generated integrator kernels: the same numbers as a plain loop over the Butcher tableau,
and source lines a traceback can show."""

from __future__ import annotations

import math
import traceback

import pytest

from quadfmu.core import Params, dynamics_el, dynamics_quat
from quadfmu.core.integrators import _A, _E, dopri_kernel, euler_kernel, rk4_kernel

RK4 = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
RK4_B = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def explicit_rk(f, y, u, h, a, b):
    """One explicit Runge-Kutta step, plainly: k_i = f(y + h sum_j a_ij k_j), y + h sum_i b_i k_i."""
    k = []
    for row in a:
        stage = [y[i] + h * sum(a_ij * k[j][i] for j, a_ij in enumerate(row)) for i in range(len(y))]
        k.append(f(tuple(stage), u))
    return tuple(y[i] + h * sum(b_j * k[j][i] for j, b_j in enumerate(b)) for i in range(len(y))), k


def close(a, b) -> bool:
    return all(math.isclose(x, z, rel_tol=1e-15, abs_tol=1e-15) for x, z in zip(a, b, strict=True))


# A tumbling, thrusting vehicle in both layouts: every state entry moves.
WRENCH = (5.0, 0.01, -0.02, 0.003)
CASES = {
    "euler_lagrange": (dynamics_el.make_rhs(Params()), (1.0, 2.0, 3.0, 0.5, -0.3, 0.2, 0.2, -0.1, 0.3, 0.4, -0.5, 0.6)),
    "quaternion": (dynamics_quat.make_rhs(Params(formulation=2)),
                   (1.0, 2.0, 3.0, 0.5, -0.3, 0.2, 0.9, 0.1, -0.3, 0.2, 0.4, -0.5, 0.6)),
}


@pytest.mark.parametrize("case", CASES)
def test_rk4_and_euler_kernels_equal_the_plain_tableau_loop(case):
    f, y = CASES[case]
    for h in (1e-3, 0.01, 0.1):
        plain, _ = explicit_rk(f, y, WRENCH, h, RK4, RK4_B)
        assert close(rk4_kernel(len(y))(f, y, WRENCH, h), plain), h
        plain, _ = explicit_rk(f, y, WRENCH, h, ((),), (1.0,))
        assert close(euler_kernel(len(y))(f, y, WRENCH, h), plain), h


@pytest.mark.parametrize("case", CASES)
def test_dormand_prince_kernel_equals_the_plain_tableau_loop(case):
    f, y = CASES[case]
    rtol, atol = 1e-6, 1e-9
    for h in (1e-3, 0.01, 0.1):
        y5, k = explicit_rk(f, y, WRENCH, h, _A[:6], _A[6])
        k7 = f(y5, WRENCH)
        error = [h * sum(e * kj[i] for e, kj in zip(_E, [*k, k7])) for i in range(len(y))]
        scale = max(abs(error[i]) / (atol + rtol * max(abs(y[i]), abs(y5[i]))) for i in range(len(y)))
        got_y, got_k7, got_scale = dopri_kernel(len(y))(f, y, WRENCH, h, f(y, WRENCH), rtol, atol)
        assert close(got_y, y5) and close(got_k7, k7), h
        assert math.isclose(got_scale, scale, rel_tol=1e-9), (h, got_scale, scale)  # a ratio of tiny numbers


@pytest.mark.parametrize("kernel", [rk4_kernel, euler_kernel, dopri_kernel])
def test_a_traceback_through_a_kernel_shows_its_source(kernel):
    def failing_rhs(state, wrench):
        raise ZeroDivisionError("from the right-hand side")

    args = (failing_rhs, (0.0,) * 12, WRENCH, 0.01) + ((((0.0,) * 12), 1e-6, 1e-9) if kernel is dopri_kernel else ())
    with pytest.raises(ZeroDivisionError) as info:
        kernel(12)(*args)
    text = "".join(traceback.format_exception(info.value))
    assert "<quadfmu " in text and "= f(" in text, text  # the kernel's frame and the line that called f
