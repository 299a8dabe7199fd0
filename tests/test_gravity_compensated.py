"""A robot that adds gravity itself: the torque limits bound the command tau - g(q).

The closed form: SIGMA (M = I, eq. 5.1) turned so that gravity pulls its y slide (1 kg, 9.81 N)
cannot even hold itself within its 1 N limits; with gravity compensated the command tau - g is
the paper's torque, so the plan is the paper's plan, to rounding, and its real torque is that
plan's plus 9.81 N on y. The Panda's export writes the command, checked here against Pinocchio's
RNEA called directly.
"""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest
import yaml

from toppra_contact import DynamicsError, JointPath, check_trajectory, contour_path, load_task, plan_contour, plan_path
from toppra_contact.analysis.checks import check_plan
from toppra_contact.cli import format_checks, format_summary
from toppra_contact.constraints.forces import ContactLaw, ForceBand, ForceTable
from toppra_contact.constraints.presets import preset

from .conftest import PANDA_TASK, SIGMA

G = 9.81  # m/s^2, along -y


def sigma_path(gravity: float):
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    robot.model.gravity = pin.Motion(np.array([0.0, -gravity, 0.0, 0.0, 0.0, 0.0]))  # before any RNEA (its pool copies it)
    robot.data = robot.model.createData()
    path = contour_path(task.surface, task.start, task.entry, task.exit, task.end, "line", "ccw")
    return task, JointPath(robot, path), path.contact_intervals[0]


@pytest.mark.parametrize("band", [False, True], ids=["requested force", "force band"])
def test_sigma_under_gravity_compensated_is_the_papers_plan(band):
    task, plain_joint, (s1, s2) = sigma_path(0.0)
    _, heavy_joint, _ = sigma_path(G)
    force = ForceBand(ForceTable.constant(0.5), ForceTable.constant(1.0)) if band else task.normal_force
    law = [ContactLaw.along(force, s1, s2)]
    plain = plan_path(plain_joint, task.torque_limit, law, gridpoints=400)
    heavy = plan_path(heavy_joint, task.torque_limit, law, gridpoints=400, gravity_compensated=True)
    assert heavy.gravity_compensated and not plain.gravity_compensated
    np.testing.assert_allclose(heavy.sd, plain.sd, rtol=1e-9, atol=1e-12)
    a, b = plain.sample(), heavy.sample()
    np.testing.assert_allclose(b["normal_force"], a["normal_force"], rtol=1e-9, atol=1e-9)
    # the command is the paper's torque, within 1 N; the torque itself carries the weight on y
    np.testing.assert_allclose(heavy.command_torques(b), a["tau"], atol=1e-9)
    np.testing.assert_allclose(b["tau"] - a["tau"], np.tile([0.0, G], (a["t"].size, 1)), atol=1e-9)
    checks = check_plan(heavy, b)
    assert 0.999 < checks["max_torque_ratio"] <= 1 + 1e-6
    assert np.abs(b["tau"][:, 1]).max() > G - 1.0  # tau itself far beyond 1 N: its limit is not tau's
    assert heavy.summary()["gravity_compensated"] is True and plain.summary()["gravity_compensated"] is False
    assert "torque limits on the command T - g(q)" in format_summary(heavy, "heavy")
    assert "max |T - g(q)|/limit" in format_checks(checks, True)


def test_sigma_under_gravity_without_compensation_cannot_hold_itself():
    task, joint, (s1, s2) = sigma_path(G)
    with pytest.raises(DynamicsError, match="weight alone needs more torque than the limits give"):
        plan_path(joint, task.torque_limit, [ContactLaw.along(task.normal_force, s1, s2)], gridpoints=400)


@pytest.fixture(scope="module")
def franka_export(tmp_path_factory):
    """The Panda polish with Franka's torque and acceleration limits, second order (jerk and torque rate left out)."""
    p = preset("franka_panda")
    task = dataclasses.replace(load_task(PANDA_TASK), preset=p.name, torque_limit=p.limits["torque"],
                               acceleration_limit=p.limits["acceleration"])
    plan = plan_contour(task, 400)
    folder = tmp_path_factory.mktemp("franka")
    for suffix in ("csv", "json", "yaml"):
        plan.export(folder / f"f.{suffix}", 1000.0)
    return plan, folder


def test_the_export_writes_the_command_tau_minus_g(franka_export):
    plan, folder = franka_export
    model = plan.joint_path.robot.model
    data = model.createData()
    names = list(model.names)[1:]
    with open(folder / "f.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    q = np.array([[float(r[f"q_{n}"]) for n in names] for r in rows])
    tau = np.array([[float(r[f"tau_{n}"]) for n in names] for r in rows])
    tau_cmd = np.array([[float(r[f"tau_cmd_{n}"]) for n in names] for r in rows])
    g = np.array([pin.rnea(model, data, qk, np.zeros(7), np.zeros(7)) for qk in q])
    np.testing.assert_allclose(tau_cmd, tau - g, rtol=0, atol=1e-9)
    assert np.abs(tau_cmd).max(axis=0).max() > 1.0 and np.all(np.abs(tau_cmd) <= preset("franka_panda").limits["torque"] * (1 + 1e-6))
    np.testing.assert_allclose(tau_cmd[-1], 0.0, atol=1e-9)  # at rest in free space: the robot holds itself
    message = json.loads((folder / "f.json").read_text())
    assert yaml.load((folder / "f.yaml").read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)) == message
    assert list(message) == ["header", "joint_names", "points", "toppra_contact"]
    extra = message["toppra_contact"]
    assert extra["gravity_compensated"] is True
    np.testing.assert_array_equal(extra["effort_command"], tau_cmd)
    np.testing.assert_array_equal([p["effort"] for p in message["points"]], tau)


def test_check_uses_the_command_columns_and_agrees_without_them(franka_export, tmp_path):
    """With tau_cmd in the file the check takes it; without, it computes tau - g(q) itself: the same figures."""
    _, folder = franka_export
    with_command = check_trajectory(folder / "f.csv", "franka_panda")
    with open(folder / "f.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    keep = [k for k, name in enumerate(rows[0]) if not name.startswith("tau_cmd_")]
    with open(tmp_path / "plain.csv", "w", newline="") as stream:
        csv.writer(stream).writerows([[row[k] for k in keep] for row in rows])
    without = check_trajectory(tmp_path / "plain.csv", "franka_panda")
    for quantity in ("torque", "torque_rate"):
        assert with_command.peaks[quantity].value == pytest.approx(without.peaks[quantity].value, rel=1e-9, abs=1e-6)
    assert with_command.gravity_compensated
