"""Integrators over state tuples (floats or arrays): explicit Euler (the paper's),
semi-implicit Euler (the seed author's code), classic RK4, and adaptive Dormand-Prince RK45.

Each takes a right-hand side f(state, wrench) with the wrench held over the step. The fixed-step
kernels are unrolled per state size once, at first use, so a step does no per-element Python
loop. Their source is registered with linecache under a name like <quadfmu rk4_step n=12>, so a
traceback through a kernel shows its lines (tests check each against a plain tableau loop).
"""

from __future__ import annotations

import linecache
import math
from functools import cache

from .errors import DivergenceError


def _compiled(name: str, n: int, source: str) -> object:
    """Compile a generated kernel; its source goes to linecache so tracebacks can show it."""
    filename = f"<quadfmu {name} n={n}>"
    lines = [line + "\n" for line in source.splitlines()]
    linecache.cache[filename] = (len(source), None, lines, filename)  # mtime None: checkcache keeps it
    namespace: dict = {}
    exec(compile(source, filename, "exec"), namespace)  # noqa: S102 - generated from the templates here
    return namespace[name]


def _unrolled(name: str, n: int, body: list[str]) -> object:
    """Compile one fixed-step kernel for states of n entries from the lines in body."""
    src = [f"def {name}(f, y, u, h):"] + ["    " + line for line in body]
    return _compiled(name, n, "\n".join(src))


def _names(prefix: str, n: int) -> str:
    return ", ".join(f"{prefix}{i}" for i in range(n))


@cache
def euler_kernel(n: int):
    """y + h f(y)."""
    return _unrolled("euler_step", n, [
        f"({_names('y', n)},) = y",
        f"({_names('a', n)},) = f(y, u)",
        "return (" + ", ".join(f"y{i} + h * a{i}" for i in range(n)) + ",)",
    ])


@cache
def rk4_kernel(n: int):
    """Classic fourth-order Runge-Kutta."""
    y = [f"y{i}" for i in range(n)]

    def stage(k: str, factor: str) -> str:
        return "(" + ", ".join(f"{y[i]} + {factor} * {k}{i}" for i in range(n)) + ",)"

    return _unrolled("rk4_step", n, [
        f"({_names('y', n)},) = y",
        "hh = 0.5 * h",
        f"({_names('a', n)},) = f(y, u)",
        f"({_names('b', n)},) = f({stage('a', 'hh')}, u)",
        f"({_names('c', n)},) = f({stage('b', 'hh')}, u)",
        f"({_names('d', n)},) = f({stage('c', 'h')}, u)",
        "h6 = h / 6.0",
        "return (" + ", ".join(
            f"y{i} + h6 * (a{i} + 2.0 * (b{i} + c{i}) + d{i})" for i in range(n)) + ",)",
    ])


def euler_step(f, y, u, h):
    """One explicit Euler step."""
    return euler_kernel(len(y))(f, y, u, h)


def rk4_step(f, y, u, h):
    """One RK4 step."""
    return rk4_kernel(len(y))(f, y, u, h)


def semi_implicit_euler_step(f, y, u, h, velocity_slots, position_slots):
    """Velocities first from f(y), then positions from the updated velocities (symplectic Euler)."""
    d = f(y, u)
    advanced = list(y)
    for i in velocity_slots:
        advanced[i] = y[i] + h * d[i]
    d2 = f(tuple(advanced), u)
    for i in position_slots:
        advanced[i] = y[i] + h * d2[i]
    return tuple(advanced)


# --- Dormand-Prince 5(4) with FSAL and standard step control --------------------------------
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
# 5th-order weights are _A[6]; E = b5 - b4 gives the embedded error estimate.
_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


@cache
def dopri_kernel(n: int):
    """One Dormand-Prince try: (f, y, u, h, k1, rtol, atol) -> (y5, k7, error norm); unrolled."""
    y = [f"y{i}" for i in range(n)]
    body = [f"({_names('y', n)},) = y", f"({_names('k1_', n)},) = k1"]
    for stage in range(1, 7):
        terms = [(repr(a), f"k{j + 1}_") for j, a in enumerate(_A[stage]) if a]
        args = ", ".join(y[i] + " + h * (" + " + ".join(f"{a} * {k}{i}" for a, k in terms) + ")" for i in range(n))
        if stage < 6:
            body.append(f"({_names(f'k{stage + 1}_', n)},) = f(({args},), u)")
        else:
            body.append(f"y_new = ({args},)")
            body.append(f"({_names('k7_', n)},) = f(y_new, u)")
    errors = [(repr(e), f"k{j + 1}_") for j, e in enumerate(_E) if e]
    body.append(f"({_names('n', n)},) = y_new")
    error = [" + ".join(f"{e} * {k}{i}" for e, k in errors) for i in range(n)]
    body.append("scale = max((" + ", ".join(
        f"abs(h * ({error[i]})) / (atol + rtol * max(abs(y{i}), abs(n{i})))" for i in range(n)) + "))")
    body.append(f"return y_new, ({_names('k7_', n)},), scale")
    src = ["def dopri_try(f, y, u, h, k1, rtol, atol):"] + ["    " + line for line in body]
    return _compiled("dopri_try", n, "\n".join(src))


RK45_MAX_STEPS = 100000  # accepted plus rejected tries in one rk45_advance
RK45_TOO_MANY = "RK45 needed more than {max_steps} steps (stiff or singular)"
RK45_UNDERFLOW = "RK45 step size underflow (stiff or singular)"


def rk45_advance(f, y, u, span, h_guess, h_max, rtol, atol=None, max_steps=RK45_MAX_STEPS):
    """Integrate exactly over `span` with adaptive steps <= h_max; returns (y, next step guess,
    accepted steps, rejected steps). The last step is shortened to land on the end exactly."""
    if atol is None:
        atol = rtol * 1e-3
    t, n_ok, n_bad = 0.0, 0, 0
    h = min(h_guess, h_max)
    k1 = f(y, u)
    attempt = dopri_kernel(len(y))
    while span - t > 1e-15 * max(1.0, span):
        if n_ok + n_bad >= max_steps:
            raise DivergenceError(RK45_TOO_MANY.format(max_steps=max_steps))
        last = h >= span - t
        step = span - t if last else h
        y_new, k7, scale = attempt(f, y, u, step, k1, rtol, atol)
        if not math.isfinite(scale):
            scale = 1e10
        factor = 5.0 if scale == 0.0 else min(5.0, max(0.2, 0.9 * scale ** -0.2))
        if scale <= 1.0:
            t = span if last else t + step
            y, k1 = y_new, k7
            n_ok += 1
            # A last step shortened to hit the end says little about the next one: keep h.
            if not (last and step < h):
                h = min(h_max, step * factor)
        else:
            n_bad += 1
            h = step * factor
            if h < 1e-14 * max(1.0, span):
                raise DivergenceError(RK45_UNDERFLOW)
    return y, h, n_ok, n_bad
