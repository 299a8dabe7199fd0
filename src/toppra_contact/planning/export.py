r"""A plan's files: the ``--out`` rows, and the motion at a controller's rate (``--export``).

Both are evaluated exactly from the path and s(t) (:mod:`.samples`), never
interpolated. The ``--out`` rows (:func:`write_samples`) sample every grid
interval at its two ends and ``inner`` points inside, so that each interior
gridpoint has two rows at the same t, its left-hand limit first: s'' is
constant on each interval (4.17) and jumps at gridpoints, and so do q'', the
torque (4.11) and, at breakpoints and force-table knots, the normal force;
piecewise-linear interpolation of the rows keeps those jumps. The export
(:func:`export_plan`) samples t = k / rate from 0 to t_f, and t_f itself, for
a joint trajectory controller: a CSV table, or a ROS 2
``trajectory_msgs/msg/JointTrajectory`` as JSON or YAML.

The format is the file's suffix; any other suffix is an :class:`ExportError`,
never a file written under another name. Units are SI: t in s, s in m (arc
length), q in rad (m for a prismatic joint), torques in N m (N), forces in N.
"""

from __future__ import annotations

import csv
import json
import math
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ExportError
from ..files import atomic_open, write_text

if TYPE_CHECKING:  # the plan's module delegates here: no import at run time
    from ..robot.model import Robot
    from .trajectory import ContourPlan

#: ``--out`` formats and ``--export`` formats, by suffix.
SAMPLE_FORMATS = (".npz", ".csv")
EXPORT_FORMATS = (".csv", ".json", ".yaml", ".yml")
DEFAULT_RATE = 1000.0  # Hz
#: Highest export rate (Hz): arm controllers take set-points at 125 Hz to 8 kHz (UR's RTDE at 500 Hz,
#: Franka's FCI at 1 kHz, EtherCAT drives at up to 8 kHz); 100 kHz is beyond any of them, 10 us apart.
MAX_RATE = 1e5
#: Most rows an export writes: each is an exact evaluation of the path (inverse kinematics, RNEA), and
#: a million rows is already 17 min of motion at 1 kHz, or a file of some hundreds of MB.
MAX_ROWS = 1_000_000
NANOSECONDS = 10**9
#: Joint quantities (arrays of shape (n, nq)) and their column prefixes in the CSV files.
JOINT_ARRAYS = ("q", "qd", "qdd", "tau")


def joint_units(robot: Robot) -> tuple[list[str], list[str], list[str]]:
    """Joint names, position units and effort units (m and N for prismatic, rad and N m for revolute)."""
    model = robot.model
    names, position, effort = [], [], []
    for j in range(1, model.njoints):
        prismatic = model.joints[j].shortname().startswith("JointModelP")
        for k in range(model.joints[j].nv):
            names.append(model.names[j] if model.joints[j].nv == 1 else f"{model.names[j]}[{k}]")
            position.append("m" if prismatic else "rad")
            effort.append("N" if prismatic else "N m")
    return names, position, effort


def sample_units(robot: Robot) -> dict[str, str]:
    """The unit of every ``--out`` array; a joint array's is one unit, or one per joint where they differ."""
    _, position, effort = joint_units(robot)

    def per_joint(units: list[str]) -> str:
        return units[0] if len(set(units)) == 1 else ", ".join(units)

    return {
        "t": "s",
        "s": "m",
        "sd": "m/s",
        "sdd": "m/s^2",
        "q": per_joint(position),
        "qd": per_joint([f"{u}/s" for u in position]),
        "qdd": per_joint([f"{u}/s^2" for u in position]),
        "tau": per_joint(effort),
        "normal_force": "N",
        "in_contact": "1 in contact, 0 free",
    }


def output_format(path: Path, formats: tuple[str, ...], option: str) -> str:
    """The format ``path``'s suffix names among ``formats``, or an :class:`ExportError` naming ``option``."""
    suffix = path.suffix.lower()
    if suffix not in formats:
        named = f"the suffix '{path.suffix}' names no format it writes" if path.suffix else "no suffix names its format"
        raise ExportError(f"{option} {path}: {named}; end the file name in {', '.join(formats[:-1])} or {formats[-1]}")
    return suffix


def _columns(samples: dict[str, np.ndarray], names: list[str], scalars_before: tuple[str, ...]) -> tuple[list[str], np.ndarray]:
    """CSV header and table: ``scalars_before``, then q_, qd_, qdd_, tau_ per joint, normal_force, in_contact."""
    header = list(scalars_before)
    blocks = [samples[key][:, None] for key in scalars_before]
    for key in JOINT_ARRAYS:
        header += [f"{key}_{name}" for name in names]
        blocks.append(samples[key])
    header += ["normal_force", "in_contact"]
    blocks += [samples["normal_force"][:, None], samples["in_contact"][:, None].astype(float)]
    return header, np.hstack(blocks)


def _write_csv(path: Path, header: list[str], table: np.ndarray) -> None:
    """One header row, then the rows; floats as Python's repr (shortest exact), in_contact as 0 or 1."""
    with atomic_open(path, "w", newline="", encoding="utf-8") as stream:  # whole or not at all
        writer = csv.writer(stream)
        writer.writerow(header)
        for row in table.tolist():
            writer.writerow(row[:-1] + [int(row[-1])])


#: Points evenly in time inside each grid interval of the ``--out`` rows. A controller or a simulator
#: that interpolates the rows linearly makes an error of O(h^2) in the torques between them, and
#: feed-forward integrates it: the Panda's guarded touch-down (touchdown = {speed = 0.005, distance =
#: 0.002}) replayed in MuJoCo (scripts/replay_mujoco.py) was off by 1.4e-4 m on the approach and 43 N
#: after touch-down from 3 points, by 2.2e-5 m and 0.27 N from 9.
OUT_INNER = 9


def write_samples(plan: ContourPlan, path: str | Path, inner: int = OUT_INNER) -> dict[str, np.ndarray]:
    """Write the ``--out`` rows to ``path`` (``.npz`` or ``.csv``) and return them.

    The rows are :meth:`ContourPlan.sample` with ``two_sided``: every interval
    at its two ends and ``inner`` points evenly inside it. ``.npz``: the arrays
    t, s, sd, sdd, q, qd, qdd, tau, normal_force, in_contact, with
    ``joint_names`` and ``units`` (rows of (array, unit), ``dict(file["units"])``);
    ``.csv``: a header row and one column per quantity and joint.
    """
    path = Path(path)
    suffix = output_format(path, SAMPLE_FORMATS, "--out")
    samples = plan.sample(inner, two_sided=True)
    robot = plan.joint_path.robot
    names = joint_units(robot)[0]
    if suffix == ".npz":
        units = np.array(list(sample_units(robot).items()))
        with atomic_open(path, "wb") as stream:  # a file object: np.savez would add ".npz" to a bare name
            np.savez(stream, **samples, joint_names=np.array(names), units=units)
    else:
        _write_csv(path, *_columns(samples, names, ("t", "s", "sd", "sdd")))
    return samples


def check_rate(rate: float, tf: float) -> float:
    """The export rate as a float, or an :class:`ExportError` if it is not in (0, MAX_RATE] Hz or gives too many rows."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise ExportError(f"export rate (--rate) {rate!r} is not a number: give the controller's rate in Hz, e.g. 1000") from None
    if not (math.isfinite(value) and 0.0 < value <= MAX_RATE):
        raise ExportError(
            f"export rate (--rate) {value!r} Hz is not in (0, {MAX_RATE:g}] Hz: give the controller's rate, e.g. 1000"
        )
    if tf * value > MAX_ROWS:
        raise ExportError(
            f"export rate (--rate) {value:g} Hz over tf = {tf:.6g} s gives {tf * value:.3g} rows, more than {MAX_ROWS}: "
            "give a lower rate"
        )
    return value


def controller_times(tf: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Times t = k / rate (s) from 0 to tf, then tf if it is not one of them; and each in whole nanoseconds.

    The nanoseconds are from the exact fraction k / rate (exact where rate divides 1e9 Hz, e.g. 1 kHz),
    rounded to the nearest; tf rounded to the nanosecond. Where tf lies within half a nanosecond of the
    last k / rate, tf replaces it, so that the times stay strictly increasing.
    """
    last = int(math.floor(tf * rate))
    while last > 0 and last / rate > tf:  # tf * rate rounded up onto an integer
        last -= 1
    while (last + 1) / rate <= tf:
        last += 1
    k = np.arange(last + 1)
    t = k / rate
    step = Fraction(rate)
    if step.denominator == 1 and NANOSECONDS % step.numerator == 0:  # 1 kHz: k ms, in integers
        ns = (k * (NANOSECONDS // step.numerator)).tolist()
    else:
        ns = [round(Fraction(int(j)) / step * NANOSECONDS) for j in k]
    if t[-1] < tf:
        end = round(Fraction(tf) * NANOSECONDS)
        if end == ns[-1] and len(ns) > 1:  # never the start, t = 0
            t, ns = t[:-1], ns[:-1]
        t, ns = np.append(t, tf), ns + [end]
    return t, np.array(ns, dtype=np.int64)


def joint_trajectory(names: list[str], states: dict[str, np.ndarray], ns: np.ndarray) -> dict[str, Any]:
    """A ROS 2 ``trajectory_msgs/msg/JointTrajectory`` as plain values (field names and types as ROS defines them).

    ``header`` (``std_msgs/Header``): a zero stamp, which a joint trajectory
    controller reads as "start now", and an empty ``frame_id`` (joint space);
    each point's ``time_from_start`` is a ``builtin_interfaces/Duration``
    {``sec``: int32, ``nanosec``: uint32}; ``effort`` is the planned torque.
    """
    points = [
        {
            "positions": q,
            "velocities": qd,
            "accelerations": qdd,
            "effort": tau,
            "time_from_start": {"sec": int(n // NANOSECONDS), "nanosec": int(n % NANOSECONDS)},
        }
        for q, qd, qdd, tau, n in zip(
            states["q"].tolist(), states["qd"].tolist(), states["qdd"].tolist(), states["tau"].tolist(), ns.tolist()
        )
    ]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": list(names), "points": points}


def export_plan(plan: ContourPlan, path: str | Path, rate: float = DEFAULT_RATE) -> dict[str, Any]:
    """Write the motion at t = k / rate (and t_f) to ``path``, exactly evaluated; return what was written.

    ``.csv``: a header row ``t, q_<joint>..., qd_<joint>..., qdd_<joint>...,
    tau_<joint>..., normal_force, in_contact`` and one row per time.
    ``.json``, ``.yaml`` (``.yml``): a ROS 2 JointTrajectory (:func:`joint_trajectory`).
    The right-hand limit is taken at a time on a gridpoint (the values the
    controller holds from then on). The result has ``path``, ``format``,
    ``rate``, ``rows``, ``q_start`` and ``q_end``: the robot must be at
    ``q_start`` before the trajectory starts.
    """
    path = Path(path)
    suffix = output_format(path, EXPORT_FORMATS, "--export")
    rate = check_rate(rate, plan.tf)
    t, ns = controller_times(plan.tf, rate)
    states = plan.at(t, side="right")
    names = joint_units(plan.joint_path.robot)[0]
    if suffix == ".csv":
        _write_csv(path, *_columns(states, names, ("t",)))
    else:
        message = joint_trajectory(names, states, ns)
        if suffix == ".json":
            write_text(path, json.dumps(message) + "\n")
        else:
            import yaml  # PyYAML, a dependency: only this format needs it

            # lists of numbers in flow style, one line each ([a, b, ...]), as `ros2 topic pub` shows them
            text = yaml.safe_dump(message, sort_keys=False, default_flow_style=None, width=1 << 16)
            write_text(path, text)
    return {
        "path": str(path),
        "format": suffix.lstrip("."),
        "rate": rate,
        "rows": int(t.size),
        "q_start": states["q"][0].tolist(),
        "q_end": states["q"][-1].tolist(),
    }
