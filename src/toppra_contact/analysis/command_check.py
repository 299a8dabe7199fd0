r"""A joint trajectory checked the way a robot controller checks its command stream, at the file's rate.

A Franka's controller (and any that takes one set-point every 1/rate) sees only the commanded
positions and torques, one row per tick; so does this check, on any trajectory of the export's
layout (:mod:`.trajectory_file`), ours or another planner's:

- **velocity, acceleration, jerk**: backward differences of q at the file's step h,
  :math:`\dot q_k = (q_k - q_{k-1})/h` and so on, from rest before the first row (q held at
  :math:`q_0`) to rest after the last (q held at :math:`q_{N-1}`): the stop after the last row
  is checked too, at the ticks after it;
- **torque and torque rate**: of the command the robot takes: the torque columns, or, where
  the robot adds gravity itself (a preset's ``gravity_compensated``), the ``tau_cmd`` columns
  if the file has them, else :math:`\tau - g(q)` by Pinocchio's RNEA; the rate
  :math:`(c_k - c_{k-1})/h`, with the command before the first row the robot holding itself
  at rest: :math:`g(q_0)`, which is a zero command where the robot adds gravity;
- **velocity bounds that depend on the position** where the preset has them (the FR3's,
  :class:`~toppra_contact.constraints.presets.VelocityBounds`): each step's velocity within the
  tighter of the bounds at its two ends;
- **positions** within the joint limits (a preset's, else the model's);
- **a uniform rate**: every time on :math:`t_0 + k h` within 1 ns (else the file is refused).

A value fails beyond its limit by more than the dense checks' tolerance, a ratio above
:math:`1 + 10^{-6}` (for positions, of the half range from the range's middle). The first
failure in time names the time, joint, quantity, value and limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..constraints.limits import JointLimits, joint_limits
from ..constraints.presets import Preset, VelocityBounds
from ..constraints.presets import preset as preset_named
from ..exceptions import RobotError, TaskError, TrajectoryError
from ..planning.export import joint_units
from ..planning.samples import gravity_torques
from ..robot.model import Robot
from ..task import Task
from .trajectory_file import Trajectory, read_trajectory, trajectory_from_arrays, uniform_rate

#: A ratio value / limit beyond 1 + TOLERANCE fails, as in the dense checks (analysis.checks).
TOLERANCE = 1e-6
#: Ulps of their own computation that a file's values may carry (a plan's time inversion, its IK):
#: a difference of order k at step h turns them into 2^k ROUNDING_ULPS eps |q| / h^k, which a value
#: may exceed its limit by too (the rounding floor: 1.1e-4 rad/s^3 for |q| ~ 1 at 1 kHz, nothing
#: against the Panda's 3750 rad/s^3, but 5.7e-5 of a jerk limit of 2 m/s^3).
ROUNDING_ULPS = 64
#: The quantities checked, in the order a tie at one time is reported.
QUANTITIES = ("position", "velocity", "acceleration", "jerk", "torque", "torque_rate")
#: Rows of rest padded before the first row and after the last: the third difference reaches three back.
REST_ROWS = 3


@dataclass(frozen=True)
class LimitSample:
    """One quantity of one joint at one time, against its limit.

    Attributes:
        t: Time (s), on the file's clock (after its last row for the stop that follows).
        joint: The joint's name.
        quantity: One of :data:`QUANTITIES`.
        value: Its value (rad, rad/s, ..., N m, N m/s; m and N on a prismatic joint).
        limit: The limit it is held to (for a position, the bound on its side).
        ratio: value / limit (positions: the distance from the range's middle over its half range).
        unit: The value's unit.
    """

    t: float
    joint: str
    quantity: str
    value: float
    limit: float
    ratio: float
    unit: str

    def describe(self) -> str:
        """One phrase: time, joint, quantity, value and limit, e.g. ``t = 0.001 s: jerk of panda_joint2 = ...``."""
        name = self.quantity.replace("_", " ")
        return (
            f"t = {self.t:.6g} s: {name} of {self.joint} = {self.value:.6g} {self.unit}, limit "
            f"{self.limit:.6g} {self.unit} ({self.ratio:.4g} of it)"
        )


@dataclass(frozen=True)
class TrajectoryCheck:
    """What :func:`check_trajectory` found.

    Attributes:
        source: The file checked (or ``"arrays"``).
        rate: The file's rate (Hz).
        rows: Its rows.
        joints: The joints, in the model's order.
        gravity_compensated: The torque checked is the command tau - g(q).
        peaks: Per quantity checked, its largest ratio (a :class:`LimitSample`).
        unchecked: Per quantity not checked, why (no limit for it, no torque in the file).
        first_violation: The first sample in time beyond its limit, or None.
    """

    source: str
    rate: float
    rows: int
    joints: tuple[str, ...]
    gravity_compensated: bool
    peaks: dict[str, LimitSample] = field(default_factory=dict)
    unchecked: dict[str, str] = field(default_factory=dict)
    first_violation: LimitSample | None = None

    @property
    def passed(self) -> bool:
        return self.first_violation is None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values (``check --json``)."""
        def sample(x: LimitSample | None) -> dict | None:
            return None if x is None else {key: getattr(x, key) for key in ("t", "joint", "quantity", "value", "limit", "ratio", "unit")}

        return {
            "source": self.source,
            "rate": self.rate,
            "rows": self.rows,
            "joints": list(self.joints),
            "gravity_compensated": self.gravity_compensated,
            "tolerance": TOLERANCE,
            "passed": self.passed,
            "first_violation": sample(self.first_violation),
            "peaks": {key: sample(value) for key, value in self.peaks.items()},
            "unchecked": dict(self.unchecked),
        }


def _limits(limits: str | Preset | Task | JointLimits, robot: Robot | None) -> tuple[JointLimits, Robot | None]:
    """The limits resolved against their robot: a preset's model, a task's robot, or the one given."""
    if robot is not None and not isinstance(robot, Robot):
        raise RobotError(f"robot must be a toppra_contact Robot (Robot.from_urdf, a task's load_robot()) or None, "
                         f"got {type(robot).__name__}")
    if isinstance(limits, (str, Preset)):
        preset = preset_named(limits, "--limits") if isinstance(limits, str) else limits
        if robot is None:
            robot = preset.load_robot()
        return joint_limits(robot, **preset.limits, preset=preset), robot
    if isinstance(limits, Task):
        robot = limits.load_robot() if robot is None else robot
        resolved = joint_limits(
            robot, limits.torque_limit, limits.velocity_limit, limits.acceleration_limit, limits.jerk_limit,
            limits.torque_rate_limit, limits.preset,
        )
        return resolved, robot
    if isinstance(limits, JointLimits):
        if robot is not None and limits.nq != robot.nq:
            raise TaskError(f"the JointLimits are for {limits.nq} joints, the robot {robot.name} has {robot.nq}: give "
                            "one limit per joint of the robot")
        return limits, robot
    raise TaskError(f"limits must be a preset's name (e.g. \"franka_panda\"), a Preset, a Task or JointLimits, got "
                    f"{type(limits).__name__}")


def _trajectory(trajectory: str | Path | Trajectory | Mapping[str, Any], columns: list[str] | None) -> Trajectory:
    """The trajectory to check: a file read, or arrays (a Trajectory's too) held to what a file is held to."""
    if isinstance(trajectory, (str, Path)):
        return read_trajectory(trajectory)
    if isinstance(trajectory, Trajectory):
        arrays = {"t": trajectory.t, "q": trajectory.q, "tau": trajectory.tau, "tau_cmd": trajectory.tau_cmd,
                  "joint_names": trajectory.joints}
        checked = trajectory_from_arrays(arrays, trajectory.source, columns)
        return replace(checked, layout=trajectory.layout, lines=trajectory.lines)  # one read from a file names its lines
    if isinstance(trajectory, Mapping):
        return trajectory_from_arrays(trajectory, "arrays", columns)
    raise TrajectoryError(
        f"the trajectory must be a file (.csv, .json, .yaml), a Trajectory or a mapping of arrays "
        f"{{'q', 't' or 'rate', ...}}, got {type(trajectory).__name__}"
    )


def _ordered(trajectory: Trajectory, names: list[str] | None, nq: int) -> Trajectory:
    """The trajectory's columns in the model's joint order, or a TrajectoryError if its joints are others."""
    width = trajectory.q.shape[1]
    if trajectory.joints is None or names is None:
        if width != nq:
            raise TrajectoryError(f"{trajectory.source}: {width} joints, the limits are for {nq}: give one column per joint")
        return trajectory
    if sorted(trajectory.joints) != sorted(names) or len(set(trajectory.joints)) != len(trajectory.joints):
        raise TrajectoryError(
            f"{trajectory.source}: its joints {', '.join(trajectory.joints)} are not the robot's "
            f"{', '.join(names)}: check it against the limits of the robot it is for"
        )
    order = [trajectory.joints.index(name) for name in names]

    def pick(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else x[:, order]

    return replace(trajectory, q=pick(trajectory.q), tau=pick(trajectory.tau), tau_cmd=pick(trajectory.tau_cmd),
                   joints=list(names))  # its source, layout and lines kept: the messages name its rows


def _differences(q: np.ndarray, h: float) -> dict[str, np.ndarray]:
    """Velocity, acceleration and jerk by backward differences of q, at rest before and after: rows k = 0 ... N + 2."""
    padded = np.concatenate([np.repeat(q[:1], REST_ROWS, axis=0), q, np.repeat(q[-1:], REST_ROWS, axis=0)])
    out, values = {}, padded
    for quantity in ("velocity", "acceleration", "jerk"):
        values = np.diff(values, axis=0) / h
        out[quantity] = values[REST_ROWS - 1 - len(out) :]  # from row 0 on: (N + 3) rows each
    return out


def _rounding_floor(values: np.ndarray, h: float, order: int) -> np.ndarray:
    """Per joint, what rounding alone gives a difference of ``order`` at step ``h`` (:data:`ROUNDING_ULPS`)."""
    scale = np.maximum(np.abs(values).max(axis=0), 1.0)
    return 2.0**order * ROUNDING_ULPS * np.finfo(float).eps * scale / h**order


def check_trajectory(
    trajectory: str | Path | Trajectory | Mapping[str, Any],
    limits: str | Preset | Task | JointLimits,
    robot: Robot | None = None,
) -> TrajectoryCheck:
    """Check a trajectory as a controller checks its command stream at the trajectory's rate.

    Args:
        trajectory: A file (``.csv``, ``.json``, ``.yaml``/``.yml`` of the export's layout), a
            :class:`~.trajectory_file.Trajectory`, or arrays {``t`` (s, (N,)) or ``rate`` (Hz) or both,
            agreeing, ``q`` (N, nq), optionally ``tau``, ``tau_cmd`` (N, nq), ``joint_names`` (nq
            strings)}; arrays and a Trajectory are held to what a file is
            (:func:`~.trajectory_file.trajectory_from_arrays`).
        limits: A preset's name (``"franka_panda"``) or :class:`~toppra_contact.constraints.presets.Preset`,
            a :class:`~toppra_contact.task.Task` (its ``[limits]``), or :class:`JointLimits` (one per
            joint of ``robot``, where given).
        robot: The model for g(q) and the joint names; default: the preset's model or the task's robot.
            With bare ``JointLimits`` and no robot, g(q) is taken as zero.

    Returns:
        A :class:`TrajectoryCheck`: ``passed``, ``first_violation`` (time, joint, quantity, value,
        limit), each quantity's peak. A trajectory that cannot be checked (unreadable, no q, fewer
        than two rows, a value that is not a finite number, shapes that disagree, unknown keys, a
        non-uniform rate, other joints than the robot's) is a :class:`TrajectoryError`; ``limits``
        of another kind, or JointLimits for another number of joints than the robot's, a
        :class:`~toppra_contact.exceptions.TaskError`.
    """
    resolved, robot = _limits(limits, robot)
    names = None if robot is None else list(robot.model.names)[1:]
    data = _ordered(_trajectory(trajectory, names), names, resolved.nq)
    rate = uniform_rate(data)
    h = 1.0 / rate
    joints = names if names is not None else data.joints or [f"joint {k + 1}" for k in range(data.q.shape[1])]
    position_units = joint_units(robot)[1] if robot is not None else ["rad"] * len(joints)
    effort_units = joint_units(robot)[2] if robot is not None else ["N m"] * len(joints)
    n = data.t.size
    times = data.t[0] + np.arange(n + REST_ROWS) / rate  # rows 0 ... N - 1, then the stop after the last

    def gravity(q: np.ndarray) -> np.ndarray:
        return np.zeros_like(q) if robot is None else gravity_torques(robot, q)

    # (quantity, values (M, nq), limits: (nq,) symmetric or (nq, 2) a box, units per joint, rounding floor (nq,))
    checks: list[tuple[str, np.ndarray, np.ndarray, list[str], np.ndarray]] = []
    no_floor = np.zeros(len(joints))
    unchecked: dict[str, str] = {}
    if resolved.position is not None and np.isfinite(resolved.position).any():
        checks.append(("position", data.q, resolved.position, position_units, no_floor))
    else:
        unchecked["position"] = "no joint position limits"
    differences = _differences(data.q, h)
    for order, quantity in enumerate(("velocity", "acceleration", "jerk"), start=1):
        limit = getattr(resolved, quantity)
        units = [f"{u}/s" if order == 1 else f"{u}/s^{order}" for u in position_units]
        if limit is None:
            unchecked[quantity] = f"no {quantity} limit"
        elif quantity == "velocity" and resolved.velocity_bounds is not None:
            checks.append((quantity, differences[quantity], _velocity_box(resolved.velocity_bounds, data.q), units,
                           _rounding_floor(data.q, h, order)))
        else:
            checks.append((quantity, differences[quantity], limit, units, _rounding_floor(data.q, h, order)))
    command = None
    if data.tau_cmd is not None and resolved.gravity_compensated:
        command = data.tau_cmd
    elif data.tau is not None:
        command = data.tau - gravity(data.q) if resolved.gravity_compensated else data.tau
    if command is None:
        why = "no torque columns in the file" if data.tau is None else "the robot does not add gravity: tau_cmd is not its command"
        unchecked.update(torque=why, torque_rate=why)
    else:
        checks.append(("torque", command, resolved.torque, effort_units, no_floor))
        if resolved.torque_rate is None:
            unchecked["torque_rate"] = "no torque_rate limit"
        else:
            before = np.zeros_like(command[:1]) if resolved.gravity_compensated else gravity(data.q[:1])
            rate_of_change = np.diff(np.concatenate([before, command]), axis=0) / h
            checks.append(("torque_rate", rate_of_change, resolved.torque_rate, [f"{u}/s" for u in effort_units],
                           _rounding_floor(np.concatenate([before, command]), h, 1)))

    peaks, first = _peaks_and_first(checks, times, joints)
    return TrajectoryCheck(data.source, rate, n, tuple(joints), resolved.gravity_compensated, peaks, unchecked, first)


def _velocity_box(bounds: VelocityBounds, q: np.ndarray) -> np.ndarray:
    """Per velocity row of :func:`_differences`, its [lower, upper] bound (N + 3, nq, 2): the tighter of
    the bounds at the step's two ends, at rest before the first row and after the last."""
    padded = np.concatenate([q[:1], q, np.repeat(q[-1:], REST_ROWS, axis=0)])  # each step's start, then its end
    lower, upper = bounds.at(padded)
    return np.stack([np.maximum(lower[:-1], lower[1:]), np.minimum(upper[:-1], upper[1:])], axis=-1)


def _ratios(values: np.ndarray, limit: np.ndarray, floor: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: value / limit, the ratio allowed (1 + TOLERANCE, and the rounding floor), the limit on its side.

    ``limit`` is (nq,) symmetric, (nq, 2) a position box (the ratio: the distance from its middle over
    its half range), or (M, nq, 2) a bound per row about 0 (velocity bounds: the value over the bound on
    its side; moving where that bound is 0 is an infinite ratio).
    """
    if limit.ndim == 3:
        bound = np.where(values >= 0.0, limit[..., 1], limit[..., 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(values == 0.0, 0.0, values / bound)
        ratio = np.where(ratio < 0.0, np.inf, ratio)
        allowed = 1.0 + TOLERANCE + floor / np.maximum(np.abs(bound), np.finfo(float).tiny)
    elif limit.ndim == 2:
        outside = (values < limit[:, 0]) | (values > limit[:, 1])
        with np.errstate(invalid="ignore"):  # -inf + inf: the middle of a joint with no position limits
            middle, half = limit.mean(axis=1), 0.5 * (limit[:, 1] - limit[:, 0])
            # a range with no finite half (one bound, or none) has no share of it: 0 within, infinite beyond
            ratio = np.where(np.isfinite(half), np.abs(values - middle) / half, np.where(outside, np.inf, 0.0))
        bound = np.where(values >= middle, limit[:, 1], limit[:, 0])
        allowed = np.full_like(ratio, 1.0 + TOLERANCE)
    else:
        ratio = np.abs(values) / limit
        bound = np.broadcast_to(limit, values.shape)
        allowed = np.broadcast_to(1.0 + TOLERANCE + floor / limit, values.shape)
    return np.where(np.isnan(ratio), np.inf, ratio), allowed, bound


def _peaks_and_first(checks: list, times: np.ndarray, joints: list[str]) -> tuple[dict[str, LimitSample], LimitSample | None]:
    """Each quantity's largest ratio, and the first sample in time beyond its limit (ties: QUANTITIES' order, then joint)."""
    peaks, first, first_key = {}, None, None
    for quantity, values, limit, units, floor in checks:
        ratio, allowed, bound = _ratios(values, limit, floor)

        def sample(k: int, j: int) -> LimitSample:
            return LimitSample(float(times[k]), joints[j], quantity, float(values[k, j]), float(bound[k, j]),
                               float(ratio[k, j]), units[j])

        peaks[quantity] = sample(*np.unravel_index(int(np.argmax(ratio)), ratio.shape))
        beyond = np.argwhere(~(ratio <= allowed))  # a NaN fails (it compares false both ways)
        if beyond.size:
            k, j = beyond[0]  # row-major: the first row, and its first joint
            key = (times[k], QUANTITIES.index(quantity), j)
            if first_key is None or key < first_key:
                first_key, first = key, sample(k, j)
    return peaks, first
