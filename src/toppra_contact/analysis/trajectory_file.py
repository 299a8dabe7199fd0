"""Joint trajectories read back from files of the export's layout, whoever wrote them.

The layouts are those of ``plan --export`` (:mod:`~toppra_contact.planning.export`), and so
those other tools write:

- CSV: a header row, a ``t`` column (s) and ``q_<joint>`` columns; optionally
  ``tau_<joint>`` (the torque) and ``tau_cmd_<joint>`` (the command tau - g(q) of a robot that
  adds gravity itself); other columns (qd, qdd, normal_force, ...) are not read;
- JSON or YAML: a ROS 2 ``trajectory_msgs/msg/JointTrajectory``: ``joint_names`` and
  ``points``, each with ``positions``, ``time_from_start`` {``sec``, ``nanosec``} and optionally
  ``effort``; a ``toppra_contact`` object beside it may hold ``effort_command``, one list per
  point.

Every problem is a :class:`~toppra_contact.exceptions.TrajectoryError` naming the file and the
column, line or point.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import TrajectoryError

#: Suffixes read, and the layout each names.
TRAJECTORY_FORMATS = {".csv": "csv", ".json": "ros", ".yaml": "ros", ".yml": "ros"}
NANOSECONDS = 10**9


@dataclass
class Trajectory:
    """A joint trajectory at sample times.

    Attributes:
        t: Times (s), shape (N,).
        q: Joint positions, shape (N, nq), columns in the order of ``joints``.
        tau: Joint torques, shape (N, nq), or None if the file has none.
        tau_cmd: The command tau - g(q) of a robot that adds gravity, or None.
        joints: The joint names, or None where the trajectory has none (arrays).
        source: The file (or ``"arrays"``), for messages.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray | None = None
    tau_cmd: np.ndarray | None = None
    joints: list[str] | None = None
    source: str = "arrays"


def read_trajectory(path: str | Path) -> Trajectory:
    """The trajectory in a ``.csv``, ``.json`` or ``.yaml`` (``.yml``) file."""
    path = Path(path)
    layout = TRAJECTORY_FORMATS.get(path.suffix.lower())
    if layout is None:
        raise TrajectoryError(
            f"{path}: the suffix '{path.suffix}' names no trajectory format; give a .csv, .json, .yaml or .yml file"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read the trajectory file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise TrajectoryError(f"{path}: not a text file (not UTF-8): give a CSV, JSON or YAML trajectory") from None
    return _read_csv(path, text) if layout == "csv" else _read_ros(path, text)


def _read_csv(path: Path, text: str) -> Trajectory:
    rows = [row for row in csv.reader(text.splitlines()) if row]
    if not rows:
        raise TrajectoryError(f"{path}: the file is empty: a header row and one row per time are needed")
    header = [cell.strip() for cell in rows[0]]
    columns = {name: k for k, name in enumerate(header)}
    if "t" not in columns:
        raise TrajectoryError(f"{path}: no column 't' (s) in the header row: the times are needed to know the rate")
    joints = [name[2:] for name in header if name.startswith("q_")]
    if not joints:
        raise TrajectoryError(f"{path}: no q_<joint> columns in the header row: the joint positions are needed")
    data = np.empty((len(rows) - 1, len(header)))
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TrajectoryError(f"{path} line {number}: {len(row)} values under a header of {len(header)} columns")
        for k, cell in enumerate(row):
            try:
                data[number - 2, k] = float(cell)
            except ValueError:
                raise TrajectoryError(f"{path} line {number}, column {header[k]}: {cell!r} is not a number") from None
    picked = {}
    for prefix in ("q", "tau", "tau_cmd"):
        names = [f"{prefix}_{joint}" for joint in joints]
        present = [name for name in names if name in columns]
        if prefix != "q" and not present:
            continue
        if len(present) != len(names):
            missing = sorted(set(names) - set(present))
            raise TrajectoryError(f"{path}: column(s) {', '.join(missing)} missing: give {prefix}_<joint> for every joint or none")
        picked[prefix] = data[:, [columns[name] for name in names]]
    return _checked(path, Trajectory(data[:, columns["t"]], picked["q"], picked.get("tau"), picked.get("tau_cmd"), joints, str(path)), "column")


def _read_ros(path: Path, text: str) -> Trajectory:
    if path.suffix.lower() == ".json":
        load, failure = json.loads, json.JSONDecodeError
    else:
        import yaml  # PyYAML, a dependency: only this format needs it

        # libyaml's parser where PyYAML has it: the pure-Python one takes 13 s for 1500 points
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        load, failure = (lambda text: yaml.load(text, Loader=loader)), yaml.YAMLError
    try:
        message = load(text)
    except failure as exc:
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise TrajectoryError(f"{path}: not valid {path.suffix.lstrip('.').upper()}: {first}") from None
    if not isinstance(message, dict) or not isinstance(message.get("points"), list):
        raise TrajectoryError(f"{path}: no 'points' list: a ROS 2 JointTrajectory (joint_names, points) is needed")
    joints = message.get("joint_names")
    if not isinstance(joints, list) or not joints or not all(isinstance(x, str) for x in joints):
        raise TrajectoryError(f"{path}: no 'joint_names' (a list of strings): the joints are needed")
    points = message["points"]
    if not points:
        raise TrajectoryError(f"{path}: 'points' is empty")
    t = np.array([_seconds(path, k, point) for k, point in enumerate(points)])
    q = _field(path, points, "positions", len(joints), required=True)
    tau = _field(path, points, "effort", len(joints), required=False)
    extra = message.get("toppra_contact") or {}
    tau_cmd = None
    if isinstance(extra, dict) and "effort_command" in extra:
        tau_cmd = _array(path, "toppra_contact.effort_command", extra["effort_command"], (len(points), len(joints)))
    return _checked(path, Trajectory(t, q, tau, tau_cmd, list(joints), str(path)), "point")


def _seconds(path: Path, k: int, point: Any) -> float:
    """A point's time_from_start in s: ROS 2's {sec, nanosec} (or ROS 1's {secs, nsecs})."""
    duration = point.get("time_from_start") if isinstance(point, dict) else None
    if isinstance(duration, dict):
        for sec, nsec in (("sec", "nanosec"), ("secs", "nsecs")):
            if sec in duration and all(isinstance(duration.get(x, 0), int) for x in (sec, nsec)):
                return (int(duration[sec]) * NANOSECONDS + int(duration.get(nsec, 0))) / NANOSECONDS
    raise TrajectoryError(f"{path} point {k}: no time_from_start {{sec, nanosec}} in integers")


def _field(path: Path, points: list, key: str, width: int, required: bool) -> np.ndarray | None:
    """One field of every point as an (N, width) array; None if no point has it (or it is empty) and it may be absent."""
    values = [point.get(key) if isinstance(point, dict) else None for point in points]
    if not required and all(v is None or v == [] for v in values):
        return None
    return _array(path, key, values, (len(points), width))


def _array(path: Path, key: str, values: Any, shape: tuple[int, int]) -> np.ndarray:
    try:
        out = np.array(values, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or out.shape != shape:
        raise TrajectoryError(
            f"{path}: '{key}' is not {shape[1]} numbers (one per joint of joint_names) at each of the {shape[0]} points"
        )
    return out


def _checked(path: Path, trajectory: Trajectory, where: str) -> Trajectory:
    """The trajectory, once every value is finite and there are times to take a rate from."""
    if trajectory.t.size < 2:
        raise TrajectoryError(f"{path}: {trajectory.t.size} row(s): a rate needs two times or more")
    for name, values in (("t", trajectory.t), ("q", trajectory.q), ("tau", trajectory.tau), ("tau_cmd", trajectory.tau_cmd)):
        if values is not None and not np.all(np.isfinite(values)):
            row = int(np.flatnonzero(~np.isfinite(values.reshape(values.shape[0], -1)).any(axis=1))[0])
            raise TrajectoryError(f"{path}: {name} at {where} {row} is not a finite number")
    return trajectory


def uniform_rate(trajectory: Trajectory, tolerance: float = 1e-9) -> float:
    """The rate (Hz) of a trajectory sampled every 1 / rate, or a TrajectoryError naming the first time off it.

    The step is (t_last - t_0) / (N - 1); every t_k must be t_0 + k step within ``tolerance`` s
    (1 ns: a ROS Duration's resolution), and t_0 >= 0.
    """
    t = trajectory.t
    step = (t[-1] - t[0]) / (t.size - 1)
    if not step > 0.0:
        raise TrajectoryError(f"{trajectory.source}: the times do not increase (t from {t[0]:.9g} to {t[-1]:.9g} s)")
    if t[0] < 0.0:
        raise TrajectoryError(f"{trajectory.source}: the first time is {t[0]:.9g} s: times start at 0 or later")
    off = np.abs(t - (t[0] + step * np.arange(t.size)))
    slack = tolerance + 4 * np.finfo(float).eps * np.abs(t)
    bad = np.flatnonzero(off > slack)
    if bad.size:
        # name the first row whose own step differs from the file's usual one (a row missing, one late),
        # else (a drift of many small errors) the first row off the line through the first and last
        steps = np.diff(t)
        usual = float(np.median(steps))
        odd = np.flatnonzero(np.abs(steps - usual) > slack[1:])
        if odd.size:
            k = int(odd[0]) + 1
            where = (f"row {k} (t = {t[k]:.9g} s) comes {steps[k - 1]:.9g} s after the row before it, where the "
                     f"file's step is {usual:.9g} s ({1.0 / usual:.9g} Hz)")
        else:
            k = int(bad[0])
            where = (f"row {k} is at t = {t[k]:.9g} s, {off[k]:.3g} s off t0 + k / rate (rate {1.0 / step:.9g} Hz "
                     "from its first and last times)")
        raise TrajectoryError(
            f"{trajectory.source}: not at a uniform rate: {where}; a controller takes one command every "
            "1 / rate: resample the trajectory"
        )
    return 1.0 / step
