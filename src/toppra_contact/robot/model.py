"""Robot models: a Pinocchio model and the contact point on it.

The contact point is the origin of a named frame, optionally moved by a
``tool_offset`` expressed in that frame (a polishing tip, say), and the contact
frame's axes optionally turned by a ``tool_rotation`` (roll, pitch, yaw), as a URDF
fixed joint's ``<origin xyz rpy>``: the contact frame is
:math:`{}^{F}M_C = (R_{rpy}, t_{offset})` in the named frame F, with
:math:`R_{rpy} = R_z(\\text{yaw}) R_y(\\text{pitch}) R_x(\\text{roll})` (``pin.rpy.rpyToMatrix``).
It is added to the model as an operational frame, so that every kinematic quantity of the
paper, :math:`p = H(q)` (2.3) and :math:`J(q) = \\partial H/\\partial q`, comes
from Pinocchio's frame algorithms, and the tool orientation of ``[path] orientation``
is that frame's.

Joints that cannot move the contact point (those off the kinematic chain from
the root to the contact frame, e.g. the Panda's two finger joints) are locked
at the robot's reference configuration with ``pin.buildReducedModel``: the
Panda of example-robot-data (nq = 9) becomes its 7-joint arm, the hand's mass
carried rigidly by the last link.
"""

from __future__ import annotations

import os
import sys
import tempfile
from xml.etree import ElementTree
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import RobotError


@contextmanager
def _native_stderr() -> Iterator[Callable[[], list[str]]]:
    """Capture what C++ code writes on file descriptor 2 (urdfdom's parse errors).

    Yields a function that returns the captured lines once the block has ended.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        lines: list[str] = []
        try:
            yield lambda: lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode(errors="replace").splitlines())

CONTACT_FRAME = "toppra_contact_point"


def _mimic_joints(urdf: str | Path | None) -> dict[str, str]:
    """The URDF's mimic joints, each named with the joint it follows (``<mimic joint=...>``).

    Pinocchio's parser makes a mimic joint an independent one; read from the XML, which the
    parser has accepted. Not a URDF (an SDF, no file): none.
    """
    if urdf is None or Path(urdf).suffix.lower() != ".urdf":
        return {}
    try:
        root = ElementTree.parse(urdf).getroot()
    except (ElementTree.ParseError, OSError):
        return {}
    return {
        str(joint.get("name")): str(mimic.get("joint"))
        for joint in root.iter("joint")
        if (mimic := joint.find("mimic")) is not None
    }


def _three_finite(value: Sequence[float] | None, refusal: str) -> np.ndarray:
    """``value`` as 3 finite floats, zeros if None; else a RobotError ``refusal`` (a NaN would only show later,
    as a miss of NaN m or a frame turned by NaN)."""
    if value is None:
        return np.zeros(3)
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        vector = None
    if vector is None or vector.shape != (3,) or not np.isfinite(vector).all():
        raise RobotError(refusal)
    return vector


def _tool_offset(name: str, tool_offset: Sequence[float] | None) -> np.ndarray:
    """``tool_offset`` as 3 finite floats (metres, in the frame); zeros if None."""
    return _three_finite(tool_offset, (
        f"{name}: tool_offset must be 3 finite numbers (metres, in the frame), got {tool_offset!r}: "
        "give the contact point's offset from the frame's origin, e.g. [0, 0, 0.05]"))


def _tool_rotation(name: str, tool_rotation: Sequence[float] | None) -> np.ndarray:
    """``tool_rotation`` as 3 finite floats (roll, pitch, yaw in rad, a URDF ``<origin rpy>``); zeros if None."""
    return _three_finite(tool_rotation, (
        f"{name}: tool_rotation must be 3 finite numbers (roll, pitch, yaw in radians, as a URDF <origin rpy>), "
        f"got {tool_rotation!r}: give the contact frame's rotation in the frame's axes, e.g. [0, pi / 2, 0] "
        "(its z-axis along the frame's x-axis)"))


def _package_dirs(package_dirs: str | Path | Sequence[str | Path] | None) -> list[Path] | None:
    """The directories ``package://`` URIs are resolved in, each checked; one str or Path is one directory."""
    if package_dirs is None:
        return None
    if isinstance(package_dirs, (str, os.PathLike)):
        package_dirs = [package_dirs]  # a str is a sequence too: of characters, no directories
    try:
        dirs = list(package_dirs)
    except TypeError:
        dirs = None
    if dirs is None or not all(isinstance(d, (str, os.PathLike)) for d in dirs):
        raise RobotError(
            f"package_dirs must be a directory or a list of directories (str or Path), got {package_dirs!r}"
        )
    for d in dirs:
        if not Path(d).is_dir():
            raise RobotError(f"package directory not found: {d}")
    return [Path(d) for d in dirs]


#: Pinocchio's unbounded revolute joints (a URDF ``continuous`` joint, q = (cos, sin)) and their angle joints
_ANGLE_JOINTS = {"JointModelRUBX": pin.JointModelRX, "JointModelRUBY": pin.JointModelRY, "JointModelRUBZ": pin.JointModelRZ}
#: The model's per-velocity arrays (one value per joint velocity), copied as they are
_VELOCITY_ARRAYS = (
    "armature", "damping", "effortLimit", "friction", "lowerDryFrictionLimit", "lowerEffortLimit",
    "lowerVelocityLimit", "rotorGearRatio", "rotorInertia", "upperDryFrictionLimit", "upperEffortLimit",
    "upperVelocityLimit", "velocityLimit",
)


def _angle_joints(model: pin.Model, reference: np.ndarray) -> tuple[pin.Model, np.ndarray]:
    """``model`` with each continuous joint (q = (cos θ, sin θ), nq = 2, nv = 1) as a revolute joint of angle θ.

    The same kinematics and dynamics: R(θ) = R(atan2(sin, cos)), the joint's velocity θ̇ as before; the angle
    is unbounded (position limits ∓inf), so continuation carries it through ±π. ``reference`` is mapped to the
    angles (θ = atan2(sin, cos)). A model with none is returned as it is.
    """
    kinds = [model.joints[j].shortname() for j in range(model.njoints)]
    if not any(k in _ANGLE_JOINTS or k == "JointModelRevoluteUnboundedUnaligned" for k in kinds):
        return model, reference
    angles = pin.Model()
    angles.name, angles.gravity = model.name, model.gravity
    lower, upper, q = [], [], []
    for j in range(1, model.njoints):
        joint, k, n = model.joints[j], kinds[j], model.nqs[j]
        segment = slice(model.idx_qs[j], model.idx_qs[j] + n)
        if k in _ANGLE_JOINTS or k == "JointModelRevoluteUnboundedUnaligned":
            replaced = (_ANGLE_JOINTS[k]() if k in _ANGLE_JOINTS
                        else pin.JointModelRevoluteUnaligned(np.asarray(joint.extract().axis, dtype=float)))
            c, s = reference[segment]
            lower.append([-np.inf]), upper.append([np.inf]), q.append([np.arctan2(s, c)])
        else:
            replaced = joint.extract() if hasattr(joint, "extract") else joint
            lower.append(model.lowerPositionLimit[segment]), upper.append(model.upperPositionLimit[segment])
            q.append(reference[segment])
        index = angles.addJoint(int(model.parents[j]), replaced, model.jointPlacements[j], model.names[j])
        angles.appendBodyToJoint(index, model.inertias[j], pin.SE3.Identity())
    for frame in list(model.frames)[1:]:  # the universe is the new model's own first frame
        angles.addFrame(pin.Frame(frame), False)  # the joints carry the inertias already
    for name in _VELOCITY_ARRAYS:
        if hasattr(model, name):
            setattr(angles, name, np.array(getattr(model, name), dtype=float))
    angles.lowerPositionLimit, angles.upperPositionLimit = np.concatenate(lower), np.concatenate(upper)
    return angles, np.concatenate(q).astype(float)


def _frame_id(model: pin.Model, frame: str, name: str) -> int:
    """Index of the frame named ``frame``, which exists; several of that name must be one placement.

    A URDF may name a fixed joint as the link it carries (example-robot-data's Z1: ``gripperStator``):
    both frames are then the same origin and axes on the same joint, and either is the frame.
    Pinocchio's ``getFrameId`` refuses any name two frames share.
    """
    ids = [i for i, f in enumerate(model.frames) if f.name == frame]
    first = model.frames[ids[0]]
    if all(model.frames[i].parentJoint == first.parentJoint
           and model.frames[i].placement.isApprox(first.placement, 1e-12) for i in ids[1:]):
        return ids[0]
    kinds = ", ".join(
        f"a {str(model.frames[i].type).rsplit('.', 1)[-1]} frame on joint {model.names[model.frames[i].parentJoint]}"
        for i in ids
    )
    raise RobotError(
        f"{name}: {len(ids)} frames are named '{frame}' ({kinds}) and are not at the same place, so the "
        "contact point is ambiguous: rename one of them in the URDF (its link or joint name)"
    )


def _same_loader(robot_name: str, loader: type, robots: dict) -> None:
    """Refuse a robot name example-robot-data maps to another robot's loader.

    Its table maps ``"ur3"`` to ``UR5Loader``, the loader of ``"ur5"``, whose URDF is
    ``ur5_robot.urdf``: the name would silently plan a UR5. A loader shared by two names
    belongs to the one its URDF file is named after.
    """
    urdf = str(loader.urdf_filename or "")
    owners = [k for k, v in robots.items() if v is loader and k != robot_name and urdf.startswith(k)]
    if not owners or urdf.startswith(robot_name):
        return
    own = sorted(k for k, v in robots.items() if str(v.urdf_filename or "").startswith(robot_name))
    raise RobotError(
        f"example-robot-data maps '{robot_name}' to {loader.__name__}, the loader of '{owners[0]}' ({urdf}): "
        f"it would plan the {owners[0]}, not the {robot_name}; "
        + (f"set [robot] example_robot_data to one of {', '.join(own)}, or " if own else "")
        + f"give the {robot_name}'s URDF with [robot] urdf (example-robot-data's are in its {loader.path} folder)"
    )


class Robot:
    """A Pinocchio model with a contact point.

    Attributes:
        model: Pinocchio model (Euclidean joints only: nq == nv; a continuous joint is a
            revolute one of unbounded angle), joints off the contact point's chain locked.
        data: Pinocchio data for ``model``.
        frame_id: Index of the contact frame in ``model.frames``: ``frame`` moved by ``tool_offset``
            and turned by ``tool_rotation``.
        tool_offset: The contact point in ``frame``'s axes (m), zeros without one.
        tool_rotation: The contact frame's (roll, pitch, yaw) in ``frame``'s axes (rad, a URDF
            ``<origin rpy>``: R = Rz(yaw) Ry(pitch) Rx(roll)), zeros without one.
        name: Human-readable name (file or example-robot-data name).
        q_reference: Reference configuration of ``model`` (example-robot-data's
            ``q0``, else the neutral one); the default start of inverse kinematics.
        locked_joints: Names of the joints locked because they cannot move the contact point.
        visual_model, collision_model: Geometry models when loaded (meshes), else None.
    """

    def __init__(
        self,
        model: pin.Model,
        frame: str,
        tool_offset: Sequence[float] | None = None,
        name: str = "robot",
        reference: np.ndarray | None = None,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        mimic: dict[str, str] | None = None,
        *,
        tool_rotation: Sequence[float] | None = None,
    ) -> None:
        offset = _tool_offset(name, tool_offset)
        rpy = _tool_rotation(name, tool_rotation)
        if not isinstance(frame, str) or not model.existFrame(frame):
            known = ", ".join(dict.fromkeys(f.name for f in model.frames if f.name != "universe"))  # a name two frames share, once
            what = f"no frame named '{frame}'" if isinstance(frame, str) else (
                f"frame must be a frame's name (a str), got {frame!r} ({type(frame).__name__})")
            raise RobotError(f"{name}: {what}; set [robot] frame to one of: {known}")
        if model.frames[_frame_id(model, frame, name)].parentJoint == 0:
            # no joint moves it: every joint would be locked, and there is no contact point to plan for
            moving = ", ".join(f.name for f in model.frames if f.parentJoint != 0)
            raise RobotError(
                f"{name}: frame '{frame}' is fixed to the world (no joint moves it), so it cannot be the contact "
                f"point; set [robot] frame to a frame of the arm: {moving}"
            )
        reference = pin.neutral(model) if reference is None else np.asarray(reference, dtype=float)
        if reference.shape != (model.nq,):
            raise RobotError(f"{name}: reference configuration has {reference.size} values, the model nq = {model.nq}")
        # lock what cannot move the contact point: it only adds null-space joints
        chain = set(model.supports[model.frames[_frame_id(model, frame, name)].parentJoint])
        locked = [j for j in range(1, model.njoints) if j not in chain]
        coupled = [model.names[j] for j in sorted(chain) if j > 0 and model.names[j] in (mimic or {})]
        if coupled:
            # off the chain a mimic joint is locked with the rest; on it, it would be planned as a free joint
            raise RobotError(
                f"{name}: joint {coupled[0]} mimics joint {mimic[coupled[0]]} (its URDF <mimic>) and moves frame "
                f"'{frame}', but the planner would drive it as a joint of its own, off its coupling: make it a "
                "fixed joint in the URDF, or set [robot] frame to a frame before it"
            )
        self.locked_joints = [model.names[j] for j in locked]
        if locked:
            kept = [j for j in range(1, model.njoints) if j in chain]
            reduced_reference = np.concatenate(
                [reference[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] for j in kept]
            )
            geometry = [g for g in (visual_model, collision_model) if g is not None]
            if geometry:
                model, reduced = pin.buildReducedModel(model, geometry, locked, reference)
                reduced = list(reduced)
                visual_model = reduced.pop(0) if visual_model is not None else None
                collision_model = reduced.pop(0) if collision_model is not None else None
            else:
                model = pin.buildReducedModel(model, locked, reference)
            reference = reduced_reference
        model, reference = _angle_joints(model, reference)
        if model.nq != model.nv:
            other = [f"{model.names[j]} ({model.joints[j].shortname().removeprefix('JointModel')})"
                     for j in range(1, model.njoints) if model.nqs[j] != model.nvs[j]]
            raise RobotError(
                f"{name}: joint {', '.join(other)} moves frame '{frame}' and has no vector configuration (nq = "
                f"{model.nq}, nv = {model.nv}); a floating base (free-flyer) or a spherical or planar joint is not "
                "planned: give a fixed-base URDF whose joints are revolute, continuous or prismatic"
            )
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        inverted = [model.names[j] for j in range(1, model.njoints) if model.nqs[j]
                    and np.any(lower[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]]
                               > upper[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]])]
        if inverted:
            k = model.idx_qs[model.getJointId(inverted[0])]
            raise RobotError(
                f"{name}: joint {inverted[0]}'s position limits are inverted, lower {lower[k]:g} > upper {upper[k]:g}"
                + (f" (also {', '.join(inverted[1:])})" if len(inverted) > 1 else "")
                + ": fix the model's <limit lower=... upper=...>"
            )
        model = model.copy()
        parent_frame = _frame_id(model, frame, name)
        parent = model.frames[parent_frame]
        # the contact frame in the named one: SE3(R, offset), R = Rz(yaw) Ry(pitch) Rx(roll) as a URDF <origin rpy>
        rotation = pin.rpy.rpyToMatrix(rpy) if rpy.any() else np.eye(3)
        placement = parent.placement * pin.SE3(rotation, offset)
        self.frame_id = model.addFrame(
            pin.Frame(CONTACT_FRAME, parent.parentJoint, parent_frame, placement, pin.FrameType.OP_FRAME)
        )
        self.model = model
        self.data = model.createData()
        self._pool = None
        self.name = name
        self.frame = frame
        self.tool_offset = offset
        self.tool_rotation = rpy
        self.q_reference = reference
        self.visual_model = visual_model
        self.collision_model = collision_model

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        frame: str,
        tool_offset: Sequence[float] | None = None,
        package_dirs: str | Path | Sequence[str | Path] | None = None,
        *,
        tool_rotation: Sequence[float] | None = None,
    ) -> "Robot":
        """Load a robot from a URDF file.

        Without ``package_dirs`` only the kinematics and dynamics are read (meshes
        are not needed to plan); with them the visual and collision meshes are
        loaded too (``package://`` URIs resolved in those directories; one str or
        Path is one directory).
        """
        if not isinstance(urdf, (str, os.PathLike)):
            raise RobotError(f"urdf must be the path of a .urdf file (a str or Path), got {urdf!r} ({type(urdf).__name__})")
        urdf = Path(urdf)
        if urdf.is_dir():
            raise RobotError(f"{urdf} is a folder, not a URDF file: give the .urdf file ([robot] urdf is relative to the task file)")
        if not urdf.is_file():
            raise RobotError(f"URDF file not found: {urdf} ([robot] urdf is relative to the task file)")
        visual = collision = None
        package_dirs = _package_dirs(package_dirs)
        error = None
        with _native_stderr() as complaints:
            try:
                if package_dirs is None:
                    model = pin.buildModelFromUrdf(str(urdf))
                else:
                    model, collision, visual = pin.buildModelsFromUrdf(
                        str(urdf), package_dirs=[str(d) for d in package_dirs]
                    )
            except (RuntimeError, ValueError) as exc:
                error = exc
        if error is not None:
            # the URDF parser explains itself on the process's stderr, several lines: keep the first
            why = next((x.strip().removeprefix("Error:").strip() for x in complaints() if x.strip()), str(error))
            raise RobotError(f"cannot load URDF {urdf}: {why}; fix the file or give another one".splitlines()[0]) from None
        return cls(model, frame, tool_offset, urdf.name, None, visual, collision, _mimic_joints(urdf),
                   tool_rotation=tool_rotation)

    @classmethod
    def from_example_robot_data(
        cls, robot_name: str, frame: str, tool_offset: Sequence[float] | None = None, geometry: bool = False,
        *, tool_rotation: Sequence[float] | None = None,
    ) -> "Robot":
        """Load a robot shipped by example-robot-data, e.g. ``"ur5"`` or ``"panda"``.

        Planning needs no meshes, and parsing them takes most of a second: by
        default only the URDF's kinematics and dynamics are read, from the file
        example-robot-data's path helpers find, with the reference posture (and
        rotor parameters) of its SRDF. Robots whose loader does more than that,
        and ``geometry=True``, go through example-robot-data's own loader,
        meshes included.
        """
        from os.path import join

        from example_robot_data import robots_loader
        from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

        loader = robots_loader.ROBOTS.get(robot_name)
        if loader is None:
            known = ", ".join(sorted(robots_loader.ROBOTS))
            raise RobotError(
                f"example-robot-data has no robot '{robot_name}': set [robot] example_robot_data to one of {known}"
            )
        _same_loader(robot_name, loader, robots_loader.ROBOTS)
        plain = (
            loader.__init__ is RobotLoader.__init__ and loader.urdf_filename and not loader.sdf_filename
            and not loader.free_flyer
        )
        if geometry or not plain:
            try:
                loaded = robots_loader.loader(robot_name)
            except (ValueError, KeyError, ImportError, RuntimeError, OSError) as exc:
                raise RobotError(f"example-robot-data cannot load '{robot_name}': {exc}") from None
            wrapper = loaded.robot
            return cls(
                wrapper.model, frame, tool_offset, robot_name, wrapper.q0, wrapper.visual_model,
                wrapper.collision_model, _mimic_joints(getattr(loaded, "df_path", None)), tool_rotation=tool_rotation,
            )
        urdf = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
        try:
            root = loader.model_path or getModelPath(urdf)
            model = pin.buildModelFromUrdf(join(root, urdf))
            reference = pin.neutral(model)
            if loader.srdf_filename:
                srdf = join(root, loader.path, loader.srdf_subpath, loader.srdf_filename)
                reference = readParamsFromSrdf(model, srdf, False, loader.has_rotor_parameters, loader.ref_posture)
        except (ValueError, KeyError, RuntimeError, OSError) as exc:
            raise RobotError(f"example-robot-data cannot load '{robot_name}': {exc}".splitlines()[0]) from None
        return cls(model, frame, tool_offset, robot_name, reference, mimic=_mimic_joints(join(root, urdf)),
                   tool_rotation=tool_rotation)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def pool(self) -> "pin.ModelPool":
        """A pool of one model and data for Pinocchio's batched algorithms (``rneaInParallel``)."""
        if self._pool is None:
            self._pool = pin.ModelPool(self.model, 1)
        return self._pool

    def _vector(self, x: ArrayLike, name: str = "q") -> np.ndarray:
        """``x`` (a configuration or a joint velocity, any array-like) as a float vector of nq values."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.model.nq,):
            raise RobotError(
                f"{self.name}: {name} has shape {x.shape} for a robot with {self.model.nq} joints"
                + (f" ({', '.join(self.locked_joints)} locked)" if self.locked_joints else "")
                + f": give {self.model.nq} values"
            )
        return x

    def frame_position(self, q: ArrayLike) -> np.ndarray:
        """Contact point p = H(q) in world coordinates (2.3)."""
        pin.framesForwardKinematics(self.model, self.data, self._vector(q))
        return self.data.oMf[self.frame_id].translation.copy()

    def frame_jacobian(self, q: ArrayLike) -> np.ndarray:
        """Linear Jacobian J(q) = dH/dq of the contact point, world axes, shape (3, nv)."""
        jac = pin.computeFrameJacobian(
            self.model, self.data, self._vector(q), self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return jac[:3].copy()

    def frame_rotation(self, q: ArrayLike) -> np.ndarray:
        """Orientation of the contact frame in world coordinates, shape (3, 3)."""
        pin.framesForwardKinematics(self.model, self.data, self._vector(q))
        return self.data.oMf[self.frame_id].rotation.copy()

    def frame_jacobian_6d(self, q: ArrayLike) -> np.ndarray:
        """Jacobian of the contact point's velocity and the frame's angular velocity, world axes, (6, nv)."""
        return pin.computeFrameJacobian(
            self.model, self.data, self._vector(q), self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def frame_drift_6d(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Drift dJ/dt v of the 6-D Jacobian: contact-point and angular acceleration at zero qdd."""
        pin.forwardKinematics(self.model, self.data, self._vector(q), self._vector(v, "v"), np.zeros(self.model.nv))
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).vector.copy()

    def frame_motion(self, q: ArrayLike, v: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p = H(q), J(q) and the drift dJ/dt v of the contact point from one forward-kinematics pass:
        :meth:`frame_position`, :meth:`frame_jacobian` and :meth:`frame_drift` at once."""
        model, data, frame, world = self.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(model, data, self._vector(q), self._vector(v, "v"), np.zeros(model.nv))
        pin.computeJointJacobians(model, data)  # from the placements just computed
        pin.updateFramePlacement(model, data, frame)
        return (
            data.oMf[frame].translation.copy(),
            pin.getFrameJacobian(model, data, frame, world)[:3].copy(),
            pin.getFrameClassicalAcceleration(model, data, frame, world).linear.copy(),
        )

    def frame_drift(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Drift dJ/dt v of the contact point: its acceleration at zero joint acceleration."""
        pin.forwardKinematics(self.model, self.data, self._vector(q), self._vector(v, "v"), np.zeros(self.model.nv))
        return pin.getFrameClassicalAcceleration(
            self.model, self.data, self.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).linear.copy()

    def effort_limit(self) -> np.ndarray:
        """Effort limits read from the model (URDF ``<limit effort=...>``)."""
        return np.asarray(self.model.effortLimit, dtype=float).copy()

    def velocity_limit(self) -> np.ndarray:
        """Velocity limits read from the model (URDF ``<limit velocity=...>``)."""
        return np.asarray(self.model.velocityLimit, dtype=float).copy()
