r"""The joint path Q(s) = H^{-1}(X(s)) and its derivatives (paper eqs. 4.5, 4.9).

The task X(s) is the contact point P(s) (3 rows) or, with an
:class:`~toppra_contact.orientation.OrientationPath`, the pose (P(s), R(s))
(6 rows: position, then orientation). When the robot has more joints than the
task can fix (the Panda's 7 for a 6-D pose, any 6-joint arm for a position),
the redundancy is resolved by the posture objective :math:`\min \tfrac12 |q - q_0|^2`:
the start configuration :math:`q_s` is its exact minimiser at s = 0, and along
the path its optimality condition :math:`N^T (q - q_s) = 0` holds with the
null-space basis N of the task Jacobian frozen at :math:`q_s`. These linear
extra rows make the system square,

.. math::

    \begin{bmatrix} H(q) \\ N^T q \end{bmatrix} = \begin{bmatrix} X(s) \\ N^T q_s \end{bmatrix},

so that Q(s) is a smooth function of s and differentiating it gives the true
derivatives B = Q', B̄ = Q'':

.. math::

    K B = \begin{bmatrix} X' \\ 0 \end{bmatrix}, \qquad
    K \bar B = \begin{bmatrix} X'' - \dot J B \\ 0 \end{bmatrix}, \qquad
    K = \begin{bmatrix} J \\ N^T \end{bmatrix},

with :math:`X' = (P', w)`, :math:`X'' = (P'', w')` (w the world angular rate
of R per unit s) and :math:`\dot J B` the drift at joint velocity B.

Q(s) is the solution branch reached by continuation from :math:`q_s`: Newton's
method (Pinocchio's frame Jacobian, ``pin.integrate``) is solved on nodes at
most :data:`NODE_SPACING` apart, each warm-started from the previous one, and
any other s is warm-started from its nearest node. Unreachable points,
joint limits and singular configurations are errors naming s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from toppra.interpolator import AbstractGeometricPath

from .exceptions import KinematicsError
from .orientation import OrientationPath
from .path import ContourPath, Side
from .robot import Robot

#: Newton stops when the task error (m and rad) is this small.
IK_TOLERANCE = 1e-12
#: A solution with a larger task error than this (m and rad) is an error.
IK_ACCEPT = 1e-9
IK_MAX_ITERATIONS = 50
#: Largest joint step (rad or m) of one Newton iteration: keeps far starts on their branch.
MAX_STEP = 0.2
#: Continuation nodes are at most this far apart in s (m), and at least this close when refined.
NODE_SPACING = 0.01
MIN_NODE_SPACING = 1e-6
#: A continuation step whose Newton correction exceeds this (rad or m) is refined.
MAX_CORRECTION = 0.05
#: |K| |K^-1| (Frobenius) above this is a singular configuration.
SINGULAR_CONDITION = 1e6
#: A joint may exceed its limit by this much (rad or m) before it is an error.
LIMIT_TOLERANCE = 1e-9


@dataclass
class JointSamples:
    """Q, B = Q' and Bbar = Q'' at a set of path parameters, each of shape (N, nq)."""

    s: np.ndarray
    q: np.ndarray
    B: np.ndarray
    Bbar: np.ndarray


class _Solver:
    """Inverse kinematics along one Cartesian path, shared by all restrictions of a JointPath."""

    def __init__(
        self, robot: Robot, cartesian: ContourPath, orientation: OrientationPath | None, q_guess: np.ndarray
    ) -> None:
        self.robot, self.cartesian, self.orientation = robot, cartesian, orientation
        self.model, self.data, self.fid = robot.model, robot.data, robot.frame_id
        self.rows = 3 if orientation is None else 6
        self.breaks = set(float(b) for b in cartesian.breakpoints[1:-1])
        self.cache: dict[tuple[float, str], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.seconds = 0.0  # wall time spent solving (start, nodes, new samples), for benchmarks
        started = time.perf_counter()
        s0 = float(cartesian.path_interval[0])
        p = cartesian.evaluate([s0])[0]
        R = None if orientation is None else orientation.evaluate(np.array([s0]))[0][0]
        self.extra = np.zeros((0, robot.nq))
        self.q_start = self._posture(s0, p, R, q_guess)
        self.extra_rhs = self.extra @ self.q_start
        self._build_nodes()
        self.seconds += time.perf_counter() - started

    # --- task ------------------------------------------------------------
    def _task(self, q: np.ndarray, p: np.ndarray, R: np.ndarray | None):
        """Task error X(s) - H(q) (rows as K) and the task Jacobian at q."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        placement = self.data.oMf[self.fid]  # updated by computeFrameJacobian
        error = p - placement.translation
        if R is not None:
            # world-axes rotation error: R = exp([e]x) R(q), matched by the angular rows of J
            error = np.concatenate([error, pin.log3(R @ placement.rotation.T)])
        return error, J[: self.rows]

    def _matrix(self, J: np.ndarray) -> np.ndarray:
        return np.vstack([J, self.extra]) if self.extra.size else J

    def _newton(self, s: float, p: np.ndarray, R: np.ndarray | None, q: np.ndarray):
        """Newton's method on the square system; returns (q, residual, K at q)."""
        for _ in range(IK_MAX_ITERATIONS):
            error, J = self._task(q, p, R)
            K = self._matrix(J)
            rhs = np.concatenate([error, self.extra_rhs - self.extra @ q])
            if np.linalg.norm(rhs) < IK_TOLERANCE:
                break
            step = self._solve(K, rhs)
            norm = np.abs(step).max()
            q = pin.integrate(self.model, q, step if norm <= MAX_STEP else step * (MAX_STEP / norm))
        else:
            error, J = self._task(q, p, R)
            K = self._matrix(J)
            rhs = np.concatenate([error, self.extra_rhs - self.extra @ q])
        return q, float(np.linalg.norm(rhs)), K

    @staticmethod
    def _solve(K: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        if K.shape[0] == K.shape[1]:
            try:
                return np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                pass
        return np.linalg.lstsq(K, rhs, rcond=None)[0]

    def _posture(self, s: float, p: np.ndarray, R: np.ndarray | None, q_guess: np.ndarray) -> np.ndarray:
        """Start configuration: min |q - q_guess|^2 subject to H(q) = X(s); fixes the extra rows."""
        q = q_guess.copy()
        for _ in range(4 * IK_MAX_ITERATIONS):
            error, J = self._task(q, p, R)
            pinv = np.linalg.pinv(J, rcond=1e-10)
            posture = (np.eye(self.model.nv) - pinv @ J) @ (q_guess - q)
            step = pinv @ error + posture
            if np.linalg.norm(error) < IK_TOLERANCE and np.linalg.norm(posture) < IK_TOLERANCE:
                break
            norm = np.abs(step).max()
            q = pin.integrate(self.model, q, step if norm <= MAX_STEP else step * (MAX_STEP / norm))
        error, J = self._task(q, p, R)
        if np.linalg.norm(error) > IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} (the start) the contact point cannot reach p = {np.round(p, 6).tolist()}"
                + ("" if R is None else " with the start orientation")
                + f" (the best configuration found misses it by {np.linalg.norm(error):.3g}): "
                "move the start point or set [robot] q0 near it"
            )
        self._check_limits(s, q)
        rank, generic = self._rank(J), self._generic_rank()
        if rank < generic:
            raise KinematicsError(
                f"at s = {s:.6g} (the start) the robot is in a singular configuration "
                f"(task Jacobian rank {rank} < {generic}): move the start point or the start orientation"
            )
        if generic < self.model.nv:  # redundant: freeze the null space of the start
            self.extra = np.linalg.svd(J)[2][generic:]
        return q

    @staticmethod
    def _rank(J: np.ndarray) -> int:
        sv = np.linalg.svd(J, compute_uv=False)
        return int(np.sum(sv > 1e-9 * sv[0])) if sv.size and sv[0] > 0 else 0

    def _generic_rank(self) -> int:
        """Rank of the task Jacobian at generic configurations (structural, not a singularity)."""
        rng = np.random.default_rng(0)
        lo = np.maximum(self.model.lowerPositionLimit, -np.pi)
        hi = np.minimum(self.model.upperPositionLimit, np.pi)
        ranks = []
        for _ in range(8):
            q = rng.uniform(lo, hi)
            J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            ranks.append(self._rank(J[: self.rows]))
        return max(ranks)

    def _check_limits(self, s: float, q: np.ndarray) -> None:
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        bad = np.flatnonzero((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE))
        if bad.size:
            i = int(bad[0])
            raise KinematicsError(
                f"at s = {s:.6g} joint '{self.model.names[i + 1]}' would be at {q[i]:.6g}, outside its "
                f"limits [{lo[i]:.6g}, {hi[i]:.6g}]: move the path or the start configuration"
            )

    # --- derivatives -----------------------------------------------------
    def _derivatives(self, s: float, q: np.ndarray, K: np.ndarray, d1: np.ndarray, d2: np.ndarray):
        """B and Bbar from K B = (X', 0), K Bbar = (X'' - drift, 0)."""
        if K.shape[0] == K.shape[1]:
            try:
                inverse = np.linalg.inv(K)
            except np.linalg.LinAlgError:
                inverse = None
            condition = np.inf if inverse is None else np.linalg.norm(K) * np.linalg.norm(inverse)
        else:
            inverse = np.linalg.pinv(K)
            condition = np.linalg.norm(K) * np.linalg.norm(inverse)
        if not condition < SINGULAR_CONDITION:
            raise KinematicsError(
                f"at s = {s:.6g} the robot is at (or next to) a singular configuration "
                f"(condition number {condition:.3g}): it cannot move its contact point"
                + ("" if self.rows == 3 else " and tool")
                + " along the path there; move the path away from it"
            )
        zeros = np.zeros(self.extra.shape[0])
        rhs1 = np.concatenate([d1, zeros])
        B = inverse @ rhs1
        pin.forwardKinematics(self.model, self.data, q, B, np.zeros(self.model.nv))
        drift = pin.getFrameClassicalAcceleration(
            self.model, self.data, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).vector[: self.rows]
        rhs2 = np.concatenate([d2 - drift, zeros])
        Bbar = inverse @ rhs2
        if K.shape[0] != K.shape[1]:  # over-determined (fewer joints than rows): must be consistent
            miss = max(np.linalg.norm(K @ B - rhs1), np.linalg.norm(K @ Bbar - rhs2))
            if miss > 1e-9 * max(1.0, float(np.linalg.norm(rhs1)), float(np.linalg.norm(rhs2))):
                raise KinematicsError(
                    f"at s = {s:.6g} the robot cannot move its contact point along the path "
                    f"(residual {miss:.3g}): the path leaves the directions the joints can move"
                )
        return B, Bbar

    def _targets(self, s: np.ndarray, side: Side):
        """X(s) as (p, R or None) and X'(s), X''(s) as stacked rows, for arrays of s."""
        p, dp, ddp = (self.cartesian.evaluate(s, order, side) for order in range(3))
        if self.orientation is None:
            return p, None, dp, ddp
        R, w, dw = self.orientation.evaluate(s, side)
        return p, R, np.hstack([dp, w]), np.hstack([ddp, dw])

    def _point(self, s: float, guess: np.ndarray, p, R, d1, d2):
        """Solve one point from its targets; returns (q, B, Bbar) or raises naming s."""
        q, residual, K = self._newton(s, p, R, guess)
        if residual > IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} the contact point cannot reach p = {np.round(p, 6).tolist()}"
                + ("" if R is None else " with the asked orientation")
                + f" (the best configuration found misses it by {residual:.3g}): the path leaves the robot's workspace"
            )
        self._check_limits(s, q)
        B, Bbar = self._derivatives(s, q, K, d1, d2)
        return q, B, Bbar

    def _point_at(self, s: float, side: Side, guess: np.ndarray):
        return self._point(s, guess, *(x[0] if x is not None else None for x in self._targets(np.array([s]), side)))

    def _key(self, s: float, side: Side) -> tuple[float, str]:
        # one-sided values differ only at interior breakpoints
        return (s, side if s in self.breaks else "")

    # --- continuation ----------------------------------------------------
    def _build_nodes(self) -> None:
        """Solve Q on nodes along the whole path by continuation from the start.

        Nodes are at most NODE_SPACING apart, closer where needed: a step whose
        Newton correction exceeds MAX_CORRECTION (the second-order prediction
        failed, as next to a singularity or a branch switch) or that fails is
        halved, down to MIN_NODE_SPACING, where the failure is reported at its s.
        """
        planned = []
        for a, b in zip(self.cartesian.breakpoints[:-1], self.cartesian.breakpoints[1:]):
            count = max(1, int(np.ceil((b - a) / NODE_SPACING)))
            planned.append(np.linspace(a, b, count + 1)[:-1])
        planned = np.concatenate(planned + [self.cartesian.breakpoints[-1:]])
        s0 = float(planned[0])
        first = self._point_at(s0, "right", self.q_start)
        self.cache[self._key(s0, "right")] = first
        nodes = [(s0, first[0], first[1], first[2], first[1], first[2])]  # s, q, B/Bbar left, right
        pending = [float(x) for x in planned[:0:-1]]  # a stack: the next node last
        while pending:
            s = pending[-1]
            s_prev, q_prev, _, _, B_prev, Bbar_prev = nodes[-1]
            ds = s - s_prev
            guess = pin.integrate(self.model, q_prev, B_prev * ds + 0.5 * Bbar_prev * ds * ds)
            try:
                left = self._point_at(s, "left", guess)
                failure = None
                correction = float(np.abs(pin.difference(self.model, guess, left[0])).max())
                if correction > MAX_CORRECTION:
                    failure = KinematicsError(
                        f"at s = {s:.6g} the joint path turns too fast to follow (a joint moves "
                        f"{correction:.3g} rad off its prediction within {ds:.3g} m): the robot "
                        "is at (or next to) a singular configuration; move the path away from it"
                    )
            except KinematicsError as exc:
                failure = exc
            if failure is not None:
                if ds <= MIN_NODE_SPACING:
                    raise failure
                pending.append(s_prev + 0.5 * ds)
                continue
            pending.pop()
            self.cache[self._key(s, "left")] = left
            right = left
            if s in self.breaks:
                right = self.cache[self._key(s, "right")] = self._point_at(s, "right", left[0])
            nodes.append((s, left[0], left[1], left[2], right[1], right[2]))
        columns = list(zip(*nodes))
        self.s_nodes = np.array(columns[0])
        self.q_nodes, self.B_left, self.Bbar_left, self.B_right, self.Bbar_right = (
            np.array(c) for c in columns[1:]
        )

    def _guess(self, s: float) -> np.ndarray:
        """Second-order prediction from the nearest node on the same piece."""
        i = int(np.searchsorted(self.s_nodes, s))
        i = min(max(i, 1), self.s_nodes.size - 1)
        # s lies in [s_nodes[i-1], s_nodes[i]]: both nodes bound the same piece
        if s - self.s_nodes[i - 1] <= self.s_nodes[i] - s:
            j, B, Bbar = i - 1, self.B_right[i - 1], self.Bbar_right[i - 1]
        else:
            j, B, Bbar = i, self.B_left[i], self.Bbar_left[i]
        ds = s - self.s_nodes[j]
        return pin.integrate(self.model, self.q_nodes[j], B * ds + 0.5 * Bbar * ds * ds)

    def evaluate(self, s: np.ndarray, side: Side) -> JointSamples:
        q, B, Bbar = (np.empty((s.size, self.model.nq)) for _ in range(3))
        keys = [self._key(float(si), side) for si in s]
        missing = [i for i, key in enumerate(keys) if key not in self.cache]
        if missing:
            started = time.perf_counter()
            targets = self._targets(s[missing], side)
            for k, i in enumerate(missing):
                if keys[i] not in self.cache:  # s may be repeated
                    si = float(s[i])
                    self.cache[keys[i]] = self._point(
                        si, self._guess(si), *(x[k] if x is not None else None for x in targets)
                    )
            self.seconds += time.perf_counter() - started
        for i, key in enumerate(keys):
            q[i], B[i], Bbar[i] = self.cache[key]
        return JointSamples(s, q, B, Bbar)


class JointPath(AbstractGeometricPath):
    """Joint-space path Q(s) over a sub-interval of a :class:`ContourPath`.

    The toppra interface (``__call__``, ``dof``, ``path_interval``) evaluates
    right-hand limits at breakpoints (left-hand at the end of the interval);
    :meth:`evaluate` gives either one-sided limit.

    Args:
        robot: The robot and its contact point.
        cartesian: The contact-point path P(s).
        q_guess: Posture target and start of inverse kinematics (default: the
            robot's reference configuration).
        interval: Sub-interval of ``cartesian`` (default: all of it).
        orientation: Tool orientation R(s) to hold as well (default: position only).
    """

    def __init__(
        self,
        robot: Robot,
        cartesian: ContourPath,
        q_guess: np.ndarray | None = None,
        interval: tuple[float, float] | None = None,
        orientation: OrientationPath | None = None,
        _solver: _Solver | None = None,
    ) -> None:
        self.robot = robot
        self.cartesian = cartesian
        self.orientation = orientation
        self._interval = cartesian.path_interval if interval is None else np.asarray(interval, float)
        if _solver is None:
            guess = robot.q_reference if q_guess is None else np.asarray(q_guess, float)
            if guess.shape != (robot.nq,):
                raise KinematicsError(
                    f"q0 has {guess.size} values for a robot with {robot.nq} joints"
                    + (f" ({', '.join(robot.locked_joints)} locked)" if robot.locked_joints else "")
                )
            _solver = _Solver(robot, cartesian, orientation, guess)
        self._solver = _solver

    def restrict(self, s_start: float, s_end: float) -> "JointPath":
        """The same joint path on [s_start, s_end] (a toppra path of its own)."""
        return JointPath(self.robot, self.cartesian, None, (s_start, s_end), self.orientation, self._solver)

    @property
    def q_start(self) -> np.ndarray:
        """Q at the start of the whole path (the posture-optimal configuration there)."""
        return self._solver.q_start.copy()

    @property
    def ik_seconds(self) -> float:
        """Wall time spent so far on inverse kinematics, by this path and all its restrictions."""
        return self._solver.seconds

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

    def evaluate(self, s: np.ndarray, side: Side = "right") -> JointSamples:
        """Q, B, Bbar at parameters s, one-sided (``side``) at breakpoints of P."""
        return self._solver.evaluate(np.asarray(s, dtype=float).reshape(-1), side)
