r"""The joint path Q(s) = H^{-1}(P(s)) and its derivatives (paper eqs. 4.5, 4.9).

:math:`Q(s)` is found by Newton's method on the contact-point position, with
Pinocchio's frame Jacobian and ``pin.integrate``, warm-started along s. Its
derivatives follow from differentiating :math:`H(Q(s)) = P(s)`:

.. math::

    J B = P', \qquad J \bar B = P'' - \dot J B

with :math:`B = Q'`, :math:`\bar B = Q''` and :math:`\dot J B` the drift of the
contact point at joint velocity B. At a breakpoint of P either one-sided limit
can be asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from toppra.interpolator import AbstractGeometricPath

from .exceptions import KinematicsError
from .path import ContourPath, Side
from .robot import Robot

#: Newton stops when the contact point is this close to P(s) (m).
IK_TOLERANCE = 1e-12
#: A solution farther than this from P(s) is an error (m).
IK_ACCEPT = 1e-9
IK_MAX_ITERATIONS = 50


@dataclass
class JointSamples:
    """Q, B = Q' and Bbar = Q'' at a set of path parameters, each of shape (N, nq)."""

    s: np.ndarray
    q: np.ndarray
    B: np.ndarray
    Bbar: np.ndarray


class JointPath(AbstractGeometricPath):
    """Joint-space path Q(s) over a sub-interval of a :class:`ContourPath`.

    The toppra interface (``__call__``, ``dof``, ``path_interval``) evaluates
    right-hand limits at breakpoints (left-hand at the end of the interval);
    :meth:`evaluate` gives either one-sided limit.
    """

    def __init__(
        self,
        robot: Robot,
        cartesian: ContourPath,
        q_guess: np.ndarray | None = None,
        interval: tuple[float, float] | None = None,
        _cache: dict | None = None,
    ) -> None:
        self.robot = robot
        self.cartesian = cartesian
        self._interval = cartesian.path_interval if interval is None else np.asarray(interval, float)
        self._q_guess = pin.neutral(robot.model) if q_guess is None else np.asarray(q_guess, float)
        # solved nodes, shared by all restrictions of the same path: s -> q
        self._cache: dict[float, np.ndarray] = {} if _cache is None else _cache

    def restrict(self, s_start: float, s_end: float) -> "JointPath":
        """The same joint path on [s_start, s_end] (a toppra path of its own)."""
        return JointPath(self.robot, self.cartesian, self._q_guess, (s_start, s_end), self._cache)

    @property
    def dof(self) -> int:
        return self.robot.nq

    @property
    def path_interval(self) -> np.ndarray:
        return self._interval.copy()

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        scalar = np.ndim(path_positions) == 0
        s = np.atleast_1d(np.asarray(path_positions, dtype=float))
        sides = np.where(s >= self._interval[1], "left", "right")
        out = np.empty((s.size, self.dof))
        for side in ("left", "right"):
            mask = sides == side
            if mask.any():
                samples = self.evaluate(s[mask], side)
                out[mask] = (samples.q, samples.B, samples.Bbar)[order]
        return out[0] if scalar else out

    # ------------------------------------------------------------------
    def evaluate(self, s: np.ndarray, side: Side = "right") -> JointSamples:
        """Q, B, Bbar at parameters s, one-sided (``side``) at breakpoints of P."""
        s = np.asarray(s, dtype=float).reshape(-1)
        p = self.cartesian.evaluate(s, 0, side)
        dp = self.cartesian.evaluate(s, 1, side)
        ddp = self.cartesian.evaluate(s, 2, side)
        nq = self.dof
        q = np.empty((s.size, nq))
        B = np.empty((s.size, nq))
        Bbar = np.empty((s.size, nq))
        order = np.argsort(s, kind="stable")
        previous: tuple[float, np.ndarray, np.ndarray] | None = None
        for i in order:
            guess = self._warm_start(s[i], previous)
            q[i] = self._inverse(s[i], p[i], guess)
            J = self.robot.frame_jacobian(q[i])
            B[i] = self._solve(J, dp[i], s[i], "P'")
            Bbar[i] = self._solve(J, ddp[i] - self.robot.frame_drift(q[i], B[i]), s[i], "P''")
            previous = (s[i], q[i], B[i])
        return JointSamples(s, q, B, Bbar)

    def _warm_start(self, s: float, previous) -> np.ndarray:
        if previous is not None:
            s_prev, q_prev, b_prev = previous
            return pin.integrate(self.robot.model, q_prev, b_prev * (s - s_prev))
        if self._cache:
            nodes = np.fromiter(self._cache.keys(), float)
            return self._cache[float(nodes[np.argmin(np.abs(nodes - s))])]
        return self._q_guess

    def _inverse(self, s: float, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Newton's method on H(q) = target (4.5), least squares on the Jacobian."""
        model = self.robot.model
        for _ in range(IK_MAX_ITERATIONS):
            error = target - self.robot.frame_position(q)
            if np.linalg.norm(error) < IK_TOLERANCE:
                break
            step = np.linalg.lstsq(self.robot.frame_jacobian(q), error, rcond=None)[0]
            q = pin.integrate(model, q, step)
        residual = float(np.linalg.norm(target - self.robot.frame_position(q)))
        if residual > IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} the contact point cannot reach p = {np.round(target, 6).tolist()} "
                f"(closest {residual:.3g} m away): the path leaves the robot's workspace"
            )
        self._cache[float(s)] = q
        return q

    def _solve(self, J: np.ndarray, rhs: np.ndarray, s: float, what: str) -> np.ndarray:
        x = np.linalg.lstsq(J, rhs, rcond=None)[0]
        miss = float(np.linalg.norm(J @ x - rhs))
        if miss > 1e-9 * max(1.0, float(np.linalg.norm(rhs))):
            raise KinematicsError(
                f"at s = {s:.6g} the robot cannot move its contact point along {what} "
                f"(residual {miss:.3g}): the Jacobian is singular there"
            )
        return x
