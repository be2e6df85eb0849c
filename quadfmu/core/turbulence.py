"""Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797), generated exactly on the internal step grid.

Frozen turbulence carried past the vehicle at speed V (Taylor's hypothesis) has, per axis, the
one-sided temporal spectra (tau = L / V, integral = sigma^2)
    along the wind:   Phi_u(w) = sigma^2 (2 tau / pi) / (1 + (tau w)^2)
    across, vertical: Phi_v(w) = sigma^2 (tau / pi) (1 + 3 (tau w)^2) / (1 + (tau w)^2)^2
Phi_u is white noise through 1/(1 + tau s); Phi_v through (1 + sqrt(3) tau s)/(1 + tau s)^2,
realised here as the cascade x1' = (xi - x1)/tau, x2' = (x1 - x2)/tau with output
sqrt(3) x1 + (1 - sqrt(3)) x2 (partial fractions). Both linear filters are discretised exactly
(state transition e^(A h), noise covariance integral of e^(As) B B^T e^(A^T s) over [0, h]), so the
samples on the grid n h have the continuous process's joint distribution for any h. States are
kept at unit output variance; sigma scales the output, so intensity is tunable mid-run.

The noise of grid step n comes from a counter-based stream: block n // BLOCK of a
random.Random seeded with (seed, block), Box-Muller on random() (the one generator Python keeps
stable across versions). Any step's noise is found again from the seed alone, so the gust at
time t depends on the seed and the grid only, never on the host's communication steps, and a
scalar Vehicle and the numpy batch draw the same gusts for the same seed.

The gust is (u, v, w) in the mean-wind axes: u along the horizontal input wind (east when it
is calm), v 90 deg to its left, w up; turned into ENU with the input wind's direction.
"""

from __future__ import annotations

import math
import random
from functools import lru_cache

from .backend import SCALAR
from .params import Params

BLOCK = 4096  # grid steps per noise block
NOISE_PER_STEP = 5  # u, v1, v2, w1, w2
_SQRT3 = math.sqrt(3.0)


def turbulence_enabled(p: Params) -> bool:
    return p.turbulence_intensity > 0.0 or p.turbulence_intensity_z > 0.0


@lru_cache(maxsize=64)
def noise_block(seed: int, block: int) -> tuple:
    """BLOCK rows of NOISE_PER_STEP independent standard normals (a flat tuple, row-major)."""
    rng = random.Random((int(seed) << 32) | int(block))
    out = []
    for _ in range((BLOCK * NOISE_PER_STEP + 1) // 2):
        radius = math.sqrt(-2.0 * math.log(1.0 - rng.random()))
        angle = 2.0 * math.pi * rng.random()
        out.append(radius * math.cos(angle))
        out.append(radius * math.sin(angle))
    return tuple(out[:BLOCK * NOISE_PER_STEP])


def step_noise(seed: int, n: int) -> tuple:
    """The five normals of grid step n."""
    block, row = divmod(n, BLOCK)
    i = row * NOISE_PER_STEP
    return noise_block(seed, block)[i:i + NOISE_PER_STEP]


def _moments(a: float) -> tuple[float, float, float]:
    """J_k = integral over [0, a] of u^k e^(-2u) du, k = 0, 1, 2 (series where the closed form cancels)."""
    if a > 0.5:
        e = SCALAR.exp(-2.0 * a)
        return 0.5 * (1.0 - e), 0.25 * (1.0 - e * (1.0 + 2.0 * a)), 0.25 * (1.0 - e * (1.0 + 2.0 * a + 2.0 * a * a))
    j = [0.0, 0.0, 0.0]
    term = 1.0  # (-2)^n / n!
    for n in range(40):
        for k in range(3):
            j[k] += term * a ** (n + k + 1) / (n + k + 1)
        term *= -2.0 / (n + 1)
    return j[0], j[1], j[2]


def first_order_coefficients(h: float, tau: float) -> tuple[float, float]:
    """(e, s): z' = e z + s n keeps unit variance for the Dryden u filter."""
    a = h / tau
    return SCALAR.exp(-a), SCALAR.sqrt(-SCALAR.expm1(-2.0 * a))


def second_order_coefficients(h: float, tau: float) -> tuple[float, float, float, float, float]:
    """(e, a, l11, l21, l22) of the exact step of the Dryden v/w cascade (states scaled by sqrt(tau))."""
    a = h / tau
    j0, j1, j2 = _moments(a)
    l11 = SCALAR.sqrt(j0)
    l21 = j1 / l11
    l22 = SCALAR.sqrt(max(j2 - l21 * l21, 0.0))
    return SCALAR.exp(-a), a, l11, l21, l22


def coefficients(p: Params) -> tuple:
    """All filter coefficients for the parameters (along/across share L, vertical has L_z)."""
    tau_h = p.turbulence_length / p.turbulence_airspeed
    tau_z = p.turbulence_length_z / p.turbulence_airspeed
    return (*first_order_coefficients(p.h, tau_h), *second_order_coefficients(p.h, tau_h),
            *second_order_coefficients(p.h, tau_z))


def stationary_state(noise):
    """A draw of the five unit-variance filter states from their stationary distribution."""
    n0, n1, n2, n3, n4 = noise
    # stationary covariance of (x1, x2) scaled: [[1/2, 1/4], [1/4, 1/4]] = L L^T
    r = math.sqrt(0.5)
    return (n0, r * n1, 0.5 * r * n1 + 0.5 * r * n2, r * n3, 0.5 * r * n3 + 0.5 * r * n4)


def filter_step(z, noise, c):
    """One exact grid step of the five filter states (floats or arrays)."""
    zu, v1, v2, w1, w2 = z
    n0, n1, n2, n3, n4 = noise
    eu, su, ev, av, l11v, l21v, l22v, ew, aw, l11w, l21w, l22w = c
    return (
        eu * zu + su * n0,
        ev * v1 + l11v * n1,
        ev * (av * v1 + v2) + l21v * n1 + l22v * n2,
        ew * w1 + l11w * n3,
        ew * (aw * w1 + w2) + l21w * n3 + l22w * n4,
    )


def gust(z, sigma_h, sigma_z, wind_x, wind_y, xm=SCALAR):
    """The gust (ENU, m/s) of filter states z, in the axes of the horizontal input wind."""
    zu, v1, v2, w1, w2 = z
    u = sigma_h * zu
    v = sigma_h * (_SQRT3 * v1 + (1.0 - _SQRT3) * v2)
    w = sigma_z * (_SQRT3 * w1 + (1.0 - _SQRT3) * w2)
    speed = xm.sqrt(wind_x * wind_x + wind_y * wind_y)
    calm = speed <= 1e-9
    c = xm.where(calm, 1.0, wind_x / xm.maximum(speed, 1e-300))
    s = xm.where(calm, 0.0, wind_y / xm.maximum(speed, 1e-300))
    return c * u - s * v, s * u + c * v, w


class Turbulence:
    """Filter states of one vehicle on the grid, advanced on demand to the step asked for."""

    def __init__(self, p: Params) -> None:
        self.seed = p.turbulence_seed
        self.set_params(p)
        self.reset()

    def set_params(self, p: Params) -> None:
        self.params = p
        self.c = coefficients(p)

    def reset(self) -> None:
        self.n = 0
        self.z = stationary_state(step_noise(self.seed, 0))

    def states_at(self, n: int) -> tuple:
        """Filter states of grid step n (n >= the last one asked for)."""
        while self.n < n:
            self.n += 1
            self.z = filter_step(self.z, step_noise(self.seed, self.n), self.c)
        return self.z

    def gust_at(self, n: int, wind_x: float, wind_y: float) -> tuple:
        p = self.params
        return gust(self.states_at(n), p.turbulence_intensity, p.turbulence_intensity_z, wind_x, wind_y)

    def snapshot(self) -> list:
        return [self.n, *self.z]

    def restore(self, snap: list) -> None:
        self.n = int(snap[0])
        self.z = tuple(snap[1:])


class BatchTurbulence:
    """Filter states of N vehicles (arrays); vehicles with the same seed get the same gusts."""

    def __init__(self, p, seeds) -> None:
        import numpy as np

        self._np = np
        seeds = np.asarray(seeds, dtype=np.int64)
        self.unique, self.which = np.unique(seeds, return_inverse=True)
        self.block = -1
        self.noise = None
        self.n = 0
        rows = [stationary_state(step_noise(int(s), 0)) for s in self.unique]
        self.z = tuple(np.array(col)[self.which] for col in zip(*rows))

    def _step_noise(self, n: int) -> tuple:
        np = self._np
        block, row = divmod(n, BLOCK)
        if block != self.block:
            self.noise = np.array([noise_block(int(s), block) for s in self.unique]).reshape(
                len(self.unique), BLOCK, NOISE_PER_STEP)
            self.block = block
        if len(self.unique) == 1:  # one seed for all: plain floats broadcast, no (N, 5) gather per step
            return tuple(float(x) for x in self.noise[0, row])
        return tuple(self.noise[self.which, row, :].T)

    def states_at(self, n: int, c) -> tuple:
        while self.n < n:
            self.n += 1
            self.z = filter_step(self.z, self._step_noise(self.n), c)
        return self.z
