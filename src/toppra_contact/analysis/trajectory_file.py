"""Joint trajectories read back from files of the export's layout, whoever wrote them.

The layouts are those of ``plan --export`` (:mod:`~toppra_contact.planning.export`), and so
those other tools write:

- CSV: a header row, a ``t`` column (s) and ``q_<joint>`` columns; optionally
  ``tau_<joint>`` (the torque) and ``tau_cmd_<joint>`` (the command tau - g(q) of a robot that
  adds gravity itself); other columns (qd, qdd, normal_force, ...) are not checked against limits;
- JSON or YAML: a ROS 2 ``trajectory_msgs/msg/JointTrajectory``: ``joint_names`` and
  ``points``, each with ``positions``, ``time_from_start`` {``sec``, ``nanosec``} and optionally
  ``effort``; a ``toppra_contact`` object beside it may hold ``effort_command``, one list per
  point.

Every value of the file, read or not, must be a finite number: the file is meant for a robot
(``run`` streams a CSV's ``qd`` columns too, a ROS controller takes a point's ``velocities``), and
a nan or inf anywhere is no command to send. Every problem is a
:class:`~toppra_contact.exceptions.TrajectoryError` naming the file and the column and line (CSV,
lines counted from 1, the header's included) or the point (``points[k]``, from 0) and field; a row named
by the checks of the whole trajectory (its rate) is named so too (:meth:`Trajectory.row`: ``row 3 (line 5 of
the file)``, ``point 3 (points[3], from 0)``).

A trajectory given as arrays (``check_trajectory``'s mapping, or a :class:`Trajectory` made in Python)
is held to the same by :func:`trajectory_from_arrays`: every value finite, two rows or more, the
shapes agreeing, the messages naming the key and, for a value, its row and column.
"""

from __future__ import annotations

import csv
import json
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..exceptions import TrajectoryError

#: The keys of a trajectory given as arrays (``check_trajectory``, docs/limits.md): ``q`` and ``t`` or ``rate``
#: (or both, agreeing), the others optional.
ARRAY_KEYS = ("t", "rate", "q", "tau", "tau_cmd", "joint_names")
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
        layout: ``"csv"``, ``"ros"`` (a JSON or YAML JointTrajectory) or ``"arrays"``: how :meth:`row` names a row.
        lines: For a CSV, the file's line of each row (counted from 1, the header line 1; blank lines skipped).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray | None = None
    tau_cmd: np.ndarray | None = None
    joints: list[str] | None = None
    source: str = "arrays"
    layout: str = "arrays"
    lines: Sequence[int] | None = None

    def row(self, k: int) -> str:
        """Row k (from 0) as the user finds it: a CSV's line in an editor, a message's ``points[k]``."""
        if self.layout == "csv" and self.lines is not None:
            return f"row {k} (line {int(self.lines[k])} of the file)"
        if self.layout == "ros":
            return f"point {k} (points[{k}], from 0)"
        return f"row {k}"

    @property
    def rows_named(self) -> str:
        """What one row is called in this layout's messages: a ROS message's rows are its points."""
        return "point(s)" if self.layout == "ros" else "row(s)"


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
    reader = csv.reader(text.splitlines())
    rows, lines = [], []  # the non-empty rows and the file's line of each (blank lines are skipped)
    for row in reader:
        if row:
            rows.append(row)
            lines.append(reader.line_num)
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
    for index, (number, row) in enumerate(zip(lines[1:], rows[1:])):
        if len(row) != len(header):
            raise TrajectoryError(f"{path} line {number}: {len(row)} values under a header of {len(header)} columns")
        for k, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise TrajectoryError(f"{path} line {number}, column {header[k]}: {cell!r} is not a number") from None
            if not math.isfinite(value):
                raise TrajectoryError(
                    f"{path} line {number}, column {header[k]}: {cell.strip()!r} is not a finite number: every value "
                    "of a trajectory for a robot must be one; re-export the plan or fix that row"
                )
            data[index, k] = value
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
    return _checked(path, Trajectory(data[:, columns["t"]], picked["q"], picked.get("tau"), picked.get("tau_cmd"), joints,
                                     str(path), "csv", lines[1:]))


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
    _finite_values(path, message, joints)
    t = np.array([_seconds(path, k, point) for k, point in enumerate(points)])
    q = _field(path, points, "positions", len(joints), required=True)
    tau = _field(path, points, "effort", len(joints), required=False)
    extra = message.get("toppra_contact") or {}
    tau_cmd = None
    if isinstance(extra, dict) and "effort_command" in extra:
        tau_cmd = _array(path, "toppra_contact.effort_command", extra["effort_command"], (len(points), len(joints)))
    return _checked(path, Trajectory(t, q, tau, tau_cmd, list(joints), str(path), "ros"))


def _seconds(path: Path, k: int, point: Any) -> float:
    """A point's time_from_start in s: ROS 2's {sec, nanosec} (or ROS 1's {secs, nsecs})."""
    duration = point.get("time_from_start") if isinstance(point, dict) else None
    if isinstance(duration, dict):
        for sec, nsec in (("sec", "nanosec"), ("secs", "nsecs")):
            if sec in duration and all(isinstance(duration.get(x, 0), int) for x in (sec, nsec)):
                return (int(duration[sec]) * NANOSECONDS + int(duration.get(nsec, 0))) / NANOSECONDS
    raise TrajectoryError(f"{path} point {k} (points[{k}], from 0): no time_from_start {{sec, nanosec}} in integers")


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


#: A point's fields (and the export's per-point field) that hold one value per joint, in joint_names' order.
JOINT_FIELDS = ("positions", "velocities", "accelerations", "effort", "toppra_contact.effort_command")


def _finite_values(path: Path, message: dict, joints: list[str]) -> None:
    """Nothing, once every number in the message is finite; else a TrajectoryError naming the first that is not.

    Its place is named by point: ``point k, positions[j] (joint)`` for ``points[k]``'s fields, ``point k,
    toppra_contact.normal_force`` for the export's lists of one entry per point, else the keys' path.
    """
    stack: list[tuple[tuple, Any]] = [((), message)]
    while stack:
        keys, value = stack.pop()
        if isinstance(value, (dict, list)):
            try:  # numbers only (the most of a message) at C speed: their exact sum is finite if they all are
                if math.isfinite(math.fsum(value.values() if isinstance(value, dict) else value)):
                    continue
            except (TypeError, OverflowError):  # not all numbers, or finite ones whose sum overflows: one by one
                pass
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend(((*keys, key), item) for key, item in reversed(list(items)))
        elif isinstance(value, float) and not math.isfinite(value):
            raise TrajectoryError(
                f"{path} {_place(keys, joints)}: {value!r} is not a finite number: every value of a trajectory for a "
                "robot must be one; re-export the plan or fix that value"
            )


def _place(keys: tuple, joints: list[str]) -> str:
    """Where a value of a ROS message is: its point and field (``point 3, positions[1] (y)``), or its keys' path."""
    if len(keys) >= 2 and keys[0] == "points" and isinstance(keys[1], int):
        point, rest = keys[1], keys[2:]
    elif len(keys) >= 3 and keys[0] == "toppra_contact" and isinstance(keys[2], int):
        point, rest = keys[2], (f"toppra_contact.{keys[1]}", *keys[3:])
    else:
        return f"at {_dotted(keys)}"
    field = _dotted(rest)
    if len(rest) == 2 and rest[0] in JOINT_FIELDS and isinstance(rest[1], int) and rest[1] < len(joints):
        field += f" ({joints[rest[1]]})"
    return f"point {point}, {field}" if field else f"point {point}"


def _dotted(keys: tuple) -> str:
    """Keys and list indices as a path: ``tool_pose.position.x``, ``positions[1]``."""
    return "".join(f"[{k}]" if isinstance(k, int) else (f".{k}" if n else str(k)) for n, k in enumerate(keys))


def _checked(path: Path, trajectory: Trajectory) -> Trajectory:
    """The trajectory, once there are times to take a rate from (its values were found finite as they were read)."""
    if trajectory.t.size < 2:
        raise TrajectoryError(f"{path}: {trajectory.t.size} {trajectory.rows_named}: a rate needs two times or more")
    return trajectory


def trajectory_from_arrays(
    arrays: Mapping[str, Any], source: str = "arrays", columns: Sequence[str] | None = None,
) -> Trajectory:
    """A trajectory from arrays, held to what a file is held to; a TrajectoryError naming the key (and row, column) else.

    ``arrays``: ``q`` (N, nq), ``t`` (N,) s or ``rate`` (Hz) or both (agreeing within 1 ns over the rows),
    optionally ``tau`` and ``tau_cmd`` (N, nq) and ``joint_names`` (nq strings, q's columns); no other
    keys. Every value must be a finite number, and N at least 2. ``columns`` names q's columns in the
    messages where there are no ``joint_names`` (the robot's joints).
    """
    unknown = [key for key in arrays if key not in ARRAY_KEYS]
    if unknown:
        raise TrajectoryError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}: a trajectory as arrays takes "
                              "'q' and 't' or 'rate', optionally 'tau', 'tau_cmd', 'joint_names'")
    if "q" not in arrays:
        raise TrajectoryError(f"{source}: no 'q': give the joint positions, one row per time, shape (N, nq)")
    q = _numbers(source, "q", arrays["q"])
    if q.ndim != 2 or q.shape[1] == 0:
        raise TrajectoryError(f"{source}: q has shape {q.shape}: give one row of joint positions per time, (N, nq)")
    if q.shape[0] < 2:
        raise TrajectoryError(f"{source}: q has {q.shape[0]} row(s), fewer than two: a rate needs two times or more")
    joints = _joint_names(source, arrays.get("joint_names"), q.shape[1])
    t = _times(source, arrays, q.shape[0])
    tau, tau_cmd = (None if arrays.get(key) is None else _numbers(source, key, arrays[key]) for key in ("tau", "tau_cmd"))
    for key, values in (("tau", tau), ("tau_cmd", tau_cmd)):
        if values is not None and values.shape != q.shape:
            raise TrajectoryError(f"{source}: {key} has shape {values.shape}, q {q.shape}: give one torque per joint "
                                  "and row of q")
    names = joints if joints is not None else (list(columns) if columns is not None and len(columns) == q.shape[1] else None)
    for key, values in (("t", t), ("q", q), ("tau", tau), ("tau_cmd", tau_cmd)):
        if values is not None:
            _finite(source, key, values, names)
    trajectory = Trajectory(t, q, tau, tau_cmd, joints, source)
    if "t" in arrays and "rate" in arrays:
        _same_rate(trajectory, float(arrays["rate"]))
    return trajectory


def _numbers(source: str, key: str, value: Any) -> np.ndarray:
    """``value`` as a float array if it holds numbers only (no strings, bools or None), else a TrajectoryError."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged rows
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise TrajectoryError(f"{source}: {key} is not an array of numbers (got {type(value).__name__}"
                              f"{'' if raw is None else f' of {raw.dtype}'}): give one row per time")
    return raw.astype(float)


def _joint_names(source: str, value: Any, width: int) -> list[str] | None:
    """``joint_names`` as a list of ``width`` distinct strings (q's columns), None if not given."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple, np.ndarray)) or not all(isinstance(x, str) for x in value):
        raise TrajectoryError(f"{source}: joint_names must be a list of strings, one per column of q ({width}), "
                              f"got {value!r}")
    if len(value) != width:
        raise TrajectoryError(f"{source}: joint_names has {len(value)} names for the {width} columns of q: give one "
                              "per column")
    twice = sorted({x for x in value if list(value).count(x) > 1})
    if twice:
        raise TrajectoryError(f"{source}: joint_names names {', '.join(twice)} more than once")
    return list(value)


def _times(source: str, arrays: Mapping[str, Any], rows: int) -> np.ndarray:
    """The times: ``t`` (one a row), else k / ``rate``; a ``rate`` given beside ``t`` is checked all the same."""
    if "t" not in arrays and "rate" not in arrays:
        raise TrajectoryError(f"{source}: neither 't' (s, one per row) nor 'rate' (Hz): give one, the check needs "
                              "the times")
    if "rate" in arrays:
        rate = arrays["rate"]
        if (not isinstance(rate, numbers.Real) or isinstance(rate, bool) or not math.isfinite(rate)
                or not rate > 0.0):
            raise TrajectoryError(f"{source}: rate must be a positive finite number (Hz), got {rate!r}")
        if "t" not in arrays:
            return np.arange(rows) / float(rate)
    t = _numbers(source, "t", arrays["t"])
    if t.shape != (rows,):
        raise TrajectoryError(f"{source}: t has shape {t.shape}, q has {rows} rows: give one time per row, (N,)")
    return t


def _finite(source: str, key: str, values: np.ndarray, names: list[str] | None) -> None:
    """Nothing if every value is finite; else a TrajectoryError naming the first that is not, by row (and column)."""
    bad = np.argwhere(~np.isfinite(values))
    if not bad.size:
        return
    index = tuple(int(k) for k in bad[0])
    if values.ndim == 1:
        where = f"{key}[{index[0]}] (row {index[0]})"
    else:
        joint = f"joint {names[index[1]]}" if names is not None else f"column {index[1]}"
        where = f"{key}[{index[0]}, {index[1]}] (row {index[0]}, {joint})"
    raise TrajectoryError(f"{source}: {where} is {float(values[index])!r}, not a finite number: every value of a trajectory "
                          "for a robot must be one; fix that row")


def _same_rate(trajectory: Trajectory, rate: float) -> None:
    """Nothing if ``t`` runs at ``rate`` (1 ns over its rows); a TrajectoryError saying both rates else."""
    t = trajectory.t
    span = (t.size - 1) / rate
    if not abs((t[-1] - t[0]) - span) <= 1e-9 + 4 * np.finfo(float).eps * abs(t[-1]):
        found = (t.size - 1) / (t[-1] - t[0]) if t[-1] != t[0] else float("nan")
        raise TrajectoryError(f"{trajectory.source}: rate = {rate:.9g} Hz, but t runs at {found:.9g} Hz: give one of "
                              "them, or both agreeing")


def uniform_rate(trajectory: Trajectory, tolerance: float = 1e-9) -> float:
    """The rate (Hz) of a trajectory sampled every 1 / rate, or a TrajectoryError naming the first time off it.

    The step is (t_last - t_0) / (N - 1); every t_k must be t_0 + k step within ``tolerance`` s
    (1 ns: a ROS Duration's resolution), and t_0 >= 0.
    """
    t = trajectory.t
    if t.size < 2:
        raise TrajectoryError(f"{trajectory.source}: {t.size} {trajectory.rows_named}, fewer than two: a rate needs two "
                              "times or more")
    odd = np.flatnonzero(~np.isfinite(t))
    if odd.size:  # a NaN compares false both ways, and passed the test against the slack below
        raise TrajectoryError(f"{trajectory.source}: {trajectory.row(int(odd[0]))} has t = {float(t[odd[0]])!r}, "
                              "not a finite time")
    step = (t[-1] - t[0]) / (t.size - 1)
    if not step > 0.0:
        raise TrajectoryError(f"{trajectory.source}: the times do not increase (t from {t[0]:.9g} to {t[-1]:.9g} s)")
    if not t[0] >= 0.0:
        raise TrajectoryError(f"{trajectory.source}: the first time is {t[0]:.9g} s: times start at 0 or later")
    off = np.abs(t - (t[0] + step * np.arange(t.size)))
    slack = tolerance + 4 * np.finfo(float).eps * np.abs(t)
    bad = np.flatnonzero(~(off <= slack))
    if bad.size:
        # name the first row whose own step differs from the file's usual one (a row missing, one late),
        # else (a drift of many small errors) the first row off the line through the first and last
        steps = np.diff(t)
        usual = float(np.median(steps))
        odd = np.flatnonzero(np.abs(steps - usual) > slack[1:])
        if odd.size:
            k = int(odd[0]) + 1
            where = (f"{trajectory.row(k)} at t = {t[k]:.9g} s comes {steps[k - 1]:.9g} s after the one before it, "
                     f"where the file's step is {usual:.9g} s ({1.0 / usual:.9g} Hz)")
        else:
            k = int(bad[0])
            where = (f"{trajectory.row(k)} is at t = {t[k]:.9g} s, {off[k]:.3g} s off t0 + k / rate with k = {k} "
                     f"(rate {1.0 / step:.9g} Hz from its first and last times)")
        raise TrajectoryError(
            f"{trajectory.source}: not at a uniform rate: {where}; a controller takes one command every "
            "1 / rate: resample the trajectory"
        )
    return 1.0 / step
