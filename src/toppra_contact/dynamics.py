r"""Contact dynamics along the path (paper eqs. 2.1, 2.2, 4.7-4.10).

The contact force on the tool is :math:`f = D^T(p)\lambda` (2.2) with
:math:`\lambda = \Lambda(s) u(s)` (4.7, 4.8). The task asks for the normal force
in newtons, :math:`|D^T\lambda| = f_n`, so :math:`\Lambda = f_n / |D|` and the
generalized contact force is :math:`J^T D^T \Lambda u = J^T n f_n u` with
:math:`n` the unit normal into free space.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pinocchio as pin

from .path import ContourPath, Side
from .robot import Robot

#: Normal force in newtons as a function of the path parameter, on contact pieces.
ForceProfile = Callable[[np.ndarray], np.ndarray]


def constant_force(newtons: float) -> ForceProfile:
    """A constant normal force, as in the paper's example (5.13)."""
    return lambda s: np.full(np.shape(s), float(newtons))


def normal_force(cartesian: ContourPath, force: ForceProfile, s: np.ndarray, side: Side) -> np.ndarray:
    """Normal force f_n(s) u(s) in newtons: the requested force in contact, zero elsewhere."""
    s = np.asarray(s, dtype=float).reshape(-1)
    return np.where(cartesian.in_contact(s, side), force(s), 0.0)


def contact_normals(cartesian: ContourPath, s: np.ndarray, side: Side) -> np.ndarray:
    """Unit normal n = D^T/|D| at P(s) on contact pieces, zero on free pieces; shape (N, 3)."""
    s = np.asarray(s, dtype=float).reshape(-1)
    p = cartesian.evaluate(s, 0, side)
    out = np.zeros((s.size, 3))
    index = cartesian.segment_index(s, side)
    for k in np.unique(index):
        surface = cartesian.surfaces[k]
        if surface is not None:
            mask = index == k
            out[mask] = surface.normal(p[mask])
    return out


def contact_torque(robot: Robot, q: np.ndarray, normal: np.ndarray, newtons: float) -> np.ndarray:
    """Generalized contact force J^T(q) D^T Lambda = J^T n f_n of (4.9)."""
    if newtons == 0.0:
        return np.zeros(robot.model.nv)
    return robot.frame_jacobian(q).T @ (normal * newtons)


def joint_torques(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    normal: np.ndarray,
    newtons: np.ndarray,
) -> np.ndarray:
    """T = M qdd + F(q, qd) - J^T D^T lambda (2.1) for samples of shape (N, nq)."""
    model, data = robot.model, robot.data
    tau = np.empty_like(q)
    for i in range(q.shape[0]):
        tau[i] = pin.rnea(model, data, q[i], qd[i], qdd[i]) - contact_torque(
            robot, q[i], normal[i], float(newtons[i])
        )
    return tau
