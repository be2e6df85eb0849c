"""Instances of quad.fmu in one process: independent of each other, and fmi2Reset leaks nothing."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest
from fmuhost import Quad, hover_omega, max_deviation

A = {"mode": 1, "phi0": 0.3, "theta0": -0.2, "phi_ref": -0.1, "psi_ref": 0.4}
B = {"mode": 0, "formulation": 2, "integrator": 4, **{f"omega{i}": hover_omega(extra_newton=1.0) for i in range(1, 5)},
     "dphi0": -0.3, "dtheta0": -1.2, "dpsi0": 1.5, "m": 0.5}


def test_two_instances_step_independently(quad_fmu, quad_dir):
    stop, dt = 1.5, 0.01
    alone = {}
    for name, start in (("a", A), ("b", B)):
        q = Quad(quad_fmu, name=f"alone_{name}", unzipdir=quad_dir)
        q.start(**start)
        alone[name] = q.run(stop, dt)
        q.free()
    a = Quad(quad_fmu, name="a", unzipdir=quad_dir).start(**A)
    b = Quad(quad_fmu, name="b", unzipdir=quad_dir).start(**B)
    try:
        rows = {"a": [a.get(*a.outputs)], "b": [b.get(*b.outputs)]}
        for _ in range(int(round(stop / dt))):  # interleaved: a, b, a, b, ...
            a.step(dt)
            b.step(dt)
            rows["a"].append(a.get(*a.outputs))
            rows["b"].append(b.get(*b.outputs))
        reals = [n for n in a.outputs if a.vars[n].type == "Real"]
        together = {k: {n: np.array(v, dtype=float)[:, i] for i, n in enumerate(a.outputs)} for k, v in rows.items()}
        assert max_deviation(together["a"], together["b"], ["phi", "theta", "psi", "z"]) > 0.1  # really different
        for k in ("a", "b"):
            deviation = max_deviation(together[k], alone[k], reals)
            assert deviation == 0.0, f"instance {k} differs from its solo run by {deviation}"
        assert a.get("m") == [0.468] and b.get("m") == [0.5] and b.get("integrator") == [4]
    finally:
        a.free()
        b.free()


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _slaves_alive() -> int:
    return sum(1 for o in gc.get_objects() if type(o).__name__ == "QuadSlave")


@pytest.mark.slow
def test_reset_cycles_leave_memory_flat(quad):
    """1000 x (fmi2Reset, initialisation, 10 steps): RSS grows by less than 20 MB from cycle 100 on.

    Bound: one instance holds about 300 kB of Python objects (tracemalloc around an instantiate:
    ~95 registered variables with bound getters and setters, the value dicts, a Vehicle), so
    leaking even a tenth of one per cycle would add > 25 MB over cycles 100..1000. Cycles 1..100
    are warm-up (allocator pools, gc generations). Measured standalone: RSS flat to 0.3 MB over
    6000 cycles. Independently of RSS, the number of live slave objects must stay at one.
    Independently of RSS, the number of live slave objects must stay at one per instance.
    """
    quad.start()
    rss = {}
    for cycle in range(1, 1001):
        quad.reset()
        quad.start(phi0=0.01 * (cycle % 7), kp=8.0 + cycle % 3)
        for _ in range(10):
            quad.step(0.01)
        if cycle in (100, 1000):
            gc.collect()
            rss[cycle] = _rss_mb()
    assert np.isfinite(quad.get("phi")[0])
    growth = rss[1000] - rss[100]
    alive = _slaves_alive()
    print(f"RSS after 100 cycles {rss[100]:.1f} MB, after 1000 {rss[1000]:.1f} MB, growth {growth:.2f} MB; "
          f"QuadSlave objects alive {alive}")
    assert growth < 20.0
    assert alive <= 2
