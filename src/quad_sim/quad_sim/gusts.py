"""Dryden gusts on the steady wind, beyond the paper (docs/simulator.md, 'Gusts').

The Dryden turbulence of MIL-F-8785C at low altitude (below 1000 ft): three independent
components in the mean wind's axes, u along its horizontal direction, v across it, w up,
each a linear filter of white noise whose time scale is its length scale over the airspeed
``V`` (the steady wind's speed, at least ``MIN_AIRSPEED``: a hovering vehicle sees the
turbulence the mean wind carries past it):

- u, first order: ``H_u(s) = sigma_u sqrt(2 T_u) / (1 + T_u s)``, ``T_u = L_u / V``;
- v, w, second order: ``H(s) = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2``, ``T = L / V``;

with ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``L_w = h`` and ``sigma_w = 0.1 W20``,
``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` (h and L in ft, here in m).

Each filter is discretized exactly for the step: its state is a Gauss-Markov process whose
transition ``e^{A dt}`` and noise covariance ``Q = int_0^dt e^{As} B B^T e^{A^T s} ds`` are
closed forms, and it starts in its stationary distribution, so every sample has the model's
variance and the autocorrelation is the model's at every lag that is a multiple of the step.
The gusts are a function of the seed and the step: ``numpy``'s PCG64 from the seed draws
five normal numbers a step (one for u, two for v and w each).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from apf_world.air import GUST_LEVELS, NO_GUSTS

FOOT = 0.3048  # m
MIN_ALTITUDE = 10.0 * FOOT  # the low-altitude model's range: 10 to 1000 ft
MAX_ALTITUDE = 1000.0 * FOOT
MIN_AIRSPEED = 1.0  # m/s: the filters' airspeed in still air
_BLOCK = 4096  # noise drawn per block of steps: the same numbers whatever the calls


@dataclass(frozen=True)
class DrydenScales:
    """The Dryden model's intensities (m/s) and length scales (m) of u, v, w at an altitude."""

    sigma: tuple[float, float, float]
    length: tuple[float, float, float]


def dryden_scales(level: str, altitude: float) -> DrydenScales:
    """MIL-F-8785C's low-altitude sigma and L for a level of ``GUST_LEVELS`` at ``altitude``
    (m, clipped to 10-1000 ft)."""
    h = min(max(altitude, MIN_ALTITUDE), MAX_ALTITUDE) / FOOT
    base = 0.177 + 0.000823 * h
    length_u = h / base**1.2 * FOOT
    sigma_w = 0.1 * GUST_LEVELS[level]
    sigma_u = sigma_w / base**0.4
    return DrydenScales((sigma_u, sigma_u, sigma_w), (length_u, length_u, h * FOOT))


def _incomplete_gamma(n: int, x: float) -> float:
    """The regularized lower incomplete gamma P(n + 1, x) = 1 - e^-x sum_{k<=n} x^k / k!,
    by its series below 1 (where the difference would cancel)."""
    if x >= 1.0:
        return 1.0 - math.exp(-x) * sum(x**k / math.factorial(k) for k in range(n + 1))
    term = x ** (n + 1) / math.factorial(n + 1)
    total = 0.0
    k = n + 1
    while term > 1e-18 * total or total == 0.0:
        total += term
        k += 1
        term *= x / k
    return math.exp(-x) * total


def _second_order(sigma: float, tau: float, dt: float) -> tuple[np.ndarray, ...]:
    """The exact discrete form of ``sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2`` with the
    state ``x1' = x2, x2' = -a^2 x1 - 2 a x2 + noise`` (a = 1/T): the transition, the
    Cholesky factor of the step's noise covariance and the output row."""
    a = 1.0 / tau
    e = math.exp(-a * dt)
    transition = e * np.array([[1.0 + a * dt, dt], [-a * a * dt, 1.0 - a * dt]])
    # int_0^dt s^n e^{-2as} ds = n! / (2a)^{n+1} P(n + 1, 2 a dt)
    i0, i1, i2 = (
        math.factorial(n) / (2.0 * a) ** (n + 1) * _incomplete_gamma(n, 2.0 * a * dt)
        for n in range(3)
    )
    # e^{As} B = e^{-as} [s, 1 - a s]
    q11 = i2
    q12 = i1 - a * i2
    q22 = i0 - 2.0 * a * i1 + a * a * i2
    factor = np.linalg.cholesky(np.array([[q11, q12], [q12, q22]]))
    k = sigma * math.sqrt(tau)
    output = np.array([k * a * a, k * a * math.sqrt(3.0)])
    return transition, factor, output


class DrydenGusts:
    """Seeded Dryden gusts (world frame, m/s) at a fixed step ``dt``, one sample a step.

    :meth:`next` gives the gust over the next step; the n-th call gives the same vector
    for the same level, seed, altitude, mean wind and step.
    """

    def __init__(
        self,
        level: str,
        seed: int,
        altitude: float,
        mean_wind: Sequence[float],
        dt: float,
    ) -> None:
        if level == NO_GUSTS or level not in GUST_LEVELS:
            raise ValueError(f'gusts: expected one of {", ".join(GUST_LEVELS)}, got {level!r}')
        if not math.isfinite(dt) or dt <= 0.0:
            raise ValueError(f'dt: must be positive, got {dt}')
        self.scales = scales = dryden_scales(level, altitude)
        wx, wy, wz = (float(w) for w in mean_wind)
        self.airspeed = max(math.sqrt(wx * wx + wy * wy + wz * wz), MIN_AIRSPEED)
        horizontal = math.hypot(wx, wy)
        # u along the mean wind's horizontal direction (x in still air), v to its left, w up.
        cx, cy = (wx / horizontal, wy / horizontal) if horizontal > 0.0 else (1.0, 0.0)
        self._heading = cx, cy
        self.dt = float(dt)
        tau = [length / self.airspeed for length in scales.length]
        self._a_u = math.exp(-dt / tau[0])
        self._b_u = scales.sigma[0] * math.sqrt(1.0 - self._a_u * self._a_u)
        self._fv = self._plain(_second_order(scales.sigma[1], tau[1], dt))
        self._fw = self._plain(_second_order(scales.sigma[2], tau[2], dt))
        self._rng = np.random.Generator(np.random.PCG64(seed))
        # The stationary start: u ~ N(0, sigma_u^2); x1, x2 with variances T^3/4 and T/4.
        start = self._rng.standard_normal(5).tolist()
        self._u = scales.sigma[0] * start[0]
        self._xv = [math.sqrt(tau[1] ** 3 / 4.0) * start[1], math.sqrt(tau[1] / 4.0) * start[2]]
        self._xw = [math.sqrt(tau[2] ** 3 / 4.0) * start[3], math.sqrt(tau[2] / 4.0) * start[4]]
        self._noise: list[list[float]] = []
        self._used = 0

    @staticmethod
    def _plain(filter_: tuple[np.ndarray, ...]) -> tuple[float, ...]:
        """A second-order filter's transition, noise factor (lower) and output as floats."""
        transition, factor, output = filter_
        low = factor.tolist()
        return (*transition.ravel().tolist(), low[0][0], low[1][0], low[1][1], *output.tolist())

    @staticmethod
    def _step(x: list[float], f: tuple[float, ...], n1: float, n2: float) -> float:
        """The filter's output now; its state ``x`` steps on in place."""
        t11, t12, t21, t22, l11, l21, l22, c1, c2 = f
        x1, x2 = x
        x[0] = t11 * x1 + t12 * x2 + l11 * n1
        x[1] = t21 * x1 + t22 * x2 + l21 * n1 + l22 * n2
        return c1 * x1 + c2 * x2

    def next(self) -> tuple[float, float, float]:
        """The gust over the next step (world frame, m/s), then the filters step on."""
        if self._used == len(self._noise):
            self._noise = self._rng.standard_normal((_BLOCK, 5)).tolist()
            self._used = 0
        n = self._noise[self._used]
        self._used += 1
        u = self._u
        self._u = self._a_u * u + self._b_u * n[0]
        v = self._step(self._xv, self._fv, n[1], n[2])
        w = self._step(self._xw, self._fw, n[3], n[4])
        cx, cy = self._heading
        return cx * u - cy * v, cy * u + cx * v, w

    def samples(self, count: int) -> np.ndarray:
        """(count, 3): the next ``count`` gusts, world frame, m/s."""
        return np.array([self.next() for _ in range(count)]).reshape(count, 3)


class GustyWind:
    """The wind over each physics step: the steady ``wind`` plus :class:`DrydenGusts`."""

    def __init__(self, wind: Sequence[float], gusts: DrydenGusts) -> None:
        self.wind = tuple(float(w) for w in wind)
        self.gusts = gusts
        self.last = self.wind  # the wind over the last step drawn (the steady one before)

    def winds(self, steps: int) -> list[tuple[float, float, float]]:
        """The wind (world frame, m/s) over each of the next ``steps`` physics steps."""
        wx, wy, wz = self.wind
        out = []
        for _ in range(steps):
            gx, gy, gz = self.gusts.next()
            out.append((wx + gx, wy + gy, wz + gz))
        if out:
            self.last = out[-1]
        return out


def gusty_wind(
    level: str, seed: int, altitude: float, wind: Sequence[float], dt: float
) -> GustyWind | None:
    """The gusty wind of a level on the steady ``wind`` at ``altitude`` (m) with physics
    step ``dt``; None for ``none`` (the steady wind alone)."""
    if level == NO_GUSTS:
        return None
    return GustyWind(wind, DrydenGusts(level, seed, altitude, wind, dt))
