"""Published limits of real arms: the presets of ``presets.toml`` beside this module.

``[limits] preset = "franka_panda"`` in a task (and ``toppra-contact check --limits franka_panda``)
takes every limit the manufacturer publishes for that arm: joint torques, velocities,
accelerations, jerks, torque rates and positions, whichever it publishes, each with the document
it comes from (docs/limits.md). ``gravity_compensated``: the robot adds g(q) to the command
itself, so its torque and torque-rate limits hold for the command tau - g(q). A preset names its
robot's joints; a model whose joints differ is another robot, and an error. Where the maker's
velocity limit depends on the joint's position (the FR3's), :class:`VelocityBounds` holds it.
A preset may also give the joint impedance the arm runs a plan under (``stiffness``, ``damping``):
not a limit, but the controller ``run`` streams with and ``verify`` simulates by default.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Mapping, Sequence

import numpy as np

from ..exceptions import TaskError

#: The per-joint limits a preset may give, in the order the docs list them.
LIMIT_KEYS = ("torque", "velocity", "acceleration", "jerk", "torque_rate")
#: Units of each, for a revolute joint (m for rad on a prismatic one, N for N m).
LIMIT_UNITS = {
    "position": "rad",
    "torque": "N m",
    "velocity": "rad/s",
    "acceleration": "rad/s^2",
    "jerk": "rad/s^3",
    "torque_rate": "N m/s",
}


@dataclass(frozen=True)
class VelocityBounds:
    r"""A joint velocity limit that depends on the joint's position, per joint :math:`j`:

    .. math::

        \dot q_j \le \min(v_j, \max(0, a^+_j + \sqrt{\max(0, k^+_j (r^+_j - q_j))})), \quad
        \dot q_j \ge \max(-v_j, \min(0, a^-_j - \sqrt{\max(0, k^-_j (r^-_j + q_j))}))

    (Franka's form for the FR3: the joint slows down as it nears either end of its range).

    Attributes:
        velocity: The constant maxima :math:`v_j`, shape (nq,).
        upper, lower: :math:`(a_j, k_j, r_j)` per joint, shape (nq, 3) each.
    """

    velocity: np.ndarray
    upper: np.ndarray
    lower: np.ndarray

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The lower and upper velocity bounds at joint positions ``q`` (shape (..., nq) each)."""
        q = np.asarray(q, dtype=float)
        a, k, r = self.upper.T
        upper = np.minimum(self.velocity, np.maximum(0.0, a + np.sqrt(np.maximum(0.0, k * (r - q)))))
        a, k, r = self.lower.T
        lower = np.maximum(-self.velocity, np.minimum(0.0, a - np.sqrt(np.maximum(0.0, k * (r + q)))))
        return lower, upper


@dataclass(frozen=True)
class Preset:
    """One arm's published limits.

    Attributes:
        name: The preset's key, e.g. ``"franka_panda"``.
        robot: The arm's name as its maker gives it.
        example_robot_data, urdf, frame: The model (example-robot-data's, or a URDF shipped beside
            ``presets.toml``: exactly one of the two) and a frame on it, on which ``check --limits``
            computes g(q) (:meth:`load_robot`).
        joints: The model's joint names, in the order of the limits.
        gravity_compensated: The robot adds g(q) itself: torque and torque rate hold for tau - g(q).
        limits: Of :data:`LIMIT_KEYS`, those published, shape (nq,) each (read-only).
        position: Lower and upper joint positions, shape (nq, 2), or None if not published.
        sources: The document each group of values comes from.
        velocity_bounds: The velocity limit as a function of the joint's position, where the maker
            publishes one (:class:`VelocityBounds`), else None.
        stiffness, damping: The joint impedance the arm runs a plan under, :math:`K_j` (N m/rad) and
            :math:`D_j` (N m s/rad), shape (nq,) each, or None where the preset gives none.
    """

    name: str
    robot: str
    example_robot_data: str | None
    frame: str
    joints: tuple[str, ...]
    gravity_compensated: bool
    limits: Mapping[str, np.ndarray]
    position: np.ndarray | None
    sources: Mapping[str, str]
    urdf: str | None = None
    velocity_bounds: VelocityBounds | None = None
    stiffness: np.ndarray | None = None
    damping: np.ndarray | None = None

    def load_robot(self) -> "Robot":
        """The preset's model, with its frame: example-robot-data's, or the URDF shipped beside this module."""
        from ..robot.model import Robot

        if self.urdf is None:
            return Robot.from_example_robot_data(self.example_robot_data, self.frame)
        with resources.as_file(resources.files(__package__).joinpath(self.urdf)) as path:
            return Robot.from_urdf(path, self.frame)

    def check_joints(self, names: Sequence[str], model: str) -> None:
        """A :class:`TaskError` unless ``names`` are this preset's joints, in its order."""
        if tuple(names) != self.joints:
            raise TaskError(
                f"[limits] preset = \"{self.name}\" is for the {self.robot} (joints {', '.join(self.joints)}), but the "
                f"model {model} has joints {', '.join(names)}: use this robot's own preset or give its limits as lists"
            )


def _vector(name: str, key: str, value: object, size: int) -> np.ndarray:
    """A preset's per-joint values, checked (a broken data file is a bug, said plainly)."""
    vec = np.asarray(value, dtype=float)
    if vec.shape != (size,) or not np.all(np.isfinite(vec)):
        raise ValueError(f"presets.toml [{name}] {key}: expected {size} finite numbers, got {value!r}")
    vec.setflags(write=False)
    return vec


def _preset(name: str, table: dict) -> Preset:
    joints = tuple(table["joints"])
    if ("urdf" in table) == ("example_robot_data" in table):
        raise ValueError(f"presets.toml [{name}]: give exactly one of example_robot_data and urdf")
    limits = {key: _vector(name, key, table[key], len(joints)) for key in LIMIT_KEYS if key in table}
    for key, vec in limits.items():
        if not np.all(vec > 0.0):
            raise ValueError(f"presets.toml [{name}] {key}: every limit is > 0, got {vec.tolist()}")
    position = None
    if "position_lower" in table:
        lower = _vector(name, "position_lower", table["position_lower"], len(joints))
        upper = _vector(name, "position_upper", table["position_upper"], len(joints))
        position = np.stack([lower, upper], axis=1)
        position.setflags(write=False)
    bounds = None
    if "velocity_upper_bound" in table:
        if "velocity" not in limits:
            raise ValueError(f"presets.toml [{name}]: velocity bounds need the constant velocity limits beside them")
        upper, lower = (np.asarray(table[f"velocity_{side}_bound"], dtype=float) for side in ("upper", "lower"))
        if upper.shape != (len(joints), 3) or lower.shape != (len(joints), 3) or not np.isfinite([upper, lower]).all():
            raise ValueError(f"presets.toml [{name}] velocity bounds: expected [a, k, r] for each of {len(joints)} joints")
        bounds = VelocityBounds(limits["velocity"], upper, lower)
    if ("stiffness" in table) != ("damping" in table):
        raise ValueError(f"presets.toml [{name}]: give both stiffness and damping, or neither")
    stiffness, damping = (_vector(name, key, table[key], len(joints)) if key in table else None
                          for key in ("stiffness", "damping"))
    if stiffness is not None and not (np.all(stiffness >= 0.0) and np.all(damping >= 0.0)):
        raise ValueError(f"presets.toml [{name}]: stiffness and damping are >= 0")
    return Preset(
        name=name,
        robot=table["robot"],
        example_robot_data=table.get("example_robot_data"),
        frame=table["frame"],
        joints=joints,
        gravity_compensated=bool(table["gravity_compensated"]),
        limits=limits,
        position=position,
        sources=dict(table["sources"]),
        urdf=table.get("urdf"),
        velocity_bounds=bounds,
        stiffness=stiffness,
        damping=damping,
    )


@lru_cache(maxsize=1)
def presets() -> dict[str, Preset]:
    """Every preset of ``presets.toml``, by name (read once)."""
    text = resources.files(__package__).joinpath("presets.toml").read_text(encoding="utf-8")
    return {name: _preset(name, table) for name, table in tomllib.loads(text).items()}


def preset(name: str, where: str = "[limits] preset") -> Preset:
    """The preset ``name``, or a :class:`TaskError` naming ``where`` and the known presets."""
    known = presets()
    if name not in known:
        raise TaskError(f"{where} = \"{name}\" is unknown; known presets: {', '.join(sorted(known))}")
    return known[name]
