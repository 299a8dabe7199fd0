"""The shipped arm tasks through ``toppra-contact plan --out``, checked against Pinocchio.

The model is rebuilt here from example-robot-data (the Panda's fingers locked
with ``pin.buildReducedModel`` at its reference configuration), the contact
point is the task frame's origin moved by the tool offset, and its Jacobian is
shifted from the frame's: J_p = J_v - [R o]x J_w.

Tolerances on limits. toppra enforces them at the gridpoints (there we ask
1e-6 relative; its solver leaves ~1e-7 on the velocity bound). Between
gridpoints s(t) has constant s-double-dot while B(s) curves, so the torque and
velocity can exceed the limit by an amount second order in the grid step
delta: over 150 to 2400 gridpoints we measured excess / delta^2 below 400 per
m^2 for both tasks (it falls 4x per halving of delta); we allow 1000 delta^2.
"""

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import load_task
from toppra_contact.planning.export import OUT_INNER

from .cli_runner import run_cli, run_script
from .conftest import ARM_GRIDPOINTS, PANDA_TASK, ROOT, UR5_TASK
from .independent import example_robot

TASKS = {"ur5": (UR5_TASK, 20.0), "panda": (PANDA_TASK, 10.0)}
#: phi = |p - c|^2 - r^2 and the like at |p| < 2 m: far above its rounding (1e-16), far below any real dip.
PHI_ROUNDING = 1e-12


def reference_model(name, task):
    model, q0 = example_robot(name)
    if name == "panda":
        fingers = [model.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        model = pin.buildReducedModel(model, fingers, q0)
    return model, model.getFrameId(task.frame)


@pytest.fixture(scope="module", params=list(TASKS))
def planned(request, tmp_path_factory):
    name = request.param
    path, force = TASKS[name]
    out = tmp_path_factory.mktemp(name) / "plan.npz"
    res = run_cli("plan", path, "--gridpoints", ARM_GRIDPOINTS, "--out", out, "--json")
    assert res.returncode == 0, res.stderr
    return name, load_task(path), force, dict(np.load(out)), json.loads(res.stdout)


def test_torques_are_rnea_minus_the_contact_term(planned):
    """T = rnea(q, qd, qdd) - J^T n f at every sample, to 1e-9 N m (rounding of the two evaluations)."""
    name, task, force, d, _ = planned
    model, fid = reference_model(name, task)
    data = model.createData()
    n = d["t"].size
    assert n == (OUT_INNER + 2) * (ARM_GRIDPOINTS - 1) and d["q"].shape == (n, model.nq)  # two rows at each gridpoint
    for i in range(n):
        q = d["q"][i]
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[fid]
        offset = placement.rotation @ task.tool_offset
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        J_point = J[:3] - pin.skew(offset) @ J[3:]
        p = placement.translation + offset
        normal = task.surface.normal(p) if d["normal_force"][i] > 0 else np.zeros(3)
        expected = pin.rnea(model, data, q, d["qd"][i], d["qdd"][i]) - J_point.T @ normal * d["normal_force"][i]
        np.testing.assert_allclose(d["tau"][i], expected, rtol=0, atol=1e-9)


def test_every_torque_and_velocity_within_its_limit(planned):
    name, task, _, d, _ = planned
    model, _ = reference_model(name, task)
    grid = np.isin(np.arange(d["t"].size) % (OUT_INNER + 2), (0, OUT_INNER + 1))  # each interval's two ends
    delta = np.diff(d["s"][grid]).max()
    for values, limit in ((d["tau"], model.effortLimit), (d["qd"], model.velocityLimit)):
        ratio = np.abs(values) / limit
        assert ratio[grid].max() <= 1.0 + 1e-6
        assert ratio.max() <= 1.0 + 1e3 * delta**2
        assert ratio.max() >= 0.999  # the limits are what bounds the motion


def test_tool_on_the_surface_into_it_and_the_force_as_asked(planned):
    """In contact (s1 <= s <= s2): on the surface to 1e-9 m, tool z into it to 1e-9, f as asked."""
    name, task, force, d, summary = planned
    model, fid = reference_model(name, task)
    data = model.createData()
    s1, s2 = summary["breakpoints"]["s1"], summary["breakpoints"]["s2"]
    contact = (d["s"] >= s1) & (d["s"] <= s2)
    inside = (d["s"] > s1) & (d["s"] < s2)
    np.testing.assert_array_equal(d["normal_force"][inside], force)
    np.testing.assert_array_equal(d["normal_force"][~contact], 0.0)
    for q in d["q"][contact]:
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[fid]
        p = placement.translation + placement.rotation @ task.tool_offset
        assert task.surface.distance(p) <= 1e-9
        np.testing.assert_allclose(placement.rotation[:, 2], -task.surface.normal(p), atol=1e-9)
    for q in d["q"][~contact]:
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation + data.oMf[fid].rotation @ task.tool_offset
        # outside, but for rounding: a free sample at a tangent entry's s1 less one ulp (s(t) at an
        # interval's last inner time) is on the surface, where phi's rounding (1e-17) decides its sign
        assert task.surface.phi(p) > -PHI_ROUNDING


def test_tangent_touch_down_without_stopping(planned):
    _, _, _, d, summary = planned
    assert summary["entry"]["tangent"] and not summary["entry"]["rest"]
    assert summary["exit"]["tangent"] and not summary["exit"]["rest"]
    assert abs(summary["entry"]["impulse"]) < 1e-9
    i = int(np.argmin(np.abs(d["s"] - summary["breakpoints"]["s1"])))
    assert d["sd"][i] > 0.1  # moving at touch-down
    # s(t) integrates sd (trapezoid over 4 samples per interval: 1e-4)
    s_int = d["s"][0] + np.concatenate([[0], np.cumsum(0.5 * (d["sd"][1:] + d["sd"][:-1]) * np.diff(d["t"]))])
    np.testing.assert_allclose(s_int, d["s"], atol=1e-4)


def test_script_plans_any_task_file(tmp_path):
    res = run_script(ROOT / "scripts" / "plan_task.py", UR5_TASK, "--gridpoints", "200", "--plot", tmp_path)
    assert res.returncode == 0, res.stderr
    assert "tf =" in res.stdout and "peak |tau_i| / limit" in res.stdout and "ur5" in res.stdout
    figures = [line.split("figure ", 1)[1] for line in res.stdout.splitlines() if "figure " in line]
    assert figures and all(Path(f).is_file() for f in figures)
