"""Coulomb friction in the forward simulation and the dense checks (beyond the paper).

The surface pushes on the tool with f_n (n - mu t), t the unit direction of the
contact point's sliding velocity, f_n = |D| lambda with lambda the constraint's
multiplier. Integrator settings of every simulation here: RK4, 4 steps per
interval of the plan's time grid, Baumgarte omega = 5 1/s (the default) or none,
as in test_simulate.py; SIGMA plans at the task files' 1000 gridpoints.

"Friction ignored" below means the simulator (or the dense check) is handed
mu = 0 while the plan's torques keep their friction term: what the code did
before friction reached it. Those runs must fail, or the tests have no teeth.
"""

import json

import numpy as np
import pinocchio as pin
import pytest

import toppra_contact.analysis.checks as checks_module
import toppra_contact.analysis.simulate as simulate_module
from toppra_contact import DynamicsError, Robot, check_plan, load_task, plan_contour, simulate_plan
from toppra_contact.robot.constrained import REST_SPEED, constrained_acceleration, contact_row
from toppra_contact.analysis.simulate import DEFAULT_BAUMGARTE

from .cli_runner import run_cli
from .conftest import SIGMA, UR5_TASK, replace_contact
from .test_path import CIRCLE
from .test_simulate import FORCE_RTOL, PHI_TOL, circle_phi

#: The friction plans simulated: Case 1 at mu = 0.05 (0.1 is near the largest it can set off with
#: at 1 N, 0.2 cannot) and Case 2 at mu = 0.2, both at the paper's 1 N.
FRICTION = {"case1": 0.05, "case2": 0.2}


@pytest.fixture(scope="module")
def sigma():
    return Robot.from_urdf(SIGMA / "sigma.urdf", "tool")


def _sigma_state(rng):
    theta = rng.uniform(-np.pi, np.pi)
    q = np.array([0.5 * np.cos(theta), 1.5 + 0.5 * np.sin(theta)]) + rng.normal(scale=1e-3, size=2)
    return q, rng.normal(size=2), rng.uniform(-1.0, 1.0, size=2)


def test_sigma_dynamics_with_friction_match_5_3(sigma):
    """(5.3) with friction, by hand: with M = I and F = 0, qdd = T + lambda (D - mu |D| t).

    t is the unit tangential part of v (t _|_ D), so D qdd = D T + |D|^2 lambda: lambda is the
    frictionless one, -(2 |v|^2 + D T + d phi' + k phi) / |D|^2; friction only adds the
    tangential -mu |D| lambda t. Rounding only: 1e-12.
    """
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, tau = _sigma_state(rng)
        mu = rng.uniform(0.0, 0.5)
        D = np.array([2 * q[0], 2 * (q[1] - 1.5)])
        n = D / np.linalg.norm(D)
        t = v - n * (n @ v)
        t /= np.linalg.norm(t)
        phi, phi_dot = q[0] ** 2 + (q[1] - 1.5) ** 2 - 0.25, D @ v
        for k, d in ((0.0, 0.0), (400.0, 40.0)):
            lam = -(2 * v @ v + D @ tau + d * phi_dot + k * phi) / (D @ D)
            qdd, lam_pin, _ = constrained_acceleration(sigma, CIRCLE, q, v, tau, k, d, friction=mu)
            assert lam_pin == pytest.approx(lam, abs=1e-12)
            np.testing.assert_allclose(qdd, tau + lam * (D - mu * np.linalg.norm(D) * t), atol=1e-12)


def test_zero_friction_is_the_frictionless_call(sigma, ur5_plan):
    """At mu = 0, one forwardDynamics call, bit for bit; and the friction path is continuous in mu
    (mu = 1e-12 agrees with mu = 0 to 1e-12, relative to |qdd| ~ 1 on SIGMA, 1e-3 on the UR5)."""
    rng = np.random.default_rng(4)
    ur5 = ur5_plan.joint_path.robot
    plane = ur5_plan.joint_path.cartesian.surfaces[1]
    samples = ur5_plan.sample(0)
    k = np.flatnonzero(samples["in_contact"])[5]
    for robot, surface, (q, v, tau) in (
        (sigma, CIRCLE, _sigma_state(rng)),
        (ur5, plane, (samples["q"][k], samples["qd"][k], samples["tau"][k])),
    ):
        c = contact_row(robot, surface, q, v)
        expected = pin.forwardDynamics(robot.model, robot.data, q, v, tau, c.row, np.array([c.drift]))
        lam_expected = float(robot.data.lambda_c[0])
        qdd, lam, _ = constrained_acceleration(robot, surface, q, v, tau)
        np.testing.assert_array_equal(qdd, expected)
        assert lam == lam_expected
        qdd_tiny, lam_tiny, _ = constrained_acceleration(robot, surface, q, v, tau, friction=1e-12)
        np.testing.assert_allclose(qdd_tiny, qdd, rtol=0, atol=1e-12 * (1 + np.abs(qdd).max()))
        assert lam_tiny == pytest.approx(lam, abs=1e-12 * (1 + abs(lam)))


def _unsymmetric_kkt(robot, surface, q, v, tau, mu, t):
    """The contact dynamics with friction solved directly, independent of the two-call formulation:

    M qdd - (G^T - mu |D| J^T t) lambda = T - F(q, v),  G qdd = -drift.
    """
    model, data = robot.model, robot.data
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    F = pin.nonLinearEffects(model, data, q, v)
    c = contact_row(robot, surface, q, v)
    nv = model.nv
    A = np.zeros((nv + 1, nv + 1))
    A[:nv, :nv] = M
    A[:nv, nv] = -(c.row[0] - mu * c.gradient_norm * (c.jacobian.T @ t))
    A[nv, :nv] = c.row[0]
    x = np.linalg.solve(A, np.concatenate([tau - F, [-c.drift]]))
    return x[:nv], x[nv]


def test_arm_friction_coupling_is_solved_exactly(ur5_plan):
    """UR5 on the table, mu = 0.3, at states off the plan: the two forwardDynamics calls give the
    solution of the unsymmetric KKT system above to 1e-9 relative (rounding of two factorizations).

    On the arm the coupling is real: friction changes the multiplier by up to 18 % at these states
    (-5 % to +4 % along the mu = 0.2 plan below; on SIGMA, M = I and it is exactly 0), so a
    solution that left it out would fail; the bar is 10 %.
    """
    robot = ur5_plan.joint_path.robot
    plane = ur5_plan.joint_path.cartesian.surfaces[1]
    samples = ur5_plan.sample(0)
    rng = np.random.default_rng(5)
    mu = 0.3
    feedbacks = []
    for k in rng.choice(np.flatnonzero(samples["in_contact"]), 10, replace=False):
        q = samples["q"][k] + rng.normal(scale=0.05, size=6)
        v = rng.normal(scale=0.5, size=6)
        tau = samples["tau"][k] + rng.normal(scale=5.0, size=6)
        c = contact_row(robot, plane, q, v)
        t = c.sliding / np.linalg.norm(c.sliding)
        qdd, lam, _ = constrained_acceleration(robot, plane, q, v, tau, friction=mu)
        qdd_ref, lam_ref = _unsymmetric_kkt(robot, plane, q, v, tau, mu, t)
        assert lam == pytest.approx(lam_ref, rel=1e-9)
        np.testing.assert_allclose(qdd, qdd_ref, rtol=1e-9, atol=1e-9 * np.abs(qdd_ref).max())
        # the coupling: lambda = lambda_0 / (1 - feedback), lambda_0 the frictionless multiplier
        _, lam_frictionless, _ = constrained_acceleration(robot, plane, q, v, tau)
        feedbacks.append(abs(lam - lam_frictionless) / abs(lam))
    assert max(feedbacks) > 0.1


def test_at_rest_friction_acts_against_the_given_direction(sigma):
    """At sliding speeds up to REST_SPEED the direction is the one given (made tangential): here
    P' of the circle (ccw), on the point of sliding forwards; without one it is a clear error.
    Above REST_SPEED the velocity decides, even backwards. Closed form as above, 1e-12."""
    q = np.array([0.5, 1.5])  # on the circle, n = +x, ccw tangent +y
    D = np.array([1.0, 0.0])
    tau = np.array([-0.3, 0.4])
    mu = 0.2
    lam = -(D @ tau) / (D @ D)  # v = 0: no centripetal term
    heading = np.array([0.1, 1.0, 0.0])  # not tangential: projected to +y
    for v in (np.zeros(2), np.array([0.0, -0.5 * REST_SPEED])):
        qdd, lam_pin, _ = constrained_acceleration(sigma, CIRCLE, q, v, tau, friction=mu, at_rest=heading)
        drift = 2 * v @ v
        assert lam_pin == pytest.approx(-(D @ tau + drift) / (D @ D), abs=1e-12)
        np.testing.assert_allclose(qdd, tau + lam_pin * (D - mu * np.array([0.0, 1.0])), atol=1e-12)
    with pytest.raises(DynamicsError, match="at rest on the surface"):
        constrained_acceleration(sigma, CIRCLE, q, np.zeros(2), tau, friction=mu)
    backwards = np.array([0.0, -2 * REST_SPEED])
    qdd, lam_pin, _ = constrained_acceleration(sigma, CIRCLE, q, backwards, tau, friction=mu, at_rest=heading)
    assert lam_pin == pytest.approx(lam - 2 * backwards @ backwards, abs=1e-12)
    np.testing.assert_allclose(qdd, tau + lam_pin * (D + mu * np.array([0.0, 1.0])), atol=1e-12)


def test_painleve_paradox_is_a_clear_error(ur5_plan):
    """A friction so large that its own effect on the multiplier reaches 1 has no unique solution
    (Painleve): found on the UR5 by scaling mu until the feedback is 2, it must be refused."""
    robot = ur5_plan.joint_path.robot
    plane = ur5_plan.joint_path.cartesian.surfaces[1]
    samples = ur5_plan.sample(0)
    k = np.flatnonzero(samples["in_contact"])[10]
    q, v, tau = samples["q"][k], samples["qd"][k], samples["tau"][k]
    _, lam0, c = constrained_acceleration(robot, plane, q, v, tau)
    t = c.sliding / np.linalg.norm(c.sliding)
    w = c.gradient_norm * (c.jacobian.T @ t)  # per unit mu and unit lambda
    pin.forwardDynamics(robot.model, robot.data, q, v, tau - w, c.row, np.array([c.drift]))
    feedback = float(robot.data.lambda_c[0]) - lam0  # per unit mu
    assert abs(feedback) > 1e-3
    v_paradox = v if feedback > 0 else -v  # reversing the sliding reverses the feedback
    with pytest.raises(DynamicsError, match="Painleve"):
        constrained_acceleration(robot, plane, q, v_paradox, tau, friction=2.0 / abs(feedback))


@pytest.fixture(scope="module")
def friction_plans(case1_task, case2_task):
    tasks = {"case1": case1_task, "case2": case2_task}
    return {case: plan_contour(replace_contact(tasks[case], friction=mu)) for case, mu in FRICTION.items()}


@pytest.fixture(scope="module")
def friction_simulations(friction_plans):
    return {
        (case, omega): simulate_plan(plan, substeps=4, baumgarte=omega)
        for case, plan in friction_plans.items()
        for omega in (DEFAULT_BAUMGARTE, 0.0)
    }


@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("omega", [DEFAULT_BAUMGARTE, 0.0])
def test_friction_plans_stay_on_the_circle_with_the_requested_force(friction_simulations, case, omega):
    """Simulated friction plans of Cases 1 and 2: the bars of the frictionless cases, unchanged.

    |phi| <= 1e-4 and the force within 1 % (the issue's bars), no contact lost, and, as without
    friction (test_simulate.py), the tool within 1e-6 m of the planned point and the force within
    1e-6 relative. We see (omega = 5): Case 1 5.8e-8 m and 1.8e-8 (1.8e-8 m and 5.0e-9 without
    friction), Case 2 8.3e-13 m and 8.3e-14 (3.9e-13 m and 1.4e-13). Case 1 sets off from rest and
    brakes into rest in contact, where friction's direction comes from the plan (REST_SPEED).
    """
    sim = friction_simulations[(case, omega)]
    report = sim.report()
    contact = sim.in_contact
    assert contact.sum() > 1000
    assert np.abs(circle_phi(sim.q[contact])).max() <= PHI_TOL
    np.testing.assert_allclose(sim.normal_force[contact], 1.0, rtol=FORCE_RTOL)
    assert not report["contact_lost"] and report["min_normal_force"] > 0.99
    assert report["contact_force_error"] <= 1e-6
    assert report["max_path_deviation"] <= 1e-6
    assert abs(report["entry_impulse"]) <= 1e-9
    assert report["friction"] == {"coefficients": [FRICTION[case]], "rest_speed": REST_SPEED}


def test_friction_simulation_converges_at_rk4s_order(friction_plans, friction_simulations):
    """Case 1 with friction, 2 against 4 RK4 steps per interval: the path deviation falls by 16
    (fourth order; we see 15.6, and 15.8 without friction). Friction's direction jumping at a rest
    point within a step would leave a first-order error (a factor 2): the bar is 8."""
    coarse = simulate_plan(friction_plans["case1"], substeps=2).report()["max_path_deviation"]
    fine = friction_simulations[("case1", DEFAULT_BAUMGARTE)].report()["max_path_deviation"]
    assert coarse / fine >= 8.0


def _without_friction(monkeypatch, module):
    """Hand ``module`` mu = 0 on every contact piece, as if it ignored friction."""
    monkeypatch.setattr(module, "friction_at", lambda cartesian, laws, s, side: np.zeros(np.size(s)))


def test_simulation_ignoring_friction_loses_contact(friction_plans, monkeypatch):
    """Teeth: the Case 2 plan at mu = 0.2 simulated without friction leaves its path (we see 1.19 m)
    and loses contact (lambda down to -0.52 N): the bars above are not met by chance."""
    _without_friction(monkeypatch, simulate_module)
    report = simulate_plan(friction_plans["case2"]).report()
    assert report["contact_lost"] and report["max_path_deviation"] > 0.1
    assert report["contact_force_error"] > 0.5


@pytest.fixture(scope="module")
def two_circles_friction_plan(two_circles_task):
    """The two-circle task with mu = 0.05 on circle A and 0.2 on circle B."""
    task = replace_contact(replace_contact(two_circles_task, 0, friction=0.05), 1, friction=0.2)
    return plan_contour(task)


def test_each_contact_piece_has_its_own_friction(two_circles_friction_plan, monkeypatch):
    """Two circles, mu = 0.05 and 0.2: the simulation follows the plan (we see 9.7e-6 m, 1.9e-6 m
    without friction: circle B's small radius and force table make RK4's error larger than in
    Case 1; bar 5e-5 m), the force within 1e-4 relative (we see 3.9e-5, 7.8e-6 without friction)
    and no contact lost. Simulated with circle A's 0.05 on both, it loses contact on circle B."""
    plan = two_circles_friction_plan
    assert [law.friction for law in plan.laws] == [0.05, 0.2]
    report = simulate_plan(plan).report()
    assert report["friction"]["coefficients"] == [0.05, 0.2]
    assert report["max_path_deviation"] <= 5e-5
    assert report["contact_force_error"] <= 1e-4 and not report["contact_lost"]
    assert report["max_contact_error"] <= PHI_TOL
    assert check_plan(plan)["contact_force_error"] <= 1e-9
    original = simulate_module.friction_at
    monkeypatch.setattr(
        simulate_module, "friction_at",
        lambda cartesian, laws, s, side: np.where(original(cartesian, laws, s, side) > 0.0, 0.05, 0.0),
    )
    wrong = simulate_plan(plan).report()
    assert wrong["contact_lost"] and wrong["max_path_deviation"] > 0.1


@pytest.fixture(scope="module")
def ur5_friction_plan():
    """The UR5 wiping the table with mu = 0.2 at 20 N (400 gridpoints, as the other arm tests)."""
    return plan_contour(replace_contact(load_task(UR5_TASK), friction=0.2), 400)


def test_arm_friction_plan_simulated_and_checked(ur5_friction_plan, monkeypatch):
    """UR5, mu = 0.2, where friction also changes the normal force (the coupling above).

    Simulated: within 1e-6 m of the path and the force within 1e-6 relative (we see 6.1e-8 m and
    3.7e-8), no contact lost. Dense check: the force the planned torques hold with friction is the
    requested 20 N to 1e-9 (we see 1.5e-14). Teeth: ignoring friction, the dense check reads 5 %
    (0.0499) and the simulation leaves the path by 0.23 m."""
    plan = ur5_friction_plan
    report = simulate_plan(plan).report()
    assert report["max_path_deviation"] <= 1e-6 and report["contact_force_error"] <= 1e-6
    assert not report["contact_lost"] and report["max_contact_error"] <= 1e-8
    assert check_plan(plan)["contact_force_error"] <= 1e-9
    _without_friction(monkeypatch, checks_module)
    assert check_plan(plan)["contact_force_error"] > 0.02
    _without_friction(monkeypatch, simulate_module)
    assert simulate_plan(plan).report()["max_path_deviation"] > 0.1


def test_verify_with_friction_on_the_command_line(tmp_path):
    """`toppra-contact verify` on Case 2 with `[contact] friction = 0.2` (300 gridpoints): on the
    path to 1e-6 m, the force to 1e-6, contact kept; the JSON says which friction it simulated."""
    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    task = tmp_path / "friction.toml"
    task.write_text(text.replace("normal_force = 1.0 ", "normal_force = 1.0\nfriction = 0.2 "))
    res = run_cli("verify", task, "--json", "--gridpoints", "300")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["plan"]["contacts"][0]["friction"] == 0.2 and out["friction"]["coefficients"] == [0.2]
    assert out["max_path_deviation"] <= 1e-6 and out["contact_force_error"] <= 1e-6
    assert out["contact_lost"] is False and out["max_contact_error"] <= PHI_TOL
