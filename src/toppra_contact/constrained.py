r"""The unilaterally constrained dynamics (2.1)-(2.7) with Pinocchio's constrained algorithms.

In contact the scalar constraint :math:`\phi(H(q)) = 0` has the row
:math:`G(q) = D(p) J(q)` (1 x nv) and, differentiated twice,

.. math:: \ddot\phi = G \ddot q + \underbrace{D \dot J \dot q
          + \dot p^T \nabla^2\phi\, \dot p}_{\text{drift}} = 0 .

``pinocchio.forwardDynamics`` solves :math:`M \ddot q + F = T + G^T \lambda`
(2.1, 2.2) with :math:`G \ddot q = -\text{drift}` and gives the multiplier
:math:`\lambda`; the normal force in newtons is :math:`|D| \lambda`, and
:math:`\lambda < 0` (2.5) means the surface would have to pull: contact is
lost. ``pinocchio.impulseDynamics`` applies the inelastic impact law (2.7) with
:math:`G \dot q^+ = 0` and gives the impulse :math:`\xi` of (3.1), (3.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .robot import Robot
from .surfaces import Surface


@dataclass(frozen=True)
class ContactRow:
    """The contact constraint at a state (q, v).

    Attributes:
        phi: Constraint value phi(H(q)) (the surface's own units).
        phi_dot: Its rate G v.
        row: G = D J, shape (1, nv).
        drift: D Jdot v + pdot^T Hess(phi) pdot, the part of phi_ddot at zero qdd.
        gradient_norm: |D(p)|, newtons per unit of lambda.
    """

    phi: float
    phi_dot: float
    row: np.ndarray
    drift: float
    gradient_norm: float


def contact_row(robot: Robot, surface: Surface, q: np.ndarray, v: np.ndarray) -> ContactRow:
    """The constraint row G, its drift and phi, phi_dot at (q, v)."""
    p = robot.frame_position(q)
    J = robot.frame_jacobian(q)
    D = surface.gradient(p)
    p_dot = J @ v
    drift = float(D @ robot.frame_drift(q, v) + p_dot @ surface.hessian(p) @ p_dot)
    row = (D @ J)[None, :]
    return ContactRow(float(surface.phi(p)), float(row[0] @ v), row, drift, float(np.linalg.norm(D)))


def free_acceleration(robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd of the open chain M qdd + F = T (2.1 with lambda = 0), by Pinocchio's ABA."""
    return pin.aba(robot.model, robot.data, q, v, tau).copy()


def constrained_acceleration(
    robot: Robot,
    surface: Surface,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    stiffness: float = 0.0,
    damping: float = 0.0,
) -> tuple[np.ndarray, float, ContactRow]:
    r"""qdd and lambda of (2.1), (2.2) in contact, by ``pinocchio.forwardDynamics``.

    With ``stiffness`` :math:`k` and ``damping`` :math:`d` (Baumgarte) the
    constraint is :math:`\ddot\phi + d \dot\phi + k \phi = 0` instead of
    :math:`\ddot\phi = 0`; zero gains give the exact dynamics.
    """
    c = contact_row(robot, surface, q, v)
    gamma = np.array([c.drift + damping * c.phi_dot + stiffness * c.phi])
    qdd = pin.forwardDynamics(robot.model, robot.data, q, v, tau, c.row, gamma).copy()
    return qdd, float(robot.data.lambda_c[0]), c


def impact(robot: Robot, surface: Surface, q: np.ndarray, v_before: np.ndarray) -> tuple[np.ndarray, float]:
    """Velocity after an inelastic impact (2.7), (3.1) and the impulse xi, by ``pinocchio.impulseDynamics``."""
    row = contact_row(robot, surface, q, v_before).row
    v_after = pin.impulseDynamics(robot.model, robot.data, q, v_before, row).copy()
    return v_after, float(robot.data.impulse_c[0])
