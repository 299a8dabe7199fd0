r"""A plan with bounded jerk: the path history of the third-order planner, and its state at any time.

On each grid interval i of a rest-to-rest piece the planner (:mod:`.third_order`) holds
:math:`u = \ddot\xi` linear in the reparameterized :math:`\xi` (:mod:`.rest_map`), so with
:math:`\theta = (\xi - \xi_i)/\Delta_i`,

.. math::

    x(\theta) = \dot\xi^2 = x_i + \Delta_i \theta \left((2 - \theta) u_i + \theta u_{i+1}\right), \qquad
    t(\theta) = t_i + \Delta_i \int_0^\theta x^{-1/2}\, d\theta' ,

and :math:`\dddot\xi = w_i \dot\xi` with :math:`w_i = (u_{i+1} - u_i)/\Delta_i`. The time of a
sample is inverted by Newton's method on t(θ) (quadrature of the smooth, positive x), and
:math:`s = s(\xi)`, :math:`\dot s = s' \dot\xi`, :math:`\ddot s = s' \ddot\xi + s'' \dot\xi^2`,
:math:`\dddot s = s' \dddot\xi + 3 s'' \dot\xi \ddot\xi + s''' \dot\xi^3`: all continuous but
:math:`\dddot s`, which jumps at gridpoints (bounded), and :math:`\dot s = \ddot s = 0` at every rest point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .rest_map import RestMap
from .trajectory import ContourPlan

#: Gauss-Legendre nodes of the time integrals: x is quadratic and positive on each interval.
TIME_NODES = 12
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(TIME_NODES)
_NODES, _WEIGHTS = 0.5 * (_NODES + 1.0), 0.5 * _WEIGHTS


def shape_terms(theta: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""phi, phi' and Phi = the integral of phi from 0, for :math:`\varphi(\theta) = \theta + c\,\theta(1 - \theta)`."""
    phi = theta + c * theta * (1.0 - theta)
    dphi = 1.0 + c * (1.0 - 2.0 * theta)
    Phi = 0.5 * theta**2 + c * (0.5 * theta**2 - theta**3 / 3.0)
    return phi, dphi, Phi


def model_coefficients(theta: np.ndarray, c: np.ndarray, step: np.ndarray):
    r"""x, u and w at fraction theta of each interval as linear forms in (x_i, u_i, u_i+1).

    Returns ((x: 1, cu0, cu1), (u: 0, cu0, cu1), (w: 0, cu0, cu1)) with
    :math:`u = u_i + (u_{i+1} - u_i)\varphi`, :math:`x = x_i + 2\Delta(u_i \theta + (u_{i+1} - u_i)\Phi)`,
    :math:`w = (u_{i+1} - u_i)\varphi' / \Delta`.
    """
    phi, dphi, Phi = shape_terms(theta, c)
    x = (2.0 * step * (theta - Phi), 2.0 * step * Phi)
    u = (1.0 - phi, phi)
    w = (-dphi / step, dphi / step)
    return x, u, w


@dataclass
class IntervalLaw:
    """The third-order law on every grid interval of a plan (all pieces, in order), shape (N,) each.

    ``shape``: the coefficient c of :math:`\varphi` on each interval (:func:`shape_terms`): u is
    :math:`u_i + (u_{i+1} - u_i)\varphi(\theta)`, with c set so that :math:`\varphi` follows the
    interval's time fraction and the jerk is nearly constant in time on it (u linear in time:
    the model of a jerk-limited arc).
    """

    piece: np.ndarray
    xi: np.ndarray
    step: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    u1: np.ndarray
    shape: np.ndarray
    maps: list[RestMap] = field(default_factory=list)

    def x(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        (a, b), _, _ = model_coefficients(theta, self.shape[i], self.step[i])
        return self.x0[i] + a * self.u0[i] + b * self.u1[i]

    def u(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, (a, b), _ = model_coefficients(theta, self.shape[i], self.step[i])
        return a * self.u0[i] + b * self.u1[i]

    def w(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        _, _, (a, b) = model_coefficients(theta, self.shape[i], self.step[i])
        return a * self.u0[i] + b * self.u1[i]

    def elapsed(self, i: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Time from the interval's start to fraction theta of it (in xi)."""
        nodes = theta[..., None] * _NODES
        ii = np.broadcast_to(i[..., None], nodes.shape)
        x = self.x(ii, nodes)
        return self.step[i] * theta * np.sum(_WEIGHTS / np.sqrt(x), axis=-1)

    def durations(self) -> np.ndarray:
        i = np.arange(self.step.size)
        return self.elapsed(i, np.ones(i.size))

    def time_shape(self) -> np.ndarray:
        """The c that makes phi(1/2) the time fraction at theta = 1/2 under this law (clipped to keep phi increasing)."""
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
    same lower-order limits, on its coarse grid) and ``solver`` (each piece's solution and
    the program's statistics).
    """

    law: IntervalLaw
    second_order: ContourPlan | None = None
    solver: list = []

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
        for _ in range(50):  # Newton on t(theta) = target; t is increasing with slope step / sqrt(x)
            x = np.maximum(law.x(i, theta), np.finfo(float).tiny)
            error = law.elapsed(i, theta) - target
            theta = np.clip(theta - error * np.sqrt(x) / law.step[i], 0.0, 1.0)
            if np.all(np.abs(error) <= 1e-15 * np.maximum(span, 1e-300) + 1e-18):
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
