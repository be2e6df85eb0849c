"""Speed of the physics core, measured in one run: `python benchmarks/core.py`.

Prints
- microseconds per RK4 step for one vehicle (the unrolled rk4_kernel on the float rhs, EL and
  quaternion) and per internal step of a closed-loop Vehicle.advance (mode 1, EL);
- nanoseconds per vehicle-step of simulate_batch (mode 1, EL, RK4) for N = 1e3, 1e4, 1e5, and of
  the batch RK4 kernel alone (rk4_kernel on numpy arrays, the same step without the controller);
- the ratio to a naive numpy-matrix implementation of the same EL RK4 step (B, W, J, C built as
  np.array matrices, eta_ddot from np.linalg.solve), for one vehicle and for a batch (a loop over
  vehicles of the naive step, timed on a few hundred and extrapolated per vehicle-step).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from quadfmu.core import InitialConditions, Inputs, Params, Vehicle, dynamics_el, dynamics_quat, states
from quadfmu.core.backend import ARRAY
from quadfmu.core.integrators import rk4_kernel
from quadfmu.core.simulate import simulate_batch

P = Params()
H = P.h
STATE = (0.1, -0.2, 5.0, 0.3, 0.1, -0.2, 0.3, -0.2, 0.5, -0.6, -2.4, 3.0)
WRENCH = (P.m * P.g + 1.0, 0.01, -0.02, 0.003)


def best_of(fn, repeats=3):
    """Smallest wall time of `repeats` calls of fn() (s)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# --- naive reference: the textbook matrix form of the same corrected EL equations ------------
def naive_rhs(s, wrench, p=P):
    """EL right-hand side with explicit numpy matrices and a general linear solve."""
    ph, th, ps = s[6:9]
    eta_dot = s[9:12]
    sph, cph, sth, cth, sps, cps = np.sin(ph), np.cos(ph), np.sin(th), np.cos(th), np.sin(ps), np.cos(ps)
    B = np.array([[cps * cth, sph * sth * cps - sps * cph, sph * sps + sth * cph * cps],
                  [sps * cth, sph * sps * sth + cph * cps, -sph * cps + sps * sth * cph],
                  [-sth, sph * cth, cph * cth]])
    W = np.array([[1.0, 0.0, -sth], [0.0, cph, sph * cth], [0.0, -sph, cph * cth]])
    inertia = np.diag([p.Ixx, p.Iyy, p.Izz])
    J = W.T @ inertia @ W
    dph, dth, dps = eta_dot
    a = p.Iyy - p.Izz
    mix = p.Ixx - p.Iyy * sph**2 - p.Izz * cph**2
    c12 = a * (dth * cph * sph + dps * (sph**2 - cph**2) * cth) - p.Ixx * dps * cth
    c13 = -a * dps * cph * sph * cth**2
    c23 = -dps * sth * cth * mix
    C = np.array([
        [0.0, c12, c13],
        [-c12, -a * dph * cph * sph, c23],
        [-c13 - p.Ixx * dth * cth, -a * (dth * cph * sph * sth + dph * (sph**2 - cph**2) * cth) - c23,
         a * dph * cph * sph * cth**2 + dth * cth * sth * mix],
    ])
    thrust = wrench[0]
    tau = np.asarray(wrench[1:4])
    xi_ddot = B @ np.array([0.0, 0.0, thrust]) / p.m - np.array([0.0, 0.0, p.g])
    eta_ddot = np.linalg.solve(J, W.T @ tau - C @ eta_dot)
    return np.concatenate((s[3:6], xi_ddot, eta_dot, eta_ddot))


def naive_rk4(s, wrench, h):
    k1 = naive_rhs(s, wrench)
    k2 = naive_rhs(s + 0.5 * h * k1, wrench)
    k3 = naive_rhs(s + 0.5 * h * k2, wrench)
    k4 = naive_rhs(s + h * k3, wrench)
    return s + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)


def main() -> None:
    t_start = time.perf_counter()
    rows: list[tuple[str, float, str]] = []

    # --- one vehicle, bare RK4 step -------------------------------------------------------
    el_rhs, el_step = dynamics_el.make_rhs(P), rk4_kernel(12)
    q_rhs, q_step = dynamics_quat.make_rhs(P), rk4_kernel(13)
    q_state = states.el_to_quaternion_state(STATE)
    n_single = 20000

    def loop_el():
        s = STATE
        for _ in range(n_single):
            s = el_step(el_rhs, s, WRENCH, H)

    def loop_q():
        s = q_state
        for _ in range(n_single):
            s = q_step(q_rhs, s, WRENCH, H)

    us_el = best_of(loop_el) / n_single * 1e6
    us_q = best_of(loop_q) / n_single * 1e6
    rows.append(("RK4 step, 1 vehicle, EL (rk4_kernel)", us_el, "us/step"))
    rows.append(("RK4 step, 1 vehicle, quaternion (rk4_kernel)", us_q, "us/step"))

    # --- one vehicle, closed loop ---------------------------------------------------------
    steps_closed = 5000
    initial = InitialConditions(euler=(-0.8, -0.28, 0.0), euler_rates=(-0.6, -2.4, 3.0))
    for formulation, label in ((1, "EL"), (2, "quaternion")):
        vehicle = Vehicle(P.with_values(formulation=formulation), initial)
        inputs = Inputs(mode=1)

        def closed(v=vehicle, u=inputs):
            v.reset()
            v.advance(u, steps_closed * H)

        us = best_of(closed) / steps_closed * 1e6
        rows.append((f"Vehicle.advance mode 1, {label}, per internal step", us, "us/step"))

    # --- naive single step ----------------------------------------------------------------
    s_np, w_np = np.array(STATE), np.array(WRENCH)
    # the two implementations compute the same derivative (relative) and the same step (absolute)
    core_rhs = np.array(el_rhs(STATE, WRENCH))
    agreement_rhs = np.abs(core_rhs - naive_rhs(s_np, w_np)).max() / np.abs(core_rhs).max()
    agreement = np.abs(np.array(el_step(el_rhs, STATE, WRENCH, H)) - naive_rk4(s_np, w_np, H)).max()
    n_naive = 2000

    def loop_naive():
        s = s_np
        for _ in range(n_naive):
            s = naive_rk4(s, w_np, H)

    us_naive = best_of(loop_naive) / n_naive * 1e6
    rows.append(("RK4 step, 1 vehicle, EL naive numpy matrices", us_naive, "us/step"))

    # --- batch --------------------------------------------------------------------------
    batch_steps = 50
    rng = np.random.default_rng(0)
    batch_rows = []
    for n in (1_000, 10_000, 100_000):
        init = np.tile(np.array(STATE)[:, None], (1, n)) + rng.uniform(-0.05, 0.05, (12, n))
        inputs = {"mode": 1}
        t_batch = best_of(lambda init=init, inputs=inputs: simulate_batch(P, init, inputs, batch_steps * H),
                          repeats=2 if n < 100_000 else 1)
        rhs_a = dynamics_el.make_rhs(P, ARRAY)
        s_a = tuple(init)
        w_a = tuple(np.full(n, w) for w in WRENCH)

        def kernel_loop(s=s_a, w=w_a, rhs_a=rhs_a):
            for _ in range(batch_steps):
                s = el_step(rhs_a, s, w, H)

        t_kernel = best_of(kernel_loop, repeats=2 if n < 100_000 else 1)
        batch_rows.append((n, t_batch / (n * batch_steps) * 1e9, t_kernel / (n * batch_steps) * 1e9))

    # naive batch: a loop over vehicles of the naive step, timed on a few hundred vehicles
    n_loop = 300
    states_loop = [np.array(STATE) + rng.uniform(-0.05, 0.05, 12) for _ in range(n_loop)]

    def naive_batch_step():
        for i in range(n_loop):
            states_loop[i] = naive_rk4(states_loop[i], w_np, H)

    ns_naive_batch = best_of(naive_batch_step) / n_loop * 1e9

    # --- report -------------------------------------------------------------------------
    print("quadfmu physics core benchmark (one run; best of a few repeats)")
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}")
    print(f"core vs naive EL: rhs agree to {agreement_rhs:.1e} (relative), one RK4 step to {agreement:.1e} (abs)")
    print()
    print(f"{'single vehicle':<52} {'value':>10}  unit")
    for name, value, unit in rows:
        print(f"{name:<52} {value:>10.2f}  {unit}")
    print(f"{'ratio naive / core, RK4 step EL':<52} {us_naive / us_el:>10.1f}  x")
    print()
    print(f"batch (EL, RK4, {batch_steps} steps); ns per vehicle-step; naive loop = {ns_naive_batch:,.0f} ns")
    print(f"{'N':>8} {'simulate_batch':>15} {'kernel only':>12} {'naive/batch':>12} {'naive/kernel':>13}")
    for n, ns_batch, ns_kernel in batch_rows:
        print(f"{n:>8,} {ns_batch:>15,.1f} {ns_kernel:>12,.1f} {ns_naive_batch / ns_batch:>12.0f} "
              f"{ns_naive_batch / ns_kernel:>13.0f}")
    print()
    print("simulate_batch runs mode 1: attitude PID, position-hold setpoints and mixer on every step;")
    print("the naive loop and the kernel-only column are the open-loop RK4 dynamics step alone.")
    print(f"total benchmark time {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main()
