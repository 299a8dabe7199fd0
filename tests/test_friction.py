"""Coulomb friction on the contact curve: T = rnea - J^T (n - mu t) f_n, t = P'/|P'|."""


import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import plan_contour
from toppra_contact.constraints.forces import ForceTable

from .cli_runner import run_cli
from .conftest import SIGMA, replace_contact
from .sigma_dynamics import assert_sigma_torques
from .sigma_arc import rest_to_rest_arc_time


def test_zero_friction_changes_nothing(case1_task, case2_task, case1_plan, case2_plan):
    """friction = 0 gives the paper's plan exactly (the same rows, bit for bit)."""
    for task, plan in ((case1_task, case1_plan), (case2_task, case2_plan)):
        again = plan_contour(replace_contact(task, friction=0.0))
        np.testing.assert_array_equal(again.sd, plan.sd)


@pytest.mark.parametrize("case, mus", [("case1_task", (0.0, 0.05, 0.1)), ("case2_task", (0.0, 0.1, 0.2, 0.3))])
def test_tf_grows_with_friction_at_the_papers_force(case, mus, request):
    """At 1 N, tf increases strictly with mu; the free segments do not change.

    Case 1 at 1 N leaves little torque at its entry (about 1.03 N can be held while
    setting off), so mu = 0.1 is near its limit; Case 2 goes to mu = 0.3.
    """
    task = request.getfixturevalue(case)
    plans = [plan_contour(replace_contact(task, friction=mu)) for mu in mus]
    tf = np.array([p.tf for p in plans])
    assert np.all(np.diff(tf) > 1e-3), tf
    if case == "case1_task":  # rest-to-rest: friction acts on the contact sub-problem only
        for p in plans[1:]:
            assert p.durations["approach"] == pytest.approx(plans[0].durations["approach"], rel=1e-12)
            assert p.durations["retract"] == pytest.approx(plans[0].durations["retract"], rel=1e-12)


@pytest.mark.parametrize("newtons, mu", [(1.0, 0.05), (0.5, 0.2)])
def test_case1_contact_with_friction_matches_independent_solution(case1_task, newtons, mu):
    """Case 1's contact segment against a scipy phase-plane integration with friction.

    4000 gridpoints: TOPP-RA's error is first order in the grid step, 5e-4 to 1.1e-3
    at 1000 gridpoints in these cases, so below 3e-4 here; we ask for 1e-3 and for
    TOPP-RA to be above the continuous optimum. At 0.5 N, mu = 0.2 makes the contact
    *faster* than without friction (1.0931 s against 1.1000 s, both solutions agree):
    friction helps braking, and in the torque box that gain outweighs the cost of
    accelerating against it.
    """
    force = ForceTable.constant(newtons)
    plan = plan_contour(replace_contact(case1_task, normal_force=force, friction=mu), 4000)
    path = plan.joint_path.cartesian
    s1, s2 = path.contact_intervals[0]
    p1 = path.evaluate([s1])[0]
    theta1 = np.arctan2(p1[1] - 1.5, p1[0])
    tau = rest_to_rest_arc_time(s1, s2, theta1, 0.5, force.along(s1, s2), mu)
    assert plan.durations["contact"] == pytest.approx(tau, rel=1e-3)
    assert plan.durations["contact"] >= tau * (1 - 1e-6)
    if newtons == 0.5:
        assert tau < rest_to_rest_arc_time(s1, s2, theta1, 0.5, force.along(s1, s2), 0.0) - 1e-3


def test_out_torques_obey_the_dynamics_with_friction(tmp_path):
    """--out: tau = rnea(q, qd, qdd) - J^T (n - mu t) f_n, with t the unit tangent of the circle (ccw)."""
    mu = 0.2
    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    text = text.replace("normal_force = 1.0 ", f"normal_force = 1.0\nfriction = {mu} ")
    task = tmp_path / "friction.toml"
    task.write_text(text)
    out = tmp_path / "friction.npz"
    res = run_cli("plan", task, "--gridpoints", "600", "--out", out)
    assert res.returncode == 0, res.stderr
    assert "friction 0.2" in res.stdout
    d = np.load(out)
    model = pin.buildModelFromUrdf(str(SIGMA / "sigma.urdf"))
    data = model.createData()
    fid = model.getFrameId("tool")
    in_contact = d["normal_force"] > 0
    assert in_contact.sum() > 100
    assert_sigma_torques(d, mu=mu, stride=3)
    for i in np.flatnonzero(in_contact)[::3]:  # the tool slides forwards: the velocity is along +t
        q = d["q"][i]
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[fid].translation
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        tangent = np.array([-(p[1] - 1.5), p[0], 0.0]) / 0.5  # counter-clockwise about +z
        assert J @ d["qd"][i] @ tangent >= -1e-12
    assert np.abs(d["tau"]).max() <= 1 + 1e-6


@pytest.mark.parametrize("mu, says", [("-0.1", "is negative"), ("1e300", "is beyond 10"), ("11", "is beyond 10")])
def test_friction_outside_zero_to_ten_is_an_input_error(tmp_path, mu, says):
    """A negative coefficient, or one beyond 10 (1e300 used to break the rest LP's numerics and be
    reported as the robot's weight exceeding the limits)."""
    text = (SIGMA / "case1.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    task = tmp_path / "bad.toml"
    task.write_text(text.replace("normal_force = 1.0 ", f"normal_force = 1.0\nfriction = {mu} "))
    res = run_cli("plan", task)
    assert res.returncode == 2
    assert f"[contact] friction = {float(mu):g} {says}" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_contact_law_rejects_friction_beyond_ten():
    from toppra_contact import TaskError, constant_force
    from toppra_contact.constraints.forces import ContactLaw

    assert ContactLaw(constant_force(1.0), friction=10.0).friction == 10.0
    with pytest.raises(TaskError, match=r"in \[0, 10\], got 10.5"):
        ContactLaw(constant_force(1.0), friction=10.5)


def test_too_much_friction_says_where_the_tool_cannot_set_off(case1_task):
    """Case 1 at 1 N with mu = 0.2: at the entry, at rest, no forward acceleration is left."""
    from toppra_contact import DynamicsError

    with pytest.raises(DynamicsError, match="cannot set off forwards from rest at s = 0.3463"):
        plan_contour(replace_contact(case1_task, friction=0.2))
