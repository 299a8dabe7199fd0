"""Replay a plan's ``--out`` rows in MuJoCo, an independent physics engine, with feed-forward torques only.

    python scripts/replay_mujoco.py TASK.toml [--gridpoints N] [--rows FILE.npz]

The task is planned (or its rows read from ``--rows``, a ``toppra-contact plan --out`` file) and
the rows' torques, interpolated piecewise-linearly between consecutive rows, are applied to a
MuJoCo model of the same robot, the one of ``verify --engine mujoco``
(:func:`toppra_contact.analysis.mujoco_engine.mujoco_model`):

- the URDF with its ``<visual>``, ``<collision>`` and ``<dynamics>`` removed, compiled by MuJoCo
  with static bodies kept; joints the planner locked (the Panda's fingers) fixed where it
  locked them;
- a frictionless sphere of 5 mm at the tool point, and the task's surface moved by that radius
  (a plane lowered, a ball shrunk), so that the contact distance is the tool point's distance to
  the surface; one explicit contact pair with solref (0.0005, 1), solimp (0.02, 0.02, 0.001);
- RK4 with steps of at most 1e-4 s, aligned with the rows' times, so that no step straddles
  a row (the two rows at a jump are never mixed); the torque held over a step is the
  interpolated value at its midpoint.

It prints how closely MuJoCo's inverse dynamics reproduce the rows' torques, then the largest
deviation of the tool point from the planned one before touch-down, the normal speed at
touch-down, and the force error from 10 ms after touch-down to the planned exit. (On a convex
surface, the Panda's ball, pressing without feedback is unstable: the tool drifts sideways as
exp(sqrt(F / (R m)) t), slowly enough here.)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from toppra_contact import load_task, plan_contour
from toppra_contact.analysis.mujoco_engine import MAX_STEP, SETTLE, inverse_dynamics_error, joint_addresses, mujoco_model
from toppra_contact.planning.export import write_samples


@dataclass
class Replay:
    t: np.ndarray  # s, at the end of each step
    tool: np.ndarray  # m, the tool point
    tool_velocity: np.ndarray  # m/s
    force: np.ndarray  # N, the contact's normal force
    q: np.ndarray


def replay(model, names, rows) -> Replay:
    """Integrate from the rows' first state, the interpolated torques applied."""
    data = mujoco.MjData(model)
    qpos, dof = joint_addresses(model, names)
    data.qpos[qpos], data.qvel[dof] = rows["q"][0], rows["qd"][0]
    mujoco.mj_forward(model, data)
    site = model.site("tool_point").id
    t_rows, tau_rows = rows["t"], rows["tau"]
    out_t, tool, velocity, force, qs = [], [], [], [], []
    jacp = np.zeros((3, model.nv))
    frame = np.zeros(6)
    now = 0.0
    for j in range(t_rows.size - 1):
        span = t_rows[j + 1] - t_rows[j]
        if span <= 0.0:  # the two rows of a jump: nothing lies between them
            continue
        steps = int(np.ceil(span / MAX_STEP))
        h = span / steps
        model.opt.timestep = h
        for m in range(steps):
            w = (m + 0.5) / steps
            data.qfrc_applied[dof] = (1 - w) * tau_rows[j] + w * tau_rows[j + 1]
            mujoco.mj_step(model, data)
            now = t_rows[j] + (m + 1) * h
            mujoco.mj_forward(model, data)  # the state's own contacts and forces, at its time
            mujoco.mj_jacSite(model, data, jacp, None, site)
            normal_force = 0.0
            for c in range(data.ncon):
                mujoco.mj_contactForce(model, data, c, frame)
                normal_force += frame[0]
            out_t.append(now)
            tool.append(data.site_xpos[site].copy())
            velocity.append(jacp @ data.qvel)
            force.append(normal_force)
            qs.append(data.qpos[qpos].copy())
    return Replay(np.array(out_t), np.array(tool), np.array(velocity), np.array(force), np.array(qs))


def planned_tool(robot, q: np.ndarray) -> np.ndarray:
    return np.array([robot.frame_position(qk) for qk in q])


def replay_plan(task, plan, rows_file: Path | None = None) -> dict:
    """Replay ``plan``'s --out rows (written anew, or read from ``rows_file``) and measure it against the plan."""
    robot = plan.joint_path.robot
    with tempfile.TemporaryDirectory() as folder:
        out = rows_file or Path(folder) / "rows.npz"
        if rows_file is None:
            write_samples(plan, out)  # the --out rows, written and read back as a user gets them
        z = np.load(out)
        rows = {key: z[key] for key in z.files}
    names = [str(name) for name in rows["joint_names"]]
    surface = task.contacts[0].surface
    rows["normal"] = np.array(
        [surface.normal(p) if c else np.zeros(3) for p, c in zip(planned_tool(robot, rows["q"]), rows["in_contact"])]
    )
    rows["limit"] = plan.torque_limit[:, 1]
    model = mujoco_model(task, robot)
    every = slice(None, None, 10)  # every tenth row
    force = rows["normal"] * rows["normal_force"][:, None]
    report = {
        "rows": int(rows["t"].size),
        "inverse_dynamics": inverse_dynamics_error(
            model, names, *(rows[key][every] for key in ("q", "qd", "qdd", "tau")), force[every], rows["limit"]
        ),
    }
    result = replay(model, names, rows)
    planned = plan.at(result.t)
    p_plan = planned_tool(robot, planned["q"])
    before = result.t <= plan.t_entry
    report["steps"] = int(result.t.size)
    report["approach_deviation"] = float(np.linalg.norm(result.tool[before] - p_plan[before], axis=1).max())
    touching = np.flatnonzero(result.force > 0.0)
    if touching.size == 0:
        return report
    k = int(touching[0])
    n = surface.normal(plan.joint_path.cartesian.evaluate([plan.transitions[0].s], 0, "right")[0])
    report["t_touch"] = float(result.t[k])
    report["touchdown_speed"] = abs(float(result.tool_velocity[k] @ n))
    # from SETTLE after touch-down to the planned exit (at t_exit itself the plan is already free)
    window = (result.t >= result.t[k] + SETTLE) & (result.t < plan.t_exit)
    report["force_error"] = float(np.abs(result.force[window] - planned["normal_force"][window]).max())
    report["planned_force"] = (float(planned["normal_force"][window].min()), float(planned["normal_force"][window].max()))
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", type=Path)
    parser.add_argument("--gridpoints", type=int, default=None, help="plan on N even gridpoints (default: the planner's)")
    parser.add_argument("--rows", type=Path, default=None, help="replay these --out rows (.npz) of the same plan")
    args = parser.parse_args(argv)
    task = load_task(args.task)
    plan = plan_contour(task, args.gridpoints)
    r = replay_plan(task, plan, args.rows)
    print(f"{args.task}: {r['rows']} --out rows over tf = {plan.tf:.4f} s, {r['steps']} RK4 steps")
    print(f"  inverse dynamics: MuJoCo's torques and the rows' differ by at most {r['inverse_dynamics']:.2g} of the limits")
    print(f"  approach: largest deviation of the tool point from the plan {r['approach_deviation']:.3g} m")
    if "t_touch" not in r:
        print("  no contact in the replay")
        return 1
    print(f"  touch-down at t = {r['t_touch']:.4f} s (planned {plan.t_entry:.4f} s), "
          f"normal speed {r['touchdown_speed']:.3g} m/s")
    low, high = r["planned_force"]
    print(f"  force from {SETTLE * 1e3:g} ms after touch-down to the planned exit: largest error "
          f"{r['force_error']:.3g} N (planned {low:g} to {high:g} N)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
