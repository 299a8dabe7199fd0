r"""Inverse kinematics of one pose task: Newton's method on H(q) = X, and the checks of a solution.

The task X is the contact point p (3 rows) or the pose (p, R) (6 rows: position,
then orientation); a redundant robot gets the extra linear rows :math:`N^T q =
N^T q_s` (the null space N of the task Jacobian frozen at the start
configuration :math:`q_s`, see :mod:`~toppra_contact.robot.kinematics`), so that
the system is square,

.. math::

    F(q) = \begin{bmatrix} X - H(q) \\ N^T (q_s - q) \end{bmatrix} = 0, \qquad
    K = \begin{bmatrix} J \\ N^T \end{bmatrix},

solved by Newton's method, :math:`q \leftarrow q + K^{-1} F(q)` (Pinocchio's frame
Jacobian; the orientation error :math:`\log(R R(q)^T)` in world axes, matched by
J's angular rows), one point at a time or many in lockstep. Its derivatives along
the path, B = Q' and B̄ = Q'' (paper eqs. 4.5, 4.9), are solved with the same K.

A point farther from the arm's base than its links laid end to end
(:class:`Reach`) is out of reach whatever Newton does: it is classified before
Newton runs, so that it gets the same error on every machine. Near the
workspace's true edge, inside that bound, Newton either stalls just short of the
target or misses it: which one depends on rounding, and both are errors naming s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..exceptions import KinematicsError
from .model import Robot

#: Newton stops when the task error (m and rad) is this small.
IK_TOLERANCE = 1e-12
#: A solution with a larger task error than this (m and rad) is an error.
IK_ACCEPT = 1e-9
#: Newton stalled closer than this (m and rad) to its target: a singularity is in the way (the UR5's
#: shoulder singularity, or the workspace's edge, where the arm is stretched out), not a far target.
IK_STALL = 1e-4
IK_MAX_ITERATIONS = 50
#: Largest joint step (rad or m) of one Newton iteration: keeps far starts on their branch.
MAX_STEP = 0.2
#: |K| |K^-1| (Frobenius) above this is a singular configuration.
SINGULAR_CONDITION = 1e6
#: A joint may exceed its limit by this much (rad or m) before it is an error.
LIMIT_TOLERANCE = 1e-9
#: A point is out of reach when it is this much (m) beyond the reach bound: far above rounding and
#: IK_ACCEPT, so that no point Newton could reach to within IK_ACCEPT is ever rejected.
REACH_MARGIN = 1e-6


#: Rotations by less than this (rad) get their log from the batched formula of :func:`rotation_log`.
SMALL_TURN = 1.0


def rotation_log(D: np.ndarray) -> np.ndarray:
    r"""log(D) as rotation vectors (n, 3) of rotations D (n, 3, 3): Pinocchio's ``log3``, batched where it is easy.

    With :math:`\sin\theta\, a = \tfrac12 (D - D^T)^\vee` and :math:`\cos\theta = (\mathrm{tr} D - 1)/2`,
    :math:`\log D = \theta a`, :math:`\theta = \operatorname{atan2}(\sin\theta, \cos\theta)`: accurate to
    rounding for any angle up to :data:`SMALL_TURN` (a Newton iterate's error is far below it);
    larger turns, where the skew part loses its digits towards :math:`\pi`, go to ``pin.log3``
    one by one. Newton's method takes this on every sample, and ``pin.log3`` from Python costs
    about 2 us a call.
    """
    skew = 0.5 * np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], axis=1)
    sin = np.linalg.norm(skew, axis=1)
    cos = 0.5 * (D[:, 0, 0] + D[:, 1, 1] + D[:, 2, 2] - 1.0)
    theta = np.arctan2(sin, cos)
    out = skew * np.divide(theta, sin, out=np.ones_like(theta), where=sin > 0.0)[:, None]
    for i in np.flatnonzero(~(theta < SMALL_TURN)):
        out[i] = pin.log3(D[i])
    return out


@dataclass(frozen=True)
class Reach:
    r"""A ball that holds every position of the contact point: :math:`|H(q) - c| \le r` for all q.

    Built from the contact frame back to the root, one joint at a time: if the
    contact point lies in the ball (c, r) in a joint's frame, a revolute joint
    (a rotation about an axis a through the frame's origin) keeps it within
    :math:`|c - (a \cdot c) a| + r` of the axis point :math:`(a \cdot c) a`, a
    prismatic one (a shift q a, q in its limits [l, u]) within
    :math:`r + (u - l)/2` of :math:`c + \tfrac{u + l}{2} a`; the joint's
    placement in its parent then moves the centre. For a serial arm of revolute
    joints, r is the sum of the link lengths and the tool offset, measured from
    the first joint's axis (the UR5: :math:`a_2 + a_3 + d_4 + d_5 + d_6` plus
    the tool, 1.153 m from the shoulder). The bound ignores the revolute
    joints' limits, so it never excludes a reachable point.
    """

    centre: np.ndarray
    radius: float

    @classmethod
    def of(cls, model: pin.Model, frame_id: int) -> "Reach | None":
        """The reach ball of a frame's origin; None for a joint other than revolute or prismatic (no bound)."""
        data = model.createData()
        # each joint's motion subspace in its own frame (LOCAL): a revolute joint's has no linear part
        pin.computeJointJacobians(model, data, pin.neutral(model))
        frame = model.frames[frame_id]
        centre, radius = frame.placement.translation.copy(), 0.0
        joint = frame.parentJoint
        while joint > 0:
            if model.nvs[joint] != 1:
                return None
            S = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL)[:, model.idx_vs[joint]]
            linear, angular = S[:3], S[3:]
            # |x| <= 1e-12 throughout (np.allclose(x, 0, atol=1e-12), a tenth of its time; False for nan)
            if np.abs(linear).max() <= 1e-12:  # revolute about the axis through the origin
                axis = angular / np.linalg.norm(angular)
                along = float(axis @ centre)
                radius += float(np.linalg.norm(centre - along * axis))
                centre = along * axis
            elif np.abs(angular).max() <= 1e-12:  # prismatic
                i = model.idx_qs[joint]
                lo, hi = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
                if not np.isfinite(hi - lo):
                    return None
                centre = centre + 0.5 * (lo + hi) * linear / np.linalg.norm(linear)
                radius += 0.5 * (hi - lo) * np.linalg.norm(linear)
            else:  # helical, say
                return None
            centre = model.jointPlacements[joint].act(centre)
            joint = model.parents[joint]
        return cls(centre, radius)


class InverseKinematics:
    """Newton's method on one pose task (3 or 6 rows) of a robot, and the checks of its solutions.

    ``extra`` holds the frozen null-space rows N^T of a redundant robot and
    ``extra_rhs`` their right-hand side N^T q_s, both set by :meth:`posture`.
    """

    def __init__(self, robot: Robot, rows: int) -> None:
        self.robot, self.rows = robot, rows
        self.model, self.data, self.fid = robot.model, robot.data, robot.frame_id
        self.extra = np.zeros((0, robot.nq))
        self.extra_rhs = np.zeros(0)
        self.reach = Reach.of(robot.model, robot.frame_id)

    # --- task ------------------------------------------------------------
    def task(self, q: np.ndarray, p: np.ndarray, R: np.ndarray | None):
        """Task errors X(s) - H(q) (rows as K) and task Jacobians at n configurations.

        ``q`` (n, nq), ``p`` (n, 3), ``R`` (n, 3, 3) or None; returns (n, rows) and
        (n, rows, nv).
        """
        n = q.shape[0]
        # one Pinocchio call per sample (the loop is the cost at 1000s of samples: no lookups in it;
        # lists stacked after it cost less than a row assignment per sample)
        model, data, fid, jacobian = self.model, self.data, self.fid, pin.computeFrameJacobian
        world, homogeneous = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, pin.SE3.homogeneous.fget
        frame = data.oMf[fid]  # a reference into data (no copy), updated by every computeFrameJacobian
        jacobians, placements = [], []
        add_jacobian, add_placement = jacobians.append, placements.append
        for qi in q:
            add_jacobian(jacobian(model, data, qi, fid, world))
            add_placement(homogeneous(frame))
        J = np.array(jacobians).reshape(n, 6, model.nv)
        placement = np.array(placements).reshape(n, 4, 4)
        error = p - placement[:, :3, 3]
        if R is not None:
            # world-axes rotation error: R = exp([e]x) R(q), matched by the angular rows of J
            turn = R @ placement[:, :3, :3].transpose(0, 2, 1)
            error = np.hstack([error, rotation_log(turn)])
        return error, J[:, : self.rows]

    def task_at(self, q: np.ndarray, p: np.ndarray, R: np.ndarray | None):
        """:meth:`task` at one configuration, on plain vectors: error (rows,) and Jacobian (rows, nv)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        placement = self.data.oMf[self.fid].homogeneous  # updated by computeFrameJacobian; one conversion
        error = p - placement[:3, 3]
        if R is not None:
            error = np.concatenate([error, pin.log3(R @ placement[:3, :3].T)])
        return error, J[: self.rows]

    # --- Newton's method -------------------------------------------------
    def newton(self, p: np.ndarray, R: np.ndarray | None, q: np.ndarray):
        """Newton's method on the square system for n points at once, each stopping when converged.

        ``p`` (n, 3), ``R`` (n, 3, 3) or None, ``q`` (n, nq) the start guesses.
        Returns q, the residual norms (n,) and K (n, rows + extra, nv) at q.
        """
        q = np.array(q, dtype=float)
        n, m = q.shape[0], self.rows + self.extra.shape[0]
        K, rhs, residual = np.empty((n, m, self.model.nv)), np.empty((n, m)), np.empty(n)
        if self.extra.size:
            K[:, self.rows :] = self.extra
        active = np.arange(n)
        for iteration in range(IK_MAX_ITERATIONS + 1):
            rhs[active, : self.rows], K[active, : self.rows] = self.task(
                q[active], p[active], None if R is None else R[active]
            )
            if self.extra.size:
                rhs[active, self.rows :] = self.extra_rhs - q[active] @ self.extra.T
            residual[active] = np.linalg.norm(rhs[active], axis=1)
            active = active[~(residual[active] < IK_TOLERANCE)]
            if not active.size or iteration == IK_MAX_ITERATIONS:
                break
            step = self.solve(K[active], rhs[active])
            # scale 1 (exactly) for steps within MAX_STEP
            step *= MAX_STEP / np.maximum(np.abs(step).max(axis=1, keepdims=True), MAX_STEP)
            # nq == nv (Robot): every joint's configuration space is a vector space, where
            # pin.integrate(q, v) is q + v
            q[active] += step
        return q, residual, K

    def newton_at(self, p: np.ndarray, R: np.ndarray | None, q: np.ndarray):
        """:meth:`newton` for one point, on plain vectors: q, the residual norm and K at q.

        The continuation nodes are solved one after another (each warm-starts the
        next), where the batch's bookkeeping on stacks of one sample would cost
        more than the Newton steps themselves.
        """
        q = np.array(q, dtype=float)
        rows = self.rows
        K = np.empty((rows + self.extra.shape[0], self.model.nv))
        K[rows:] = self.extra
        rhs = np.empty(K.shape[0])
        extra = self.extra.size > 0
        for iteration in range(IK_MAX_ITERATIONS + 1):
            rhs[:rows], K[:rows] = self.task_at(q, p, R)
            if extra:
                rhs[rows:] = self.extra_rhs - self.extra @ q
            # |rhs| as np.linalg.norm computes it (the square root of rhs . rhs), without its overhead
            residual = math.sqrt(rhs @ rhs)
            if residual < IK_TOLERANCE or iteration == IK_MAX_ITERATIONS:
                break
            step = self.solve(K, rhs)
            step *= MAX_STEP / max(float(np.abs(step).max()), MAX_STEP)  # as in newton
            q += step  # nq == nv (Robot): pin.integrate(q, v) is q + v
        return q, residual, K

    @staticmethod
    def solve(K: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """Solutions of K x = rhs for K (..., m, nv), rhs (..., m); least squares if not square or singular.

        One K (2-D) goes to LAPACK's gesv directly: ``np.linalg.solve`` calls the same gesv (the
        same bits) after some 6 us of checks a call, more than a 6 x 6 solve itself, and the
        continuation's nodes take a few hundred of them one after another.
        """
        if K.shape[-2] == K.shape[-1]:
            if K.ndim == 2:
                _, _, x, info = lapack.dgesv(K, rhs)
                if info == 0:  # info > 0: K is singular (np.linalg.solve would raise)
                    return x
            else:
                try:
                    return np.linalg.solve(K, rhs[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    pass
        return np.einsum("...ij,...j->...i", np.linalg.pinv(K), rhs)

    def posture(self, s: float, p: np.ndarray, R: np.ndarray | None, q_guess: np.ndarray) -> np.ndarray:
        """Start configuration: min |q - q_guess|^2 subject to H(q) = X(s); fixes the extra rows."""
        self.check_reach(np.array([s]), p[None])
        q = q_guess.copy()
        for _ in range(4 * IK_MAX_ITERATIONS):
            error, J = self.task_at(q, p, R)
            pinv = np.linalg.pinv(J, rcond=1e-10)
            posture = (np.eye(self.model.nv) - pinv @ J) @ (q_guess - q)
            step = pinv @ error + posture
            if np.linalg.norm(error) < IK_TOLERANCE and np.linalg.norm(posture) < IK_TOLERANCE:
                break
            norm = np.abs(step).max()
            q = pin.integrate(self.model, q, step if norm <= MAX_STEP else step * (MAX_STEP / norm))
        error, J = self.task_at(q, p, R)
        if np.linalg.norm(error) > IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} m (the start) the contact point cannot reach p = {np.round(p, 6).tolist()} m"
                + ("" if R is None else " with the start orientation")
                + f" (the best configuration found misses it by {np.linalg.norm(error):.3g}"
                + (" m" if R is None else ", m and rad") + "): "
                "move the start point or set [robot] q0 near it"
            )
        self.check_limits(s, q)
        rank, generic = self._rank(J), self._generic_rank()
        if rank < generic:
            raise KinematicsError(
                f"at s = {s:.6g} m (the start) the robot is in a singular configuration "
                f"(task Jacobian rank {rank} < {generic}): move the start point or the start orientation"
            )
        if generic < self.model.nv:  # redundant: freeze the null space of the start
            self.extra = np.linalg.svd(J)[2][generic:]
        self.extra_rhs = self.extra @ q
        return q

    @staticmethod
    def _rank(J: np.ndarray) -> int:
        return InverseKinematics._rank_of(np.linalg.svd(J, compute_uv=False))

    @staticmethod
    def _rank_of(sv: np.ndarray) -> int:
        """:meth:`_rank` from J's singular values, largest first."""
        return int(np.sum(sv > 1e-9 * sv[0])) if sv.size and sv[0] > 0 else 0

    def _generic_rank(self) -> int:
        """Rank of the task Jacobian at generic configurations (structural, not a singularity)."""
        rng = np.random.default_rng(0)
        lo = np.maximum(self.model.lowerPositionLimit, -np.pi)
        hi = np.minimum(self.model.upperPositionLimit, np.pi)
        model, data, world = self.model, self.data, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = np.array([pin.computeFrameJacobian(model, data, rng.uniform(lo, hi), self.fid, world) for _ in range(8)])
        # one SVD call for the 8 (NumPy's per-call cost is most of a small SVD's)
        return max(self._rank_of(sv) for sv in np.linalg.svd(J[:, : self.rows], compute_uv=False))

    # --- derivatives -----------------------------------------------------
    @staticmethod
    def _inverse(K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K^-1 (or K^+ if not square) and the condition number |K| |K^-1| (Frobenius; inf or nan if singular).

        One K (2-D) is inverted by LAPACK's gesv on the identity, ``np.linalg.inv``'s own call
        and bits without its 15 us of overhead (as :meth:`solve`).
        """
        if K.ndim == 2 and K.shape[0] == K.shape[1]:
            _, _, inverse, info = lapack.dgesv(K, np.eye(K.shape[0]))
            # C order, as np.linalg.inv returns it: einsum's products with it then round alike
            inverse = np.ascontiguousarray(inverse) if info == 0 else np.full(K.shape, np.nan)  # singular: nan
        elif K.shape[-2] == K.shape[-1]:
            try:
                inverse = np.linalg.inv(K)
            except np.linalg.LinAlgError:  # some K singular: those get nan (an infinite condition)
                inverse = np.full(K.shape, np.nan)
                for i in np.ndindex(K.shape[:-2]):
                    try:
                        inverse[i] = np.linalg.inv(K[i])
                    except np.linalg.LinAlgError:
                        pass
        else:
            inverse = np.linalg.pinv(K)
        frobenius = lambda X: np.sqrt(np.einsum("...ij,...ij->...", X, X))  # noqa: E731
        return inverse, frobenius(K) * frobenius(inverse)

    def _padded(self, d: np.ndarray) -> np.ndarray:
        """(d, 0): a task-space right-hand side with the redundant robot's extra rows."""
        zeros = np.zeros(d.shape[:-1] + self.extra.shape[:1])
        return np.concatenate([d, zeros], axis=-1) if zeros.size else d

    @staticmethod
    def _miss(K: np.ndarray, pairs) -> np.ndarray:
        """For an over-determined K, the largest residual |K x - rhs| of the (x, rhs) pairs relative to the rhs."""
        norm = lambda x: np.linalg.norm(x, axis=-1)  # noqa: E731
        miss = np.max([norm(np.einsum("...ij,...j->...i", K, x) - rhs) for x, rhs in pairs], axis=0)
        return miss / np.maximum(1.0, np.max([norm(rhs) for _, rhs in pairs], axis=0))

    def derivatives(self, q: np.ndarray, K: np.ndarray, d1: np.ndarray, d2: np.ndarray):
        """B and Bbar from K B = (X', 0), K Bbar = (X'' - drift, 0) for n points, or for one (4.5, 4.9).

        ``q`` (n, nq) or (nq,), ``K``, ``d1``, ``d2`` stacked likewise. Also returns
        each K's condition number (|K| |K^-1|, Frobenius; inf or nan if singular)
        and, for an over-determined K, the residual of the two systems relative to
        their right-hand sides (0 for a square K).
        """
        inverse, condition = self._inverse(K)
        rhs1 = self._padded(d1)
        B = np.einsum("...ij,...j->...i", inverse, rhs1)
        acceleration = np.zeros(self.model.nv)
        model, data, fid, rows = self.model, self.data, self.fid, self.rows
        kinematics, classical = pin.forwardKinematics, pin.getFrameClassicalAcceleration
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        q_rows, B_rows = q.reshape(-1, model.nq), B.reshape(-1, model.nv)
        spatial = np.empty((q_rows.shape[0], 6))  # whole rows, cut to the task's after the loop (cheaper)
        for i, (qi, Bi) in enumerate(zip(q_rows, B_rows)):
            kinematics(model, data, qi, Bi, acceleration)
            spatial[i] = classical(model, data, fid, world).vector
        drift = spatial[:, :rows].reshape(d2.shape)
        rhs2 = self._padded(d2 - drift)
        Bbar = np.einsum("...ij,...j->...i", inverse, rhs2)
        square = K.shape[-2] == K.shape[-1]
        miss = np.zeros(q.shape[:-1]) if square else self._miss(K, ((B, rhs1), (Bbar, rhs2)))
        return B, Bbar, condition, miss

    def derivatives_at(self, q: np.ndarray, K: np.ndarray, d1: np.ndarray, d2: np.ndarray):
        """:meth:`derivatives` of one point on plain vectors: B, Bbar, the condition number and the miss.

        The same operations on one sample without the batch's reshapes and loop: the same bits,
        in about two thirds of the time (the continuation's nodes, one after another).
        """
        inverse, condition = self._inverse(K)
        rhs1 = self._padded(d1)
        B = np.einsum("ij,j->i", inverse, rhs1)
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, B, np.zeros(model.nv))
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        drift = pin.getFrameClassicalAcceleration(model, data, self.fid, world).vector[: self.rows]
        rhs2 = self._padded(d2 - drift)
        Bbar = np.einsum("ij,j->i", inverse, rhs2)
        miss = 0.0 if K.shape[0] == K.shape[1] else float(self._miss(K, ((B, rhs1), (Bbar, rhs2))))
        return B, Bbar, condition, miss

    # --- solved points -----------------------------------------------------
    def points(self, s: np.ndarray, guess: np.ndarray, p, R, d1, d2):
        """Solve n points from their targets: (q, B, Bbar, J) stacked, or raise naming the first bad s."""
        self.check_reach(s, p)
        q, residual, K = self.newton(p, R, guess)
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        outside = np.any((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE), axis=1)
        B, Bbar, condition, miss = self.derivatives(q, K, d1, d2)
        bad = ~(residual <= IK_ACCEPT) | outside | ~(condition < SINGULAR_CONDITION) | (miss > 1e-9)
        for i in np.flatnonzero(bad)[:1]:  # the first failure
            self.check(float(s[i]), p[i], R is not None, q[i], residual[i], condition[i], miss[i])
        return q, B, Bbar, K[:, :3].copy()

    def tangent_points(self, s: np.ndarray, guess: np.ndarray, p, R, d1):
        """:meth:`points` for Q and B = Q' alone (no Bbar, so no drift term), with the same checks: (q, B).

        The joint-speed caps sample B inside every grid interval (three points each): the
        second-order kinematics of Bbar, which they never use, would be half of each sample's cost.
        """
        self.check_reach(s, p)
        q, residual, K = self.newton(p, R, guess)
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        outside = np.any((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE), axis=1)
        inverse, condition = self._inverse(K)
        rhs1 = self._padded(d1)
        B = np.einsum("...ij,...j->...i", inverse, rhs1)
        miss = np.zeros(s.shape) if K.shape[-2] == K.shape[-1] else self._miss(K, ((B, rhs1),))
        bad = ~(residual <= IK_ACCEPT) | outside | ~(condition < SINGULAR_CONDITION) | (miss > 1e-9)
        for i in np.flatnonzero(bad)[:1]:  # the first failure
            self.check(float(s[i]), p[i], R is not None, q[i], residual[i], condition[i], miss[i])
        return q, B

    def point(self, s: float, guess: np.ndarray, p, R, d1, d2):
        """:meth:`points` for one point on plain vectors (the targets of that one s): (q, B, Bbar, J)."""
        self.check_reach_at(s, p)
        q, residual, K = self.newton_at(p, R, guess)
        B, Bbar, condition, miss = self.derivatives_at(q, K, d1, d2)
        self.check(s, p, R is not None, q, residual, condition, miss)
        return q, B, Bbar, K[:3].copy()

    # --- checks ------------------------------------------------------------
    def check_reach(self, s: np.ndarray, p: np.ndarray) -> None:
        """Raise for the first target p (n, 3) outside the :class:`Reach` ball, naming its s (n,)."""
        if self.reach is None:
            return
        distance = np.linalg.norm(p - self.reach.centre, axis=-1)
        for i in np.flatnonzero(distance > self.reach.radius + REACH_MARGIN)[:1]:
            raise KinematicsError(
                f"at s = {float(s[i]):.6g} m the contact point cannot reach p = {np.round(p[i], 6).tolist()} m: it is "
                f"{distance[i]:.4g} m from {np.round(self.reach.centre, 6).tolist()} m, farther than the arm reaches "
                f"from there ({self.reach.radius:.4g} m, its links and tool offset laid end to end); "
                "the path leaves the robot's workspace: bring it closer to the robot"
            )

    def check_reach_at(self, s: float, p: np.ndarray) -> None:
        """:meth:`check_reach` for one target p (3,) at s, without the arrays of one."""
        if self.reach is not None:
            offset = p - self.reach.centre
            if math.sqrt(offset @ offset) > self.reach.radius + REACH_MARGIN:
                self.check_reach(np.array([s]), p[None])  # the batch's check, which words the error

    def check_limits(self, s: float, q: np.ndarray) -> None:
        """Raise if a joint of q is outside its position limits (by more than LIMIT_TOLERANCE)."""
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        bad = np.flatnonzero((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE))
        if bad.size:
            i = int(bad[0])
            unit = "m" if self.model.joints[i + 1].shortname().startswith("JointModelP") else "rad"
            raise KinematicsError(
                f"at s = {s:.6g} m joint '{self.model.names[i + 1]}' would be at {q[i]:.6g} {unit}, outside its "
                f"limits [{lo[i]:.6g}, {hi[i]:.6g}] {unit}: move the path or the start configuration"
            )

    def check(self, s: float, p: np.ndarray, oriented: bool, q: np.ndarray, residual, condition, miss) -> None:
        """Raise the first failed check of a solved point, in this order: residual, limits, singularity, consistency."""
        if residual < IK_STALL and not residual <= IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} m the inverse kinematics stalls {residual:.3g}{' (m and rad)' if oriented else ' m'} short of p = "
                f"{np.round(p, 6).tolist()} m" + (" with the asked orientation" if oriented else "")
                + f" (condition number {condition:.3g}): the robot is at (or next to) a singular configuration "
                "there, such as the edge of its workspace (the arm stretched out); move the path away from it"
            )
        if not residual <= IK_ACCEPT:
            raise KinematicsError(
                f"at s = {s:.6g} m the contact point cannot reach p = {np.round(p, 6).tolist()} m"
                + (" with the asked orientation" if oriented else "")
                + f" (the best configuration found misses it by {residual:.3g}{', m and rad' if oriented else ' m'}): "
                "the path leaves the robot's workspace"
            )
        self.check_limits(s, q)
        if not condition < SINGULAR_CONDITION:
            raise KinematicsError(
                f"at s = {s:.6g} m the robot is at (or next to) a singular configuration "
                f"(condition number {condition:.3g}): it cannot move its contact point"
                + ("" if self.rows == 3 else " and tool")
                + " along the path there; move the path away from it"
            )
        if miss > 1e-9:
            raise KinematicsError(
                f"at s = {s:.6g} m the robot cannot move its contact point along the path "
                f"(relative residual {miss:.3g}): the path leaves the directions the joints can move; keep it "
                "where they can move the contact point (a planar robot: in its plane)"
            )
