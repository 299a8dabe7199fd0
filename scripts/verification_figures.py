"""The figures of docs/verification.md's MuJoCo section: the arm tasks' second-order comparisons on a compliant contact.

    python scripts/verification_figures.py [--out docs] [--gridpoints N]

For the UR5's wipe and the Panda's ball with the URDF's limits only (their second-order comparisons,
docs/examples/ur5_wipe_table_urdf.toml and docs/examples/panda_polish_sphere_second_order.toml), planned at
their default grid, each simulated in MuJoCo (``simulate_mujoco``) with the planned torques
fed forward alone and with a joint PD of 100 N m/rad, 5 N m s/rad: the normal force over the contact,
its first 15 ms after touch-down, and the tool point's deviation from the plan over the whole motion
(``mujoco_<task>.png``). Then the UR5 with the table raised by d (``approach_error``), PD on: the
normal speed at touch-down against sqrt(2 a d), a the plan's normal acceleration of the tool point
just before its entry, from Pinocchio (``mujoco_touchdown.png``). It prints the figures the docs quote.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from toppra_contact import load_task, plan_contour  # noqa: E402
from toppra_contact.analysis.mujoco_engine import simulate_mujoco  # noqa: E402
from toppra_contact.analysis.perturbation import Perturbation  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "docs" / "examples"
TASKS = {"ur5_wipe": EXAMPLES / "ur5_wipe_table_urdf.toml", "panda_ball": EXAMPLES / "panda_polish_sphere_second_order.toml"}
PD = Perturbation(kp=100.0, kd=5.0)
ERRORS = (2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 8e-4)  # m, the table raised by d


def tangential_mass(plan, t: float, direction: np.ndarray) -> float:
    """The tool point's effective mass along ``direction`` at the plan's state at t: 1 / (e^T J M^-1 J^T e)."""
    robot = plan.joint_path.robot
    q = plan.at(t)["q"]
    M = pin.crba(robot.model, robot.data, q)
    J = robot.frame_jacobian(q)
    e = direction / np.linalg.norm(direction)
    return 1.0 / float(e @ J @ np.linalg.solve(M, J.T) @ e)


def drift_rate(plan, sim, t0: float, t1: float) -> tuple[float, np.ndarray]:
    """The exponential rate (1/s) of the sideways deviation's growth between t0 and t1, and that direction (mid-window)."""
    window = (sim.t >= t0) & (sim.t <= t1)
    error = sim.tool[window] - sim.tool_planned[window]
    mid = int(np.flatnonzero(window)[window.sum() // 2])
    tangent = sim.tool_planned[mid + 1] - sim.tool_planned[mid - 1]
    normal = sim.normal[mid]
    side = np.cross(normal, tangent)
    side /= np.linalg.norm(side)
    lateral = np.abs(error @ side)
    slope = np.polyfit(sim.t[window], np.log(lateral), 1)[0]
    return float(slope), side


def arm_figure(name: str, task_file: Path, out: Path, gridpoints: int | None) -> dict:
    task = load_task(task_file)
    plan = plan_contour(task, gridpoints)
    runs = {"feed-forward only": simulate_mujoco(task, plan), "joint PD 100 N m/rad, 5 N m s/rad": simulate_mujoco(task, plan, PD)}
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), layout="constrained")
    force, zoom, deviation = axes
    figures = {"tf": plan.tf, "t_entry": plan.t_entry, "t_exit": plan.t_exit}
    for (label, sim), colour in zip(runs.items(), ("tab:red", "tab:blue")):
        report = sim.report()
        key = "ff" if sim.perturbation.kp == 0.0 else "pd"
        entry = report["touchdowns"][0]
        figures[key] = {k: report[k] for k in ("max_path_deviation", "contact_force_error", "max_normal_force",
                                                 "touchdown_speed", "max_penetration", "inverse_dynamics")}
        figures[key].update(overshoot=entry["force_overshoot"], settling=entry["settling_time"], t_touch=report["t_touch"])
        contact = (sim.t >= plan.t_entry - 0.01) & (sim.t <= plan.t_exit + 0.01)
        force.plot(sim.t[contact], sim.force[contact], color=colour, lw=1.0, label=label)
        near = (sim.t >= report["t_touch"] - 0.001) & (sim.t <= report["t_touch"] + 0.015)
        zoom.plot(1e3 * (sim.t[near] - report["t_touch"]), sim.force[near], color=colour, lw=1.0, label=label)
        gap = np.linalg.norm(sim.tool - sim.tool_planned, axis=1)
        deviation.semilogy(sim.t, np.maximum(gap, 1e-10), color=colour, lw=1.0, label=label)
    sim = runs["joint PD 100 N m/rad, 5 N m s/rad"]
    contact = (sim.t >= plan.t_entry - 0.01) & (sim.t <= plan.t_exit + 0.01)
    force.plot(sim.t[contact], sim.requested_force[contact], "k--", lw=0.8, label="plan")
    force.set(xlabel="t (s)", ylabel="normal force (N)", title=f"{task_file.parent.name}/{task_file.name}: MuJoCo, stiff contact")
    zoom.axhline(float(sim.requested_force[sim.in_contact][0]), color="k", ls="--", lw=0.8, label="plan")
    zoom.axvline(10.0, color="grey", ls=":", lw=0.8)
    zoom.set(xlabel="time after touch-down (ms)", ylabel="normal force (N)")
    for t in (plan.t_entry, plan.t_exit):
        deviation.axvline(t, color="grey", ls=":", lw=0.8)
    deviation.set(xlabel="t (s)", ylabel="|p - P(s(t))| (m)", ylim=(1e-9, None))
    for ax in axes:
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
    if name == "panda_ball":
        free = runs["feed-forward only"]
        rate, side = drift_rate(plan, free, plan.t_entry + 0.1, plan.t_exit)
        mid = 0.5 * (plan.t_entry + plan.t_exit)
        mass = tangential_mass(plan, mid, side)
        surface = task.contacts[0].surface
        newtons = float(sim.requested_force[sim.in_contact][0])
        figures["drift"] = {"rate": rate, "tangential_mass": mass, "radius": surface.radius,
                            "predicted_rate": float(np.sqrt(newtons / (surface.radius * mass)))}
    path = out / f"mujoco_{name}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    figures["png"] = str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)
    return figures


def planned_speed_at_height(plan, normal: np.ndarray, point: np.ndarray, height: float) -> float:
    """The plan's normal speed of the tool point where it is ``height`` above the plane before its entry (Pinocchio)."""
    robot = plan.joint_path.robot
    t = np.linspace(max(0.0, plan.t_entry - 0.05), plan.t_entry, 50001)
    x = plan.at(t, "left")
    above = np.array([normal @ (robot.frame_position(q) - point) for q in x["q"]])
    k = int(np.flatnonzero(above <= height)[0])
    return abs(float(normal @ robot.frame_jacobian(x["q"][k]) @ x["qd"][k]))


def touchdown_figure(out: Path, gridpoints: int | None) -> dict:
    task = load_task(TASKS["ur5_wipe"])
    plan = plan_contour(task, gridpoints)
    x = plan.at(plan.t_entry, "left")
    robot = plan.joint_path.robot
    n = task.contacts[0].surface.normal_vector
    a = abs(float(n @ (robot.frame_jacobian(x["q"]) @ x["qdd"] + robot.frame_drift(x["q"], x["qd"]))))
    speeds, peaks = [], []
    for d in ERRORS:
        report = simulate_mujoco(task, plan, Perturbation(kp=100.0, kd=5.0, approach_error=d)).report()
        speeds.append(report["touchdown_speed"])
        peaks.append(report["max_normal_force"])
    own = [planned_speed_at_height(plan, n, task.contacts[0].surface.point, d) for d in ERRORS]
    fig, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    d = np.array(ERRORS)
    ax.loglog(1e3 * d, speeds, "o-", label="MuJoCo, PD 100 / 5")
    ax.loglog(1e3 * d, np.sqrt(2.0 * a * d), "k--", label=f"sqrt(2 a d), a = {a:.3g} m/s² (plan, at entry)")
    ax.loglog(1e3 * d, own, "k:", label="the plan's normal speed where it is d above the table")
    ax.set(xlabel="approach error d: the table raised by (mm)", ylabel="normal speed at touch-down (m/s)",
           title="UR5 wipe_table, table raised by d")
    ax.set_xticks(1e3 * d, [f"{1e3 * x:g}" for x in d])
    ax.set_xticks([], minor=True)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    path = out / "mujoco_touchdown.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return {"a": a, "d": list(ERRORS), "speed": speeds, "sqrt_2ad": list(np.sqrt(2.0 * a * d)), "own": own, "peak": peaks}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs", help="folder for the PNG files (default: docs/)")
    parser.add_argument("--gridpoints", type=int, default=None, help="plan on N even gridpoints (default: the planner's)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, task_file in TASKS.items():
        f = arm_figure(name, task_file, args.out, args.gridpoints)
        print(f"{name}: tf = {f['tf']:.4f} s, planned contact {f['t_entry']:.4f} to {f['t_exit']:.4f} s -> {f['png']}")
        for key, label in (("ff", "feed-forward"), ("pd", "PD 100/5")):
            r = f[key]
            print(f"  {label:13s} deviation {r['max_path_deviation']:.3g} m, force error (10 ms on) {r['contact_force_error']:.3g}, "
                  f"peak {r['max_normal_force']:.4g} N (overshoot {100 * r['overshoot']:.1f} %, within 1 % after "
                  f"{1e3 * r['settling']:.2f} ms), touch-down {r['touchdown_speed']:.2g} m/s at {r['t_touch']:.4f} s, "
                  f"penetration {r['max_penetration']:.2g} m, inverse dynamics {r['inverse_dynamics']:.2g}")
        if "drift" in f:
            d = f["drift"]
            print(f"  feed-forward drift sideways: e^({d['rate']:.3g} t); sqrt(F / (R m_t)) = {d['predicted_rate']:.3g} 1/s "
                  f"(R = {d['radius']:g} m, m_t = {d['tangential_mass']:.3g} kg, the tool point's effective mass sideways)")
    t = touchdown_figure(args.out, args.gridpoints)
    print(f"touch-down, UR5 table raised by d (a = {t['a']:.4g} m/s^2 at the planned entry): -> mujoco_touchdown.png")
    for d, v, ref, own, peak in zip(t["d"], t["speed"], t["sqrt_2ad"], t["own"], t["peak"]):
        print(f"  d = {d:.2g} m: {v:.3g} m/s (peak force {peak:.4g} N); sqrt(2 a d) = {ref:.3g} m/s, ratio {v / ref:.3f}; "
              f"the plan's own normal speed at height d {own:.3g} m/s, ratio {v / own:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
