"""Robot models: a Pinocchio model and the contact point on it.

The contact point is the origin of a named frame, optionally moved by a
``tool_offset`` expressed in that frame (a polishing tip, say). It is added to
the model as an operational frame, so that every kinematic quantity of the
paper, :math:`p = H(q)` (2.3) and :math:`J(q) = \\partial H/\\partial q`, comes
from Pinocchio's frame algorithms.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from .exceptions import RobotError

CONTACT_FRAME = "toppra_contact_point"


class Robot:
    """A Pinocchio model with a contact point.

    Attributes:
        model: Pinocchio model (Euclidean joints only: nq == nv).
        data: Pinocchio data for ``model``.
        frame_id: Index of the contact-point frame in ``model.frames``.
        name: Human-readable name (file or example-robot-data name).
    """

    def __init__(
        self,
        model: pin.Model,
        frame: str,
        tool_offset: Sequence[float] | None = None,
        name: str = "robot",
    ) -> None:
        if model.nq != model.nv:
            raise RobotError(
                f"{name}: nq = {model.nq} differs from nv = {model.nv}; joints with a "
                "non-Euclidean configuration (continuous, free-flyer) are not supported: "
                "lock them or use revolute/prismatic joints"
            )
        if not model.existFrame(frame):
            known = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise RobotError(f"{name}: no frame named '{frame}'; frames are: {known}")
        offset = np.zeros(3) if tool_offset is None else np.asarray(tool_offset, dtype=float)
        if offset.shape != (3,):
            raise RobotError(f"{name}: tool_offset must have 3 components, got {offset.shape}")
        model = model.copy()
        parent_frame = model.getFrameId(frame)
        parent = model.frames[parent_frame]
        placement = parent.placement * pin.SE3(np.eye(3), offset)
        self.frame_id = model.addFrame(
            pin.Frame(CONTACT_FRAME, parent.parentJoint, parent_frame, placement, pin.FrameType.OP_FRAME)
        )
        self.model = model
        self.data = model.createData()
        self.name = name
        self.frame = frame
        self.tool_offset = offset

    @classmethod
    def from_urdf(
        cls, urdf: str | Path, frame: str, tool_offset: Sequence[float] | None = None
    ) -> "Robot":
        """Load a robot from a URDF file (only its kinematics and dynamics are read)."""
        urdf = Path(urdf)
        if not urdf.is_file():
            raise RobotError(f"URDF file not found: {urdf}")
        try:
            model = pin.buildModelFromUrdf(str(urdf))
        except (RuntimeError, ValueError) as exc:
            raise RobotError(f"cannot parse URDF {urdf}: {exc}") from None
        return cls(model, frame, tool_offset, name=urdf.name)

    @classmethod
    def from_example_robot_data(
        cls, robot_name: str, frame: str, tool_offset: Sequence[float] | None = None
    ) -> "Robot":
        """Load a robot shipped by example-robot-data, e.g. ``"ur5"``."""
        import example_robot_data

        try:
            wrapper = example_robot_data.load(robot_name)
        except (ValueError, KeyError, ImportError, RuntimeError) as exc:
            raise RobotError(f"example-robot-data has no robot '{robot_name}': {exc}") from None
        return cls(wrapper.model, frame, tool_offset, name=robot_name)

    @property
    def nq(self) -> int:
        return self.model.nq

    def frame_position(self, q: np.ndarray) -> np.ndarray:
        """Contact point p = H(q) in world coordinates (2.3)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame_id].translation.copy()

    def frame_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian J(q) = dH/dq of the contact point, world axes, shape (3, nv)."""
        jac = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return jac[:3].copy()

    def frame_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Drift dJ/dt v of the contact point: its acceleration at zero joint acceleration."""
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).linear.copy()

    def effort_limit(self) -> np.ndarray:
        """Effort limits read from the model (URDF ``<limit effort=...>``)."""
        return np.asarray(self.model.effortLimit, dtype=float).copy()

    def velocity_limit(self) -> np.ndarray:
        """Velocity limits read from the model (URDF ``<limit velocity=...>``)."""
        return np.asarray(self.model.velocityLimit, dtype=float).copy()
