"""A run's log read back, and how far the run strayed from its plan: the tool's path and the contact force.

The log (:class:`~.franka.LogTable`) has one row per tick: ``t`` on the plan's clock, the measured q,
q̇, τ, the robot's external-torque and force estimates, the reference in force and the callback's
Python time. Here:

- the tool point of each logged q by forward kinematics (the plan's own Pinocchio model), against the
  plan's tool point at the same time (the **time error**) and against the planned path as a curve, its
  nearest point on a dense sampling (the **path distance**: how far off the path the tool went, whatever
  the timing);
- the contact force the simulator measured (:func:`~.franky_sim.forces_at`) against the plan's normal
  force at the same time, after the force ramps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import TrajectoryError

#: Samples a second of the plan's dense tool path (its spacing at 1 m/s: 0.05 mm, so the nearest sample
#: is at most 0.025 mm farther than the path).
PATH_RATE = 20_000.0
#: Hz at which the plan itself is evaluated for the dense path (interpolated between, see :func:`tracking`).
COARSE_RATE = 1000.0


def read_run_log(path: str | Path) -> dict[str, np.ndarray]:
    """A run log's columns by name (``q`` and the other per-joint groups as (N, 7) arrays)."""
    path = Path(path)
    try:
        header = path.read_text(encoding="utf-8").split("\n", 1)[0].split(",")
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise TrajectoryError(f"{path}: not a run log: {exc}") from None
    columns: dict[str, list[int]] = {}
    for k, name in enumerate(header):
        group = next((g for g in ("q_ref", "dq_ref", "tau_ff", "tau_command", "tau_ext", "f_ext", "dq", "tau", "q")
                      if name.startswith(g + "_")), name)
        columns.setdefault(group, []).append(k)
    return {name: table[:, idx[0]] if len(idx) == 1 else table[:, idx] for name, idx in columns.items()}


@dataclass(frozen=True)
class Tracking:
    """The tool's tracking over a run.

    Attributes:
        t: The logged times (s, the plan's clock).
        tool: The tool point of each logged q (m), (N, 3).
        planned: The plan's tool point at the same times, (N, 3).
        time_error: |tool - planned| (m).
        path_distance: The tool point's distance to the planned path (m).
    """

    t: np.ndarray
    tool: np.ndarray
    planned: np.ndarray
    time_error: np.ndarray
    path_distance: np.ndarray


def tracking(plan, log: dict[str, np.ndarray]) -> Tracking:
    """The logged q's tool points against the plan's, at the same times and against its path."""
    from scipy.spatial import cKDTree

    robot = plan.joint_path.robot
    t = log["t"]
    tool = np.array([robot.frame_position(q) for q in log["q"]])
    inside = np.clip(t, 0.0, plan.tf)
    planned = np.array([robot.frame_position(q) for q in plan.at(inside, side="right")["q"]])
    # the plan's q at 1 kHz, linearly interpolated between its rows: off the plan's q by at most
    # |q''| (1 ms)^2 / 8, about 1e-6 rad at the FR3's 10 rad/s^2 (a micrometre at the tool)
    coarse_t = np.linspace(0.0, plan.tf, int(np.ceil(plan.tf * COARSE_RATE)) + 1)
    coarse_q = plan.at(coarse_t, side="right")["q"]
    dense_t = np.linspace(0.0, plan.tf, int(np.ceil(plan.tf * PATH_RATE)) + 1)
    dense_q = np.column_stack([np.interp(dense_t, coarse_t, coarse_q[:, j]) for j in range(coarse_q.shape[1])])
    path = np.array([robot.frame_position(q) for q in dense_q])
    distance, _ = cKDTree(path).query(tool)
    return Tracking(t, tool, planned, np.linalg.norm(tool - planned, axis=1), distance)


def planned_force(plan, t: np.ndarray) -> np.ndarray:
    """The plan's normal force (N) at times ``t`` (0 after tf)."""
    inside = np.clip(t, 0.0, plan.tf)
    force = np.asarray(plan.at(inside, side="right")["normal_force"], dtype=float)
    return np.where(t <= plan.tf, force, 0.0)
