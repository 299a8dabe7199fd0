r"""Contact dynamics along the path (paper eqs. 2.1, 2.2, 4.7-4.10).

The contact force on the tool is :math:`f = D^T(p)\lambda` (2.2) with
:math:`\lambda = \Lambda(s) u(s)` (4.7, 4.8). The task asks for the normal force
in newtons, :math:`|D^T\lambda| = f_n`, so :math:`\Lambda = f_n / |D|` and the
generalized contact force is :math:`J^T D^T \Lambda u = J^T n f_n u` with
:math:`n` the unit normal into free space. With Coulomb friction (beyond the
paper, see :mod:`.forces`) the surface pushes along :math:`d = n - \mu t`
instead, :math:`t` the unit tangent of the path, and every function below that
takes a direction per newton takes :math:`d`.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pinocchio as pin

from ..exceptions import GeometryError, TaskError
from ..geometry.path import ContourPath, Sides
from .model import Robot

#: Normal force in newtons as a function of the path parameter, on contact pieces.
ForceProfile = Callable[[np.ndarray], np.ndarray]


def constant_force(newtons: float) -> ForceProfile:
    """A constant normal force, as in the paper's example (5.13)."""
    value = float(newtons) if isinstance(newtons, (int, float, np.integer, np.floating)) else math.nan
    if isinstance(newtons, bool) or not (math.isfinite(value) and value >= 0.0):  # the surface can only push (2.5)
        raise TaskError(f"constant_force({newtons!r}): give a finite force >= 0 in N")
    return lambda s: np.full(np.shape(s), value)


def contact_directions(
    cartesian: ContourPath, s: np.ndarray, side: Sides, friction: np.ndarray, index: np.ndarray | None = None
) -> np.ndarray:
    """Force of the surface on the tool per newton of normal force, d = n - mu t; shape (N, 3).

    n = D^T/|D| is the unit normal at P(s), into free space; t = P'/|P'| is the
    direction of sliding (the path is followed with sd >= 0), so Coulomb
    friction mu f_n acts along -t. d = 0 on free pieces. ``index``: the path
    piece of each s (:meth:`~toppra_contact.geometry.path.ContourPath.segment_index`
    with the same ``side``), if the caller has it.
    """
    s = np.asarray(s, dtype=float).reshape(-1)
    index = cartesian.segment_index(s, side) if index is None else index
    mu = np.asarray(friction, dtype=float)
    if mu.shape != s.shape:  # one coefficient for all
        mu = np.broadcast_to(mu, s.shape)
    out = np.zeros((s.size, 3))
    for k, surface in enumerate(cartesian.surfaces):
        if surface is None:
            continue
        mask = index == k
        if not mask.any():
            continue
        # P(s) and P'(s) only where they are needed: on this contact piece
        segment, at = cartesian.segments[k], s[mask]
        try:
            out[mask] = surface.normal(segment(at, 0))
        except GeometryError as exc:  # the surface names the point; here its place on the path is known too
            if getattr(exc, "point_index", None) is None:
                raise
            raise GeometryError(f"at s = {float(at[exc.point_index]):.6g} m on the contact piece "
                                f"[{segment.s_start:.6g}, {segment.s_end:.6g}] m: {exc}") from None
        if np.any(mu[mask]):
            tangent = segment(at, 1)
            out[mask] -= mu[mask, None] * tangent / np.linalg.norm(tangent, axis=1, keepdims=True)
    return out


def generalized_directions(
    robot: Robot, q: np.ndarray, direction: np.ndarray, jacobian: np.ndarray | None = None
) -> np.ndarray:
    """w = J^T(q) d for samples of shape (N, nq) and (N, 3): joint torque per newton of normal force.

    ``jacobian``: the contact point's linear Jacobians at q, shape (N, 3, nv), if
    known (:class:`~toppra_contact.robot.kinematics.JointSamples` carries them).
    """
    if jacobian is not None:
        return np.einsum("nji,nj->ni", jacobian, direction)
    w = np.zeros(np.shape(q))
    for i in np.flatnonzero(np.any(direction != 0.0, axis=1)):  # d = 0 on free pieces
        w[i] = robot.frame_jacobian(q[i]).T @ direction[i]
    return w


def free_torques(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """M qdd + F(q, qd) by RNEA, the torque without contact, for samples of shape (N, nq).

    All samples in one call of Pinocchio's batched RNEA (one thread: what saves
    time is one call instead of N from Python), or one call each where Pinocchio
    is built without it.
    """
    q, qd, qdd = (np.asarray(x, dtype=float).reshape(-1, robot.model.nq) for x in (q, qd, qdd))
    if hasattr(pin, "rneaInParallel") and q.shape[0]:
        # (nq, N) column-major views in and out: no copies
        tau = np.empty((robot.model.nv, q.shape[0]), order="F")
        pin.rneaInParallel(1, robot.pool, q.T, qd.T, qdd.T, tau)
        return tau.T
    model, data = robot.model, robot.data
    return np.array([pin.rnea(model, data, q[i], qd[i], qdd[i]) for i in range(q.shape[0])]).reshape(q.shape)
