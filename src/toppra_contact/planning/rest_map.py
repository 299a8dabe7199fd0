r"""A reparameterization of each rest-to-rest piece that makes "rest to third order" a regular point.

With a jerk or torque-rate limit the tool must leave and reach every rest point with
:math:`\dot s = \ddot s = 0` (so that :math:`\dot q = \ddot q = 0` and the command torque
is continuous). The fastest such start has a bounded third derivative, :math:`s - s_a
\propto t^3`, so :math:`\dot s^2 \propto (s - s_a)^{4/3}`: singular in s, where no
polynomial model of :math:`\dot s^2(s)` on a grid interval can follow it (the paper's
phase plane, Section 4.3, in the variable s). On a piece :math:`[s_a, s_b]` of length
:math:`\ell` we therefore plan in a parameter :math:`\xi \in [s_a, s_b]` with

.. math::

    s(\xi) = s_a + \ell R\!\left(\frac{\xi - s_a}{\ell}\right), \qquad
    R'(z) = \frac{1}{1 - 0.8\lambda}
    \begin{cases} p(z/\lambda) & z < \lambda \\ 1 & \lambda \le z \le 1 - \lambda \\
    p((1 - z)/\lambda) & z > 1 - \lambda \end{cases},
    \qquad p(t) = 6t^2 - 8t^3 + 3t^4,

so that :math:`R'(0) = R''(0) = 0`, :math:`R'''(0) = 12 / (\lambda^2 (1 - 0.8\lambda)) > 0`,
the same at :math:`z = 1`, and R is :math:`C^3` (p(1) = 1, p'(1) = p''(1) = 0; only
:math:`R^{(4)}` jumps at :math:`z = \lambda, 1 - \lambda`, which the planner puts on its grid).
Then :math:`\dot s = s'(\xi) \dot\xi` and :math:`\ddot s = s' \ddot\xi + s'' \dot\xi^2` vanish at
the ends for any finite :math:`\dot\xi, \ddot\xi`: the rest conditions hold by construction, and
the constant-jerk start :math:`s \propto t^3` is :math:`\xi \propto t`, a regular motion with
:math:`\dot\xi(0) > 0`. In :math:`\xi` the squared speed :math:`\dot\xi^2` is smooth up to the
ends, and the third-order planner (:mod:`.third_order`) models it there as anywhere else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fraction of a piece taken by each end's ramp of s'(xi): long enough that a jerk-limited start
#: (s ~ t^3) lies inside it on the shipped tasks, short enough that the grid stays near-uniform in s
#: elsewhere. Any value in (0, 1/2] gives the same plan in the limit of a fine grid.
RAMP_FRACTION = 0.3
_NORM = 1.0 - 0.8 * RAMP_FRACTION  # the integral of R' over [0, 1] before normalization


def _p(t: np.ndarray, order: int) -> np.ndarray:
    """p(t) = 6t^2 - 8t^3 + 3t^4 and its derivatives (order 0 to 3)."""
    if order == 0:
        return t**2 * (6.0 - 8.0 * t + 3.0 * t**2)
    if order == 1:
        return 12.0 * t * (1.0 - t) ** 2
    if order == 2:
        return 12.0 - 48.0 * t + 36.0 * t**2
    return -48.0 + 72.0 * t


def _p_integral(t: np.ndarray) -> np.ndarray:
    """The integral of p from 0 to t."""
    return t**3 * (2.0 - 2.0 * t + 0.6 * t**2)


@dataclass(frozen=True)
class RestMap:
    """s(xi) on one rest-to-rest piece [s_a, s_b]: xi and s agree at both ends (see the module)."""

    s_a: float
    s_b: float
    ramp: float = RAMP_FRACTION

    @property
    def length(self) -> float:
        return self.s_b - self.s_a

    @property
    def joints(self) -> np.ndarray:
        """The two xi where R^(4) jumps (the ends of the ramps): gridpoints of the plan."""
        return self.s_a + self.length * np.array([self.ramp, 1.0 - self.ramp])

    def _norm(self) -> float:
        return 1.0 - 0.8 * self.ramp

    def derivatives(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """s(xi), s'(xi), s''(xi), s'''(xi) for xi in [s_a, s_b]."""
        xi = np.asarray(xi, dtype=float)
        L, lam, k = self.length, self.ramp, 1.0 / self._norm()
        z = np.clip((xi - self.s_a) / L, 0.0, 1.0)
        head, tail = z < lam, z > 1.0 - lam
        t = np.where(head, z / lam, np.where(tail, (1.0 - z) / lam, 1.0))
        d1 = k * np.where(head | tail, _p(t, 0), 1.0)
        sign = np.where(tail, -1.0, 1.0)  # d/dz of p((1 - z)/lam) = -p'/lam
        d2 = k * np.where(head | tail, sign * _p(t, 1) / lam, 0.0) / L
        d3 = k * np.where(head | tail, _p(t, 2) / lam**2, 0.0) / L**2
        # R(z): the head's integral, the plateau's length, the tail's by symmetry (R(1) = 1)
        head_area = lam * 0.6  # the integral of p over [0, 1], times lam
        R = np.where(
            head,
            lam * _p_integral(t),
            np.where(tail, self._norm() - lam * _p_integral(t), head_area + (z - lam)),
        ) * k
        s = self.s_a + L * R
        return s, d1, d2, d3

    def inverse(self, s: np.ndarray) -> np.ndarray:
        """xi(s), by bisection (R is increasing; Newton would crawl at the ends' triple zeros of s')."""
        s = np.clip(np.asarray(s, dtype=float), self.s_a, self.s_b)
        lo, hi = np.full(s.shape, self.s_a), np.full(s.shape, self.s_b)
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            below = self.derivatives(mid)[0] < s
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        return 0.5 * (lo + hi)
