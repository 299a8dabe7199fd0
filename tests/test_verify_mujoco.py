"""The MuJoCo engine (issue 18): a plan on a compliant contact, in an engine of its own.

MuJoCo parses the URDF itself and has its own dynamics and soft contact, so each figure here
compares the plan with something independent of the planner: MuJoCo's inverse dynamics against
the planned torques, MuJoCo's contact force against the requested one, the drift on a convex
surface with and without feedback, the touch-down speed against sqrt(2 a d), a payload against
Pinocchio's dynamics of the perturbed robot.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from toppra_contact import ImplicitSurface, Plane, Sphere, cli, load_task, plan_contour
from toppra_contact.analysis.controller import JointPD
from toppra_contact.analysis.mujoco_engine import (
    ContactGeom,
    contact_geoms,
    inverse_dynamics_error,
    mujoco_model,
    simulate_mujoco,
)
from toppra_contact.analysis.perturbation import Perturbation
from toppra_contact.analysis.verdict import failed_verification
from toppra_contact.exceptions import SolverError
from toppra_contact.geometry.mesh import MeshSurface

from .conftest import ARM_GRIDPOINTS, PANDA_TASK, UR5_TASK

mujoco = pytest.importorskip("mujoco")
HELD_OUT = Path(__file__).resolve().parent / "data" / "ur5_press_cylinder.toml"
PD = Perturbation(kp=100.0, kd=5.0)


@pytest.fixture(scope="module")
def ur5_task():
    return load_task(UR5_TASK)


@pytest.fixture(scope="module")
def panda_task():
    return load_task(PANDA_TASK)


@pytest.fixture(scope="module")
def ur5_pd(ur5_task, ur5_plan):
    return simulate_mujoco(ur5_task, ur5_plan, PD)


@pytest.fixture(scope="module")
def panda_pd(panda_task, panda_plan):
    return simulate_mujoco(panda_task, panda_plan, PD)


@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_pd_run_follows_the_plan_and_passes(arm, request):
    """With a joint PD of 100 N m/rad, 5 N m s/rad: MuJoCo's dynamics are the planner's (1e-9 of
    the limits), the force from 10 ms after touch-down to exit within 1 % of the plan, and
    verify's tolerances all met."""
    sim = request.getfixturevalue(f"{arm}_pd")
    plan = request.getfixturevalue(f"{arm}_plan")
    report = sim.report()
    assert report["inverse_dynamics"] <= 1e-9
    assert abs(report["t_touch"] - plan.t_entry) <= 1e-3  # s: touches down where planned
    # the force, read here from the arrays against the plan at the same times, not from the report
    window = (sim.t >= report["t_touch"] + 0.010) & (sim.t <= plan.t_exit) & sim.in_contact
    requested = plan.at(sim.t[window], "left")["normal_force"]
    assert requested.min() > 0.0
    assert np.max(np.abs(sim.force[window] - requested) / requested) <= 0.01
    assert report["contact_force_error"] <= 0.01
    assert not report["contact_lost"]
    assert failed_verification(report) == []
    assert json.loads(json.dumps(report)) == report  # plain values, for verify --json


def test_inverse_dynamics_can_fail(ur5_task, ur5_plan):
    """The 1e-9 agreement is not a tautology: a MuJoCo model with 10 % heavier links misses the plan's torques."""
    robot = ur5_plan.joint_path.robot
    heavy = mujoco_model(ur5_task, robot, perturbation=Perturbation(mass_scale=1.1))
    names = [str(robot.model.names[j]) for j in range(1, robot.model.njoints)]
    x = ur5_plan.sample(inner=1)
    error = inverse_dynamics_error(heavy, names, x["q"], x["qd"], x["qdd"], x["tau"],
                                   np.outer(x["normal_force"], [0.0, 0.0, 1.0]), ur5_plan.torque_limit[:, 1])
    assert error > 1e-3


def test_held_out_task_inverse_dynamics_and_force():
    """A task the project never shipped (the UR5 pressing 15 N along a helix on a cylinder of radius 0.2 m)."""
    task = load_task(HELD_OUT)
    plan = plan_contour(task, ARM_GRIDPOINTS)
    report = simulate_mujoco(task, plan, PD).report()
    assert report["inverse_dynamics"] <= 1e-9
    assert report["contact_force_error"] <= 0.01
    assert failed_verification(report) == []


def test_the_shipped_franka_polish_holds_its_ramps_in_mujoco(shipped_plan):
    """robots/panda/polish_sphere_franka.toml (issue 22, point 9), its third-order plan at the default grid,
    under the controller ``verify --engine mujoco`` gives it without options: the Panda's joint impedance of
    its preset (libfranka's example, as ``run`` streams it). MuJoCo's inverse dynamics are the plan's; the
    tool touches down within 2 ms of the planned entry and keeps the contact through both force ramps (0 to
    10 N over 2 cm), down to the smallest request that MuJoCo's contact bias (the solimp comment in
    analysis/mujoco_engine.py, some 0.2 N here) lets it hold; verify's tolerances are all met."""
    name = "panda/polish_sphere_franka.toml"
    path = Path(__file__).resolve().parents[1] / "robots" / name
    task, plan = load_task(path), shipped_plan(name)
    controller = cli._controller(cli._parser().parse_args(["verify", str(path), "--engine", "mujoco"]), plan, task)
    assert controller == JointPD((600.0,) * 4 + (250.0, 150.0, 50.0), (50.0,) * 4 + (30.0, 25.0, 15.0))
    sim = simulate_mujoco(task, plan, controller=controller)
    report = sim.report()
    assert report["inverse_dynamics"] <= 1e-9
    assert abs(report["t_touch"] - plan.t_entry) <= 2e-3
    requested = plan.at(sim.t, "left")["normal_force"]
    ramps = (sim.t >= report["t_touch"]) & (requested >= 0.25) & (requested < 0.999 * requested.max())
    assert ramps.sum() > 100 and (sim.force[ramps] > 0.0).all()  # held on the way up and down
    # against the request, from 10 ms after touch-down to the exit: 1 % of it, or of 1 N on the ramps' feet
    window = (sim.t >= report["t_touch"] + 0.010) & (sim.t <= plan.t_exit) & (requested > 0.0)
    error = np.abs(sim.force[window] - requested[window]) / np.maximum(requested[window], 1.0)
    assert error.max() <= 0.01
    assert not report["contact_lost"] and failed_verification(report) == []


def test_feed_forward_drifts_sideways_on_the_ball(panda_task, panda_plan, panda_pd):
    """Pressing on a convex surface without feedback is unstable: the Panda's tool drifts off the plan
    on the ball, growing over the contact; the PD removes it."""
    free = simulate_mujoco(panda_task, panda_plan)
    deviation = np.linalg.norm(free.tool - free.tool_planned, axis=1)
    assert free.report()["inverse_dynamics"] <= 1e-9  # the same torques: the drift is the physics
    contact = np.flatnonzero(free.in_contact)
    half = contact[: contact.size // 2], contact[contact.size // 2 :]
    assert deviation[half[1]].max() > 3.0 * deviation[half[0]].max()  # it grows
    assert free.report()["max_path_deviation"] > 10.0 * panda_pd.report()["max_path_deviation"]


def _normal_acceleration_at_entry(plan) -> float:
    """|n . p''| of the planned tool point just before the entry, from Pinocchio (p'' = J q'' + J' q')."""
    x = plan.at(plan.t_entry, "left")
    robot = plan.joint_path.robot
    p_dd = robot.frame_jacobian(x["q"]) @ x["qdd"] + robot.frame_drift(x["q"], x["qd"])
    return abs(float(p_dd[2]))  # the table's normal is z


def test_approach_error_touchdown_speed(ur5_task, ur5_plan):
    """A table 0.1 mm and 0.4 mm higher than planned: the tangent approach meets it with a normal
    speed that grows with the error, about sqrt(2 a d) with a the plan's normal acceleration at entry."""
    a = _normal_acceleration_at_entry(ur5_plan)
    speeds = []
    for d in (1e-4, 4e-4):
        report = simulate_mujoco(ur5_task, ur5_plan, Perturbation(kp=100.0, kd=5.0, approach_error=d)).report()
        assert report["t_touch"] < ur5_plan.t_entry  # the raised table is met early
        speeds.append(report["touchdown_speed"])
        assert 0.8 < report["touchdown_speed"] / np.sqrt(2.0 * a * d) < 1.3  # a grows on the way down: 18 to 24 m/s²
    assert speeds[1] > 1.5 * speeds[0]


def test_payload_in_mujoco_is_pinocchios_and_matters(ur5_task, ur5_plan, ur5_pd):
    """0.5 kg at the tool point: MuJoCo's perturbed model agrees with Pinocchio's perturbed robot
    (Perturbation.robot) to 1e-9 of the limits, and the run deviates and presses differently."""
    payload = Perturbation(kp=100.0, kd=5.0, payload=0.5, mass_scale=1.05)
    robot = ur5_plan.joint_path.robot
    heavy = payload.robot(robot)
    names = [str(robot.model.names[j]) for j in range(1, robot.model.njoints)]
    x = ur5_plan.sample(inner=1)
    tau = np.array([pin.rnea(heavy.model, heavy.data, q, v, a) for q, v, a in zip(x["q"], x["qd"], x["qdd"])])
    model = mujoco_model(ur5_task, robot, perturbation=payload)
    error = inverse_dynamics_error(model, names, x["q"], x["qd"], x["qdd"], tau, np.zeros((tau.shape[0], 3)),
                                   ur5_plan.torque_limit[:, 1])
    assert error <= 1e-9
    report = simulate_mujoco(ur5_task, ur5_plan, Perturbation(kp=100.0, kd=5.0, payload=0.5)).report()
    nominal = ur5_pd.report()
    assert report["max_path_deviation"] > 10.0 * nominal["max_path_deviation"]
    assert report["contact_force_error"] > 10.0 * nominal["contact_force_error"]


def test_two_surfaces_get_a_pair_each(ur5_task, ur5_plan):
    robot = ur5_plan.joint_path.robot
    geoms = [ContactGeom(Plane(np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0]))),
             ContactGeom(Sphere(np.array([0.5, 0.0, -0.3]), 0.2), friction=0.3)]
    assert list(mujoco_model(ur5_task, robot, geoms).pair_dim) == [1, 1]  # Coulomb's law beside the pairs
    model = mujoco_model(ur5_task, robot, geoms, friction="mujoco")  # MuJoCo's own cone where μ > 0
    assert model.npair == 2
    assert list(model.pair_dim) == [1, 3]
    assert model.pair_friction[1, 0] == 0.3


@pytest.mark.parametrize(
    "surface, fragments",
    [
        (Sphere(np.array([0.5, 0.0, 0.3]), 0.3, inside=True), ["sphere with inside = true", "rigid engine"]),
        (ImplicitSurface(lambda p: p[2] - 0.1, lambda p: np.array([0.0, 0.0, 1.0])), ["ImplicitSurface", "planes"]),
        (MeshSurface(trimesh.creation.annulus(0.1, 0.3, 0.2)), ["not convex", "convex hull"]),
        (Sphere(np.array([0.5, 0.0, 0.0]), 0.008), ["radius 0.008 m", "ball"]),
    ],
)
def test_surfaces_not_modelled_are_clear_errors(ur5_task, ur5_plan, surface, fragments):
    with pytest.raises(SolverError) as info:
        mujoco_model(ur5_task, ur5_plan.joint_path.robot, [ContactGeom(surface)])
    for fragment in fragments:
        assert fragment in str(info.value)


def test_different_friction_on_one_surface_is_an_error(ur5_task):
    first = dataclasses.replace(ur5_task.contacts[0], friction=0.2)
    task = dataclasses.replace(ur5_task, contacts=[first, dataclasses.replace(first, friction=0.4)])
    with pytest.raises(SolverError, match="one μ"):
        contact_geoms(task)


def test_without_mujoco_the_error_says_what_to_install(ur5_task, ur5_plan, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(SolverError, match=r'pip install -e "\.\[mujoco\]"'):
        simulate_mujoco(ur5_task, ur5_plan)


def test_two_surfaces_in_one_plan():
    """Two contact segments on two surfaces (a table, then a ball): a geom and a pair each, each entry
    found where planned, the torques MuJoCo's, the first piece's force within 1 % after 10 ms."""
    task = load_task(HELD_OUT.parent / "ur5_two_surfaces.toml")
    plan = plan_contour(task, ARM_GRIDPOINTS)
    sim = simulate_mujoco(task, plan, PD)
    report = sim.report()
    assert report["engine"]["condim"] == [1, 1]
    assert report["inverse_dynamics"] <= 1e-9
    entries = report["touchdowns"]
    assert len(entries) == 2
    planned = [plan.time_at(t.s) for t in plan.transitions[::2]]
    for entry, t in zip(entries, planned):
        assert abs(entry["t_planned"] - t) <= 1e-9
        assert abs(entry["t_touch"] - t) <= 5e-3  # s
    first = sim.windows()[0]
    window = np.arange(first["touch"], first["end"])
    window = window[sim.t[window] >= entries[0]["t_touch"] + 0.010]
    assert np.max(np.abs(sim.force[window] - 20.0)) <= 0.2  # N


def test_coulomb_friction_on_the_table(ur5_task):
    """The UR5 wiping at μ = 0.2: Coulomb's law on MuJoCo's normal force at the tool point (the default)
    follows the plan (its torques carry J^T μ t f); the same torques with friction left out run ahead."""
    rough = dataclasses.replace(ur5_task, contacts=[dataclasses.replace(ur5_task.contacts[0], friction=0.2)])
    plan = plan_contour(rough, ARM_GRIDPOINTS)
    report = simulate_mujoco(rough, plan, PD).report()
    assert report["engine"]["friction"] == [0.2] and report["engine"]["condim"] == [1]
    assert report["inverse_dynamics"] <= 1e-9
    assert failed_verification(report) == []
    ignored = simulate_mujoco(ur5_task, plan, PD).report()  # the task's surface without μ: nothing rubs
    assert ignored["max_path_deviation"] > 10.0 * report["max_path_deviation"]
    assert failed_verification(ignored)


def test_engine_errors_through_the_command_line(monkeypatch, capsys):
    """verify --engine mujoco: a robot MuJoCo cannot compile and a missing mujoco are one line each, status 2."""
    from toppra_contact.cli import main

    from .conftest import SIGMA

    case2 = str(SIGMA / "case2.toml")
    for setup in ("sigma", "no mujoco"):
        if setup == "no mujoco":
            monkeypatch.setitem(sys.modules, "mujoco", None)
        status = main(["verify", case2, "--gridpoints", "200", "--engine", "mujoco", "--json"])
        out = capsys.readouterr()
        lines = out.err.strip().splitlines()
        assert status == 2 and len(lines) == 1 and lines[0].startswith(f"toppra-contact: error: {case2}: ")
        assert json.loads(out.out)["type"] == "SolverError"
        if setup == "no mujoco":
            assert 'pip install -e ".[mujoco]"' in lines[0]
        else:
            assert "rigid engine" in lines[0]  # what to do instead


def test_every_shipped_urdf_is_well_formed_xml_for_mujoco(tmp_path):
    """MuJoCo's URDF goes through Python's XML parser, stricter than Pinocchio's: every shipped URDF parses
    (the FR3's once held a "--" in a comment, which Pinocchio took and MuJoCo's engine died on with a
    traceback), and a file that does not gives one SolverError naming the file and the place."""
    from toppra_contact.analysis.mujoco_engine import stripped_urdf

    root = Path(__file__).resolve().parents[1]
    shipped = sorted((root / "robots").rglob("*.urdf")) + sorted((root / "src").rglob("*.urdf"))
    assert any(p.name == "fr3.urdf" for p in shipped)
    for path in shipped:
        assert "<robot" in stripped_urdf(path, {}), path
    bad = tmp_path / "bad.urdf"
    bad.write_text('<?xml version="1.0"?>\n<!-- run it with --franka -->\n<robot name="r"><link name="a"/></robot>\n')
    with pytest.raises(SolverError, match=r"bad\.urdf: not well-formed XML for MuJoCo \(.*line 2"):
        stripped_urdf(bad, {})
