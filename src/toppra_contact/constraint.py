r"""The joint-torque constraint with the contact term, as a toppra constraint (4.10)-(4.13).

Along the joint path, (4.10) reads

.. math::

    T = \underbrace{M B}_{a(s)} \ddot s
      + \underbrace{(M \bar B + C(Q, B) B)}_{b(s)} \dot s^2
      + \underbrace{g(Q) - J^T D^T \Lambda(s) u(s)}_{c(s)},

and the torque box (4.12) :math:`T^{min} \le T \le T^{max}` makes it a
canonical linear constraint of toppra: :math:`a u + b x + c = v`,
:math:`F v \le g` with :math:`u = \ddot s`, :math:`x = \dot s^2`.

At a breakpoint s1 or s2 the curvature and the contact term jump (the cusps
and jumps of the paper's Fig. 8). The constraint row of gridpoint i governs
the interval [s_i, s_i+1]: its start is evaluated as a right-hand limit and,
with the interpolation scheme, its end as a left-hand limit, so each side of a
breakpoint sees its own piece of the path.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pinocchio as pin
from toppra.constraint import DiscretizationType, LinearConstraint

from .dynamics import ForceProfile, contact_normals, contact_torque, normal_force
from .exceptions import DynamicsError
from .kinematics import JointPath, JointSamples
from .path import Side


class ContactTorqueConstraint(LinearConstraint):
    """Torque limits (4.12) on a unilaterally constrained robot pressing with a given force.

    Args:
        torque_limit: Shape (nq,) for |T_i| <= limit_i, or (nq, 2) for [lower, upper].
        force: Requested normal force f_n(s) in newtons on the contact pieces.
        discretization_scheme: toppra's Collocation or Interpolation (default).
    """

    def __init__(
        self,
        torque_limit: Sequence[float] | np.ndarray,
        force: ForceProfile,
        discretization_scheme: DiscretizationType = DiscretizationType.Interpolation,
    ) -> None:
        super().__init__()
        limit = np.asarray(torque_limit, dtype=float)
        if limit.ndim == 1:
            limit = np.stack([-limit, limit], axis=1)
        if limit.ndim != 2 or limit.shape[1] != 2 or not np.all(limit[:, 0] < limit[:, 1]):
            raise DynamicsError(f"torque limits must be an increasing [lower, upper] pair per joint, got {limit.tolist()}")
        self.torque_limit = limit
        self.force = force
        self.dof = limit.shape[0]
        self.identical = True
        self.set_discretization_type(discretization_scheme)
        self._format_string = f"    Torque limit: {limit.tolist()}\n"

    def coefficients(self, path: JointPath, samples: JointSamples, side: Side) -> tuple[np.ndarray, ...]:
        """a(s), b(s), c(s) of (4.10) at the samples, shape (N, nq) each."""
        robot = path.robot
        model, data = robot.model, robot.data
        zero = np.zeros(model.nv)
        newtons = normal_force(path.cartesian, self.force, samples.s, side)
        normals = contact_normals(path.cartesian, samples.s, side)
        n = samples.s.size
        a, b, c = (np.empty((n, model.nv)) for _ in range(3))
        for i in range(n):
            q = samples.q[i]
            g = pin.computeGeneralizedGravity(model, data, q)
            a[i] = pin.rnea(model, data, q, zero, samples.B[i]) - g
            b[i] = pin.rnea(model, data, q, samples.B[i], samples.Bbar[i]) - g
            c[i] = g - contact_torque(robot, q, normals[i], float(newtons[i]))
        return a, b, c

    def compute_constraint_params(self, path: JointPath, gridpoints: np.ndarray, *args, **kwargs):
        if path.dof != self.dof:
            raise DynamicsError(f"{self.dof} torque limits given for a robot with {path.dof} joints")
        gridpoints = np.asarray(gridpoints, dtype=float)
        # start of each interval (and the last gridpoint) from inside the path's interval
        right = path.evaluate(gridpoints[:-1], "right")
        left_end = path.evaluate(gridpoints[-1:], "left")
        a, b, c = (
            np.vstack([r, l])
            for r, l in zip(self.coefficients(path, right, "right"), self.coefficients(path, left_end, "left"))
        )
        F = np.vstack([np.eye(self.dof), -np.eye(self.dof)])
        h = np.concatenate([self.torque_limit[:, 1], -self.torque_limit[:, 0]])
        if self.discretization_type == DiscretizationType.Collocation:
            return a, b, c, F, h, None, None
        # interval ends as left-hand limits: they differ from a, b, c only at breakpoints
        a_end, b_end, c_end = a[1:].copy(), b[1:].copy(), c[1:].copy()
        breaks = path.cartesian.breakpoints
        inner = np.flatnonzero(np.isin(gridpoints[1:-1], breaks))
        if inner.size:
            left = path.evaluate(gridpoints[1:-1][inner], "left")
            a_end[inner], b_end[inner], c_end[inner] = self.coefficients(path, left, "left")
        deltas = np.diff(gridpoints)[:, None]
        # toppra's interpolation rows: constraint at s_i+1 with x_i+1 = x_i + 2 delta u_i
        a_int = np.hstack([a, np.vstack([a_end + 2.0 * deltas * b_end, a[-1:]])])
        b_int = np.hstack([b, np.vstack([b_end, b[-1:]])])
        c_int = np.hstack([c, np.vstack([c_end, c[-1:]])])
        zeros = np.zeros_like(F)
        F_int = np.block([[F, zeros], [zeros, F]])
        return a_int, b_int, c_int, F_int, np.concatenate([h, h]), None, None
