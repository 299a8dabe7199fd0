r"""The world is not the model: feedback and model error for the simulations of a plan.

A :class:`Perturbation` says how the simulated robot and part differ from the ones
the plan was made for, and what feedback acts beside the planned feed-forward
torques :math:`T_{ff}(t)`:

- feedback: a joint PD on the planned state,
  :math:`T = T_{ff} + K_p (q_{plan} - q) + K_d (\dot q_{plan} - \dot q)`
  (``kp`` in N m/rad, ``kd`` in N m s/rad; N/m and N s/m on prismatic joints);
- ``payload``: an unmodelled point mass (kg) at the tool point, added to the
  inertia of the tool's link;
- ``mass_scale``: every link's mass and rotational inertia multiplied by K (the
  kinematics unchanged);
- ``approach_error``: each contact surface moved rigidly by M (m) along its unit
  normal at the plan's first entry onto it (into free space for M > 0, so the
  tool meets it early; for M < 0 it arrives M above it and flies on until it
  touches), as a misplaced part is.

Each simulation engine applies these itself (the rigid model here, MuJoCo's from
its own model); the feedback law is the same function for both.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import SolverError
from ..robot.model import Robot


@dataclass(frozen=True)
class Perturbation:
    """Feedback gains and model errors of a simulated run (module docstring)."""

    kp: float = 0.0
    kd: float = 0.0
    payload: float = 0.0
    mass_scale: float = 1.0
    approach_error: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "payload"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise SolverError(f"{name} must be a finite number >= 0, got {value}")
        if not (np.isfinite(self.mass_scale) and self.mass_scale > 0.0):
            raise SolverError(f"mass_scale must be a finite number > 0, got {self.mass_scale}")
        if not np.isfinite(self.approach_error):
            raise SolverError(f"approach_error must be a finite length in m, got {self.approach_error}")

    @property
    def feedback(self) -> bool:
        """Whether a PD acts beside the feed-forward torques."""
        return self.kp > 0.0 or self.kd > 0.0

    @property
    def model_error(self) -> bool:
        """Whether the simulated robot's dynamics differ from the plan's."""
        return self.payload > 0.0 or self.mass_scale != 1.0

    def torque(
        self, tau: np.ndarray, q: np.ndarray, v: np.ndarray, q_plan: np.ndarray, v_plan: np.ndarray
    ) -> np.ndarray:
        r""":math:`T_{ff} + K_p (q_{plan} - q) + K_d (\dot q_{plan} - \dot q)`."""
        if not self.feedback:
            return tau
        return tau + self.kp * (q_plan - q) + self.kd * (v_plan - v)

    def robot(self, robot: Robot) -> Robot:
        """A copy of ``robot`` with the payload and the mass scale (the same one when there are none)."""
        if not self.model_error:
            return robot
        model = robot.model.copy()
        for j in range(1, model.njoints):
            inertia = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                self.mass_scale * inertia.mass, inertia.lever, self.mass_scale * inertia.inertia
            )
        if self.payload > 0.0:
            frame = model.frames[robot.frame_id]
            point_mass = pin.Inertia(self.payload, np.zeros(3), np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(point_mass)
        perturbed = copy.copy(robot)
        perturbed.model = model
        perturbed.data = model.createData()
        perturbed._pool = None
        return perturbed

    def offset(self, surface, entry: np.ndarray) -> np.ndarray:
        """The translation (m) of ``surface`` for an entry at ``entry``: M n(entry)."""
        return self.approach_error * np.asarray(surface.normal(np.asarray(entry, dtype=float)), dtype=float)

    def move(self, surface, offset: np.ndarray):
        """``surface`` translated by ``offset`` (itself when there is no approach error).

        A part's surfaces move together: its mesh and the ribbons its contact pieces lie on.
        """
        if self.approach_error == 0.0:
            return surface
        return MovedSurface(surface, offset)


class MovedSurface:
    r"""A surface translated by ``offset``: :math:`\phi_m(p) = \phi(p - o)`, for the simulations only.

    It has what the simulated contact needs (phi, its gradient and Hessian, the
    normal), not what planning on it would (a contact curve).
    """

    def __init__(self, surface, offset: np.ndarray) -> None:
        self.base = surface
        self.offset = np.asarray(offset, dtype=float)

    def phi(self, p: np.ndarray) -> np.ndarray:
        return self.base.phi(np.asarray(p, dtype=float) - self.offset)

    def gradient(self, p: np.ndarray) -> np.ndarray:
        return self.base.gradient(np.asarray(p, dtype=float) - self.offset)

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return self.base.hessian(np.asarray(p, dtype=float) - self.offset)

    def normal(self, p: np.ndarray) -> np.ndarray:
        return self.base.normal(np.asarray(p, dtype=float) - self.offset)
