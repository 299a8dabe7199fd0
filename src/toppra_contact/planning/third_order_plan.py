r"""A plan with bounded jerk: the third-order planner's law on each grid interval, and its state at any time.

On each grid interval i of a rest-to-rest piece the planner (:mod:`.third_order`) works in the
reparameterized :math:`\xi` (:mod:`.rest_map`) with :math:`x = \dot\xi^2`, :math:`u = \ddot\xi`
and, with :math:`\theta = (\xi - \xi_i)/\Delta_i \in [0, 1]`,

.. math::

    u(\theta) = u_i + (u_{i+1} - u_i)\,\varphi(\theta) + m_i\,\beta(\theta), \qquad
    \varphi = \theta + c_i\,\theta(1 - \theta), \quad \beta = \varphi (1 - \varphi),

    x(\theta) = x_i + 2\Delta_i \int_0^\theta u, \qquad t(\theta) = t_i + \Delta_i \int_0^\theta x^{-1/2},

with :math:`\dddot\xi = \dot\xi\, u'(\xi)`. The shape :math:`c_i` makes :math:`\varphi` follow the
interval's time fraction, and the bump :math:`m_i` (one more variable per interval) lets u bend
in time: together they make :math:`\ddot\xi` close to a quadratic in time on each interval, so
that a jerk that must vary along an arc (the joint's jerk at its limit while the path's
:math:`\tilde Q', \tilde Q''` change) is followed to second order in the step. (With u linear in
:math:`\xi` the jerk on a bound arc zig-zags by a first-order amount within each interval, and the
plan loses that much time.) The time of a sample is inverted by Newton's method on t(θ)
(quadrature of the smooth, positive x), and :math:`s = s(\xi)`, :math:`\dot s = s' \dot\xi`,
:math:`\ddot s = s' \ddot\xi + s'' \dot\xi^2`, :math:`\dddot s = s' \dddot\xi + 3 s'' \dot\xi \ddot\xi
+ s''' \dot\xi^3`: all continuous but :math:`\dddot s`, which may jump at gridpoints (bounded), and
:math:`\dot s = \ddot s = 0` at every rest point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .rest_map import RestMap
from .trajectory import ContourPlan

#: Gauss-Legendre nodes of the time integrals: x is smooth and positive on each interval.
TIME_NODES = 12
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(TIME_NODES)
_NODES, _WEIGHTS = 0.5 * (_NODES + 1.0), 0.5 * _WEIGHTS


def model_coefficients(theta: np.ndarray, c: np.ndarray, step: np.ndarray):
    r"""x, u and w = du/dxi at fraction theta of intervals as linear forms in (x_i, u_i, u_i+1, m_i).

    Returns three 4-tuples of coefficient arrays (broadcast of theta, c, step): x's, u's and w's.
    With :math:`\varphi = \theta + c\theta(1-\theta)`, :math:`\beta = \varphi - \varphi^2`,
    :math:`\Phi = \int_0^\theta \varphi`, :math:`B = \int_0^\theta \beta`:
    :math:`x = x_i + 2\Delta((\theta - \Phi) u_i + \Phi u_{i+1} + B m_i)`,
    :math:`u = (1 - \varphi) u_i + \varphi u_{i+1} + \beta m_i`,
    :math:`w = (-\varphi' u_i + \varphi' u_{i+1} + \beta' m_i)/\Delta`.
    """
    t = np.asarray(theta, dtype=float)
    c = np.asarray(c, dtype=float)
    d = np.asarray(step, dtype=float)
    p, q = 1.0 + c, c + (1.0 + c) ** 2  # beta = p t - q t^2 + 2 c p t^3 - c^2 t^4
    phi = t + c * t * (1.0 - t)
    dphi = 1.0 + c * (1.0 - 2.0 * t)
    Phi = 0.5 * t**2 + c * (0.5 * t**2 - t**3 / 3.0)
    beta = p * t - q * t**2 + 2.0 * c * p * t**3 - c**2 * t**4
    dbeta = p - 2.0 * q * t + 6.0 * c * p * t**2 - 4.0 * c**2 * t**3
    B = 0.5 * p * t**2 - q * t**3 / 3.0 + 0.5 * c * p * t**4 - 0.2 * c**2 * t**5
    one = np.ones(np.broadcast(t, c, d).shape)
    x = (one, 2.0 * d * (t - Phi) * one, 2.0 * d * Phi * one, 2.0 * d * B * one)
    u = (0.0 * one, (1.0 - phi) * one, phi * one, beta * one)
    w = (0.0 * one, -dphi / d * one, dphi / d * one, dbeta / d * one)
    return x, u, w


@dataclass
class IntervalLaw:
    """The third-order law on every grid interval of a plan (all pieces, in order), shape (N,) each.

    ``shape`` (c) and ``bump`` (m) as in the module; ``maps``: each piece's s(xi).
    """

    piece: np.ndarray
    xi: np.ndarray
    step: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    u1: np.ndarray
    bump: np.ndarray
    shape: np.ndarray
    maps: list[RestMap] = field(default_factory=list)

    def _form(self, which: int, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        forms = model_coefficients(theta, self.shape[i], self.step[i])[which]
        return forms[0] * self.x0[i] + forms[1] * self.u0[i] + forms[2] * self.u1[i] + forms[3] * self.bump[i]

    def x(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._form(0, i, theta)

    def u(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._form(1, i, theta)

    def w(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self._form(2, i, theta)

    def elapsed(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Time from the interval's start to fraction theta of it (in xi)."""
        nodes = theta[..., None] * _NODES
        ii = np.broadcast_to(i[..., None], nodes.shape)
        return self.step[i] * theta * np.sum(_WEIGHTS / np.sqrt(self.x(ii, nodes)), axis=-1)

    def durations(self) -> np.ndarray:
        i = np.arange(self.step.size)
        return self.elapsed(i, np.ones(i.size))

    def time_shape(self) -> np.ndarray:
        """The c that makes phi(1/2) the time fraction at theta = 1/2 under this law (clipped: phi stays increasing)."""
        i = np.arange(self.step.size)
        half = self.elapsed(i, np.full(i.size, 0.5)) / self.elapsed(i, np.ones(i.size))
        return np.clip(4.0 * (half - 0.5), -0.9, 0.9)

    def map_derivatives(self, i: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, ...]:
        """s(xi), s', s'', s''' of each sample's piece."""
        out = [np.empty(xi.shape) for _ in range(4)]
        for k, m in enumerate(self.maps):
            mask = self.piece[i] == k
            if mask.any():
                for o, value in zip(out, m.derivatives(xi[mask])):
                    o[mask] = value
        return tuple(out)


class ThirdOrderPlan(ContourPlan):
    """A :class:`ContourPlan` whose path acceleration is continuous: made under jerk or torque-rate limits.

    Extra attributes: ``law`` (:class:`IntervalLaw`), ``second_order`` (TOPP-RA's plan with the
    same lower-order limits, on its coarse grid), ``solver`` (each piece's solution and
    the program's statistics) and ``coarse_solver`` (the same of the coarse solve that placed the
    grid, empty where the grid is that coarse one).
    """

    law: IntervalLaw
    second_order: ContourPlan | None = None
    solver: list = []
    coarse_solver: list = []

    @property
    def t_grid(self) -> np.ndarray:
        return self._t_grid

    @property
    def sdd(self) -> np.ndarray:
        """The mean path acceleration of each interval (the law's is continuous, :meth:`path_states`)."""
        return np.diff(self.sd) / np.diff(self._t_grid)

    def path_states(self, interval: np.ndarray, fraction: np.ndarray) -> tuple[np.ndarray, ...]:
        """t, s, sd, sdd and sddd at fraction f of the time of interval i (see the module)."""
        law = self.law
        i = np.asarray(interval, dtype=int).reshape(-1)
        f = np.broadcast_to(np.asarray(fraction, dtype=float), i.shape).copy()
        span = np.diff(self._t_grid)[i]
        target = f * span
        theta = f.copy()
        tolerance = 1e-15 * np.maximum(span, 1e-300) + 1e-18
        active = np.arange(i.size)  # the samples not converged yet: only they take another step
        for _ in range(50):  # Newton on t(theta) = target; t is increasing with slope step / sqrt(x)
            ia, ta = i[active], theta[active]
            x = np.maximum(law.x(ia, ta), np.finfo(float).tiny)
            error = law.elapsed(ia, ta) - target[active]
            theta[active] = np.clip(ta - error * np.sqrt(x) / law.step[ia], 0.0, 1.0)
            active = active[np.abs(error) > tolerance[active]]
            if not active.size:
                break
        theta[f == 0.0], theta[f == 1.0] = 0.0, 1.0
        xi = law.xi[i] + theta * law.step[i]
        x = law.x(i, theta)
        v = np.sqrt(x)
        u = law.u(i, theta)
        w = law.w(i, theta)
        s, d1, d2, d3 = law.map_derivatives(i, xi)
        # keep every sample in its own interval (a breakpoint may end it)
        s = np.clip(s, self.gridpoints[i], self.gridpoints[i + 1])
        sd = d1 * v
        sdd = d1 * u + d2 * x
        sddd = d1 * w * v + 3.0 * d2 * v * u + d3 * x * v
        t = self._t_grid[i] + np.where(f == 1.0, span, law.elapsed(i, theta))
        return t, s, sd, sdd, sddd
