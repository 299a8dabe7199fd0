#!/usr/bin/env python3
"""docs/robot.md's franky-sim run: the shipped FR3 task on franky-sim, its figures and the figure.

    python scripts/franky_sim_figure.py [--out docs/franky_sim_polish_table.png] [--keep DIR]

What ``toppra-contact run robots/fr3/polish_table.toml --franka sim --yes --no-realtime`` does (the
plan, check, franky-sim's drives fed forward, the table in its scene, the arm started at the first
row), with the simulator's per-step record kept, then: the tool's distance to the planned path and
to the plan at the same time (forward kinematics of the logged q), the simulator's contact force
against the plan's, each tick and in 10 ms means from 20 ms after the ramp up to the ramp down,
the touch-down and lift-off against the plan's, the ticks stepped on an older command (lockstep), the
callbacks too late for their tick, the callbacks' Python time (p50, p99) and the ticks' wall time.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "robots" / "fr3" / "polish_table.toml"


def _means(values: np.ndarray, window: int = 10) -> np.ndarray:
    sums = np.cumsum(np.concatenate([[0.0], values]))
    out = np.full(values.size, np.nan)
    out[window - 1:] = (sums[window:] - sums[:-window]) / window
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "franky_sim_polish_table.png")
    parser.add_argument("--keep", type=Path, help="keep the run's log and the simulator's record in this folder")
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from toppra_contact.drivers.command import check_reference
    from toppra_contact.drivers.drive import franky_sim_drive
    from toppra_contact.drivers.franka import DEFAULT_GAINS, run_on_franka
    from toppra_contact.drivers.franky_sim import SimulatedArm, forces_at, task_scene
    from toppra_contact.drivers.reference import reference_from_plan
    from toppra_contact.drivers.run_log import planned_force, read_run_log, tracking
    from toppra_contact.planning.planner import plan_contour
    from toppra_contact.task import load_task

    task = load_task(TASK)
    plan = plan_contour(task)
    reference = reference_from_plan(plan, task)
    assert check_reference(reference).passed
    reference = franky_sim_drive(reference.joints).applied(reference)
    folder = args.keep or Path(tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    log_path, record_path = folder / "run.csv", folder / "steps.npz"
    scene = task_scene(task, plan.joint_path.robot, initial_q=reference.q_start)
    with SimulatedArm(scene, record_path) as arm:
        result = run_on_franka(reference, arm.host, yes=True, realtime=False, log=log_path)
    assert result.status == 0, result.message
    log = read_run_log(log_path)
    record = dict(np.load(record_path))
    t = log["t"]
    track = tracking(plan, log)
    force = forces_at(record, log["q"])
    planned = planned_force(plan, t)
    full = np.flatnonzero(planned >= planned.max() * (1.0 - 1e-9))
    after = np.zeros(t.size, dtype=bool)
    after[full[0] + 20: full[-1] + 1] = True
    whole = after & (_means(after.astype(float)) == 1.0)
    python_time = log["python_time"]
    wall = np.diff(log["wall_time"])
    print(f"tool: path distance max {track.path_distance.max() * 1e3:.3f} mm, time error max {track.time_error.max() * 1e3:.3f} mm")
    print(f"force after the ramp: each tick within {np.max(np.abs(force[after] - planned[after]) / planned[after]) * 100:.1f} % "
          f"(mean {np.mean((force[after] - planned[after]) / planned[after]) * 100:+.2f} %), "
          f"10 ms means within {np.max(np.abs(_means(force)[whole] - planned[whole]) / planned[whole]) * 100:.1f} %")
    contact = np.flatnonzero(planned > 0)
    height = (track.tool[:, 2] - track.planned[:, 2])[contact[0]]
    print(f"touch-down: first contact at {t[force > 0][0]:.3f} s, planned {t[contact[0]]:.3f} s, the tool {height * 1e3:+.3f} mm "
          f"from the plan's height there; before it at most {force[:contact[0]].max():.2f} N; ticks without contact where "
          f"the plan has it: {int(np.sum(force[contact] <= 0))}; last contact {t[force > 0][-1]:.3f} s, planned lift-off "
          f"{t[contact[-1]]:.3f} s")
    steps = {row.tobytes(): k for k, row in enumerate(np.ascontiguousarray(record["q"], dtype=np.float32))}
    index = np.array([steps[np.ascontiguousarray(row, dtype=np.float32).tobytes()] for row in log["q"]])
    lag = record["command_lag"][index[1:]]
    # the command franky computed on the row's reference, through its 1 N m-a-tick rate limit
    k_gain, d_gain = (np.asarray(g) for g in (DEFAULT_GAINS[reference.preset.name].stiffness,
                                             DEFAULT_GAINS[reference.preset.name].damping))
    wanted = k_gain * (log["q_ref"] - log["q"]) + d_gain * (log["dq_ref"] - log["dq"]) + log["tau_ff"]
    previous = np.vstack([log["tau_command"][:1], log["tau_command"][:-1]])
    limited = previous + np.clip(wanted - previous, -1.0, 1.0)
    late = int(np.sum(np.abs(limited - log["tau_command"]).max(axis=1)[1:] > 1e-6))
    print(f"ticks stepped on an older command: {int(np.count_nonzero(lag))} of {lag.size}; callbacks too late for their tick "
          f"(the row before held): {late}; ticks where franky's rate limit cut the command: "
          f"{int(np.sum(np.abs(wanted - previous).max(axis=1)[1:] > 1.0))}")
    print(f"callbacks' Python time: p50 {np.percentile(python_time, 50) * 1e6:.0f} us, p99 {np.percentile(python_time, 99) * 1e6:.0f} us; "
          f"ticks' wall time p50 {np.percentile(wall, 50) * 1e3:.2f} ms, p99 {np.percentile(wall, 99) * 1e3:.2f} ms")

    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax[0].plot(t, track.path_distance * 1e3, label="distance to the planned path")
    ax[0].plot(t, track.time_error * 1e3, label="distance to the plan at the same time", alpha=0.7)
    ax[0].set_ylabel("tool error (mm)")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, force, label="franky-sim (MuJoCo contact force)")
    ax[1].plot(t, planned, "--", label="plan")
    ax[1].set_ylabel("normal force (N)")
    ax[1].set_xlabel("t (s)")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.suptitle("robots/fr3/polish_table.toml on franky-sim 1.0.4 (toppra-contact run --franka sim)", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
