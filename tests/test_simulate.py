"""Forward simulation of plans on the constrained SIGMA robot (2.1)-(2.7), (5.3), and Theorem 3.1.

Integrator settings of every simulation here: RK4, 4 steps per interval of the
plan's time grid (1000 gridpoints: largest step 0.031 s in Case 1, 0.019 s in
Case 2), Baumgarte omega = 5 1/s (the default) on the contact constraint or none.
"""

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import ImpactWarning, Robot, plan_contour, simulate_plan
from toppra_contact.robot.constrained import constrained_acceleration, contact_row, impact
from toppra_contact.analysis.simulate import DEFAULT_BAUMGARTE
from toppra_contact.geometry.surfaces import Plane, Surface

from .conftest import SIGMA
from .test_path import CIRCLE

#: The issue's bar for staying on the circle (phi, m^2; |phi| = 2 r d = d for r = 0.5).
PHI_TOL = 1e-4
#: The issue's bar for the contact force, relative.
FORCE_RTOL = 0.01


def circle_phi(q):
    """(5.2) in closed form: the SIGMA tool is at (q0, q1)."""
    return q[:, 0] ** 2 + (q[:, 1] - 1.5) ** 2 - 0.25


@pytest.fixture(scope="module")
def robot():
    return Robot.from_urdf(SIGMA / "sigma.urdf", "tool")


def _state_on_circle(rng):
    theta = rng.uniform(-np.pi, np.pi)
    q = np.array([0.5 * np.cos(theta), 1.5 + 0.5 * np.sin(theta)])
    v = rng.normal(size=2)
    return q, v


def test_constrained_dynamics_match_5_3(robot):
    """lambda and qdd from pinocchio.forwardDynamics against (5.3) solved by hand.

    With M = I: x'' = Fx + 2x lambda, y'' = Fy + 2(y - 1.5) lambda and phi'' = 0,
    phi'' = 2 |v|^2 + D (F + D lambda), so lambda = -(2 |v|^2 + D F) / |D|^2;
    with Baumgarte gains phi'' = -d phi' - k phi. Rounding only: 1e-12.
    """
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, v = _state_on_circle(rng)
        q = q + rng.normal(scale=1e-3, size=2)  # slightly off the circle, for the Baumgarte term
        tau = rng.uniform(-1.0, 1.0, size=2)
        D = np.array([2 * q[0], 2 * (q[1] - 1.5)])
        phi, phi_dot = q[0] ** 2 + (q[1] - 1.5) ** 2 - 0.25, D @ v
        for k, d in ((0.0, 0.0), (400.0, 40.0)):
            lam = -(2 * v @ v + D @ tau + d * phi_dot + k * phi) / (D @ D)
            qdd, lam_pin, row = constrained_acceleration(robot, CIRCLE, q, v, tau, k, d)
            assert lam_pin == pytest.approx(lam, abs=1e-12)
            np.testing.assert_allclose(qdd, tau + D * lam, atol=1e-12)
            assert row.phi == pytest.approx(phi, abs=1e-15) and row.phi_dot == pytest.approx(phi_dot, abs=1e-14)


def test_impact_law_matches_5_3(robot):
    """(5.3): v+ = v- + D^T xi with D v+ = 0, i.e. xi = -D v- / |D|^2 (3.2), by pinocchio.impulseDynamics."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, v = _state_on_circle(rng)
        D = np.array([2 * q[0], 2 * (q[1] - 1.5)])
        v_after, xi = impact(robot, CIRCLE, q, v)
        assert xi == pytest.approx(-(D @ v) / (D @ D), abs=1e-13)
        np.testing.assert_allclose(v_after, v + D * xi, atol=1e-13)
        assert D @ v_after == pytest.approx(0.0, abs=1e-13)


def test_default_hessian_by_differences_matches_the_closed_form():
    """Surface.hessian's central differences are exact up to rounding for a quadratic phi (1e-8)."""
    tilted = type(CIRCLE)([0.1, -0.2, 0.3], [1.0, 2.0, 2.0], 0.4)
    p = np.array([0.5, 0.3, -0.2])
    np.testing.assert_allclose(Surface.hessian(tilted, p), tilted.hessian(p), atol=1e-8)
    a = tilted.axis
    np.testing.assert_allclose(tilted.hessian(p), 2 * (np.eye(3) - np.outer(a, a)), atol=1e-15)


@pytest.fixture(scope="module")
def simulations(case1_plan, case2_plan):
    plans = {"case1": case1_plan, "case2": case2_plan}
    return {(c, w): simulate_plan(plans[c], substeps=4, baumgarte=w) for c in plans for w in (DEFAULT_BAUMGARTE, 0.0)}


@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("omega", [DEFAULT_BAUMGARTE, 0.0])
def test_paper_cases_stay_on_the_circle_with_the_requested_force(simulations, case, omega, request):
    """Simulated feed-forward plans of Cases 1 and 2 on the constrained robot.

    |phi| <= 1e-4 (the issue's bar) and the force within 1 % are asked for; with
    the plan's own torques the simulation reproduces the plan up to RK4's error,
    so we also ask the tool to stay within 1e-6 m of the planned point at every
    step (we see 3e-8 m), the force within 1e-6 relative (we see 5e-9) and no
    impulse beyond 1e-9 at entry (we see 2e-15). Both with Baumgarte's
    stabilisation and without: it is not what keeps the tool on the circle.
    """
    sim = simulations[(case, omega)]
    report = sim.report()
    contact = sim.in_contact
    assert contact.sum() > 1000 and (~contact).sum() > 1000
    assert np.abs(circle_phi(sim.q[contact])).max() <= PHI_TOL
    assert report["max_contact_error"] == pytest.approx(np.abs(circle_phi(sim.q[contact])).max(), abs=1e-15)
    assert report["contact_force_error"] <= FORCE_RTOL
    np.testing.assert_allclose(sim.normal_force[contact], 1.0, rtol=FORCE_RTOL)
    assert report["contact_force_error"] <= 1e-6
    assert report["max_path_deviation"] <= 1e-6
    assert not report["contact_lost"] and report["max_penetration"] <= 1e-12
    assert abs(report["entry_impulse"]) <= 1e-9
    assert report["integrator"] == {
        "method": "RK4", "steps_per_interval": 4, "most_steps_per_interval": 4, "max_step": pytest.approx(sim.max_step),
        "baumgarte_omega": omega, "refine": 1,
    }
    # the simulation runs on the plan's own time grid, to its end
    plan = request.getfixturevalue(f"{case}_plan")
    assert sim.t[0] == 0.0 and sim.t[-1] == pytest.approx(plan.tf, rel=1e-12)
    assert sim.t.size == 4 * (plan.gridpoints.size - 1) + 1


@pytest.fixture(scope="module")
def naive_plan(case1_task):
    with pytest.warns(ImpactWarning) as caught:
        plan = plan_contour(case1_task, rest_at_kinks=False)
    # one warning per kink: the entry (with its impulse) and the exit
    assert len(caught) == 2 and "impulse xi" in str(caught[0].message)
    return plan


def test_naive_line_plan_causes_the_impulse_of_3_2(naive_plan, case1_plan):
    """The line path planned without rest: xi > 0 at entry, as (3.2) says for its speed there.

    Closed form for SIGMA (M = I, A = |D|^2): xi = -D P'(s1-) sd(s1) / |D|^2 with
    D = 2 (p1 - c). The simulated xi (pinocchio's impulse dynamics at the
    simulated state) matches it to 1e-6 relative (the state at entry is the
    plan's up to RK4 error, 1e-8). The plan itself reports the same xi, and the
    impact shows: the tool falls behind the plan on the circle and the contact
    force the torques ask for can no longer be held (lambda < 0 somewhere).
    """
    entry = naive_plan.transitions[0]
    assert not entry.tangent and not entry.rest
    cart = naive_plan.joint_path.cartesian
    s1 = entry.s
    i = int(np.flatnonzero(naive_plan.gridpoints == s1)[0])
    sd1 = naive_plan.sd[i]
    assert sd1 > 0.1
    p1 = cart.evaluate([s1], 0, "left")[0]
    D = 2 * (p1 - np.array([0.0, 1.5, 0.0]))
    xi = -(D @ cart.evaluate([s1], 1, "left")[0]) * sd1 / (D @ D)
    assert xi > 0.1
    assert entry.impulse == pytest.approx(xi, rel=1e-12)
    sim = simulate_plan(naive_plan)
    report = sim.report()
    assert report["entry_impulse"] == pytest.approx(xi, rel=1e-6)
    assert report["entries"][0]["impulse_formula"] == pytest.approx(xi, rel=1e-6)
    assert report["max_path_deviation"] > 1e-2
    assert report["contact_lost"]
    # Theorem 3.1 the other way round: the paper's plans (rest, or tangent) have xi = 0
    assert case1_plan.transitions[0].impulse == 0.0


def test_bad_integrator_settings_are_clear_errors(case2_plan):
    from toppra_contact import SolverError

    with pytest.raises(SolverError, match="substeps"):
        simulate_plan(case2_plan, substeps=0)
    with pytest.raises(SolverError, match="baumgarte"):
        simulate_plan(case2_plan, baumgarte=-1.0)


def test_intervals_too_long_for_the_baumgarte_term_take_more_steps(case2_task):
    """A slow plan (limits and force times 1e-6: tf = 3992 s) has intervals of seconds: 4 RK4 steps each
    would give omega h = 5 h > 2 and diverge (a NaN deviation, once); those intervals take the
    ceil(omega span / 2) steps that keep omega h <= 2, and the simulation stays on the circle with the
    force as asked."""
    from .conftest import replace_task

    slow = plan_contour(replace_task(case2_task, torque_limit=case2_task.torque_limit * 1e-6, normal_force=1e-6), 400)
    sim = simulate_plan(slow)
    report = sim.report()
    n = slow.gridpoints.size - 1
    contact = slow.states(np.arange(n), np.zeros(n))["in_contact"]
    longest = float(np.max(np.diff(slow.t_grid)[contact]))
    assert report["integrator"]["most_steps_per_interval"] == int(np.ceil(DEFAULT_BAUMGARTE * longest / 2.0)) > 4
    assert np.isfinite(report["max_path_deviation"]) and report["max_path_deviation"] < 1e-3
    assert not report["contact_lost"]


def test_contact_row_drift_is_the_second_derivative_of_phi(robot):
    """drift = phi'' at zero qdd: check against central differences of phi along q + v t (1e-6)."""
    rng = np.random.default_rng(2)
    q, v = _state_on_circle(rng)
    h = 1e-4
    phi = [contact_row(robot, CIRCLE, q + k * h * v, v).phi for k in (-1, 0, 1)]
    assert contact_row(robot, CIRCLE, q, v).drift == pytest.approx((phi[0] - 2 * phi[1] + phi[2]) / h**2, abs=1e-6)



@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_friction_on_an_arm_solves_the_coupled_contact_equations(mu):
    """constrained_acceleration with Coulomb friction on the UR5 (its M is not diagonal, so the friction of
    a unit normal multiplier feeds back into the multiplier): (qdd, lambda) solve both equations at once,
    M qdd + F = T + G^T lambda - lambda w with w = mu |D| J^T t (the friction force -mu f_n t, t the sliding
    direction) by Pinocchio's RNEA, and G qdd + drift = 0, to 1e-9 of their scale; and the coupling is not
    negligible here (lambda moves by more than 1e-3 of itself from its value without friction)."""
    robot = Robot.from_example_robot_data("ur5", "tool0", [0, 0, 0.05])
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    moved = 0
    for _ in range(5):
        q = robot.q_reference + rng.uniform(-0.3, 0.3, robot.nq)
        v = rng.uniform(-1.0, 1.0, robot.nq)
        tau = rng.uniform(-20.0, 20.0, robot.nq)
        n = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
        plane = Plane(robot.frame_position(q), n)  # through the tool point: in contact
        qdd, lam, row = constrained_acceleration(robot, plane, q, v, tau, friction=mu)
        p_dot = robot.frame_jacobian(q) @ v
        sliding = p_dot - n * (n @ p_dot)
        assert np.linalg.norm(sliding) > 1e-2  # sliding: friction along -t, t = sliding / |sliding|
        w = mu * 1.0 * robot.frame_jacobian(q).T @ (sliding / np.linalg.norm(sliding))  # |D| = 1 on a plane
        G = n @ robot.frame_jacobian(q)
        residual = pin.rnea(model, data, q, v, qdd) - (tau + G * lam - lam * w)
        assert np.abs(residual).max() <= 1e-9 * max(1.0, np.abs(tau).max())
        assert G @ qdd + row.drift == pytest.approx(0.0, abs=1e-9 * max(1.0, np.abs(G @ qdd)))
        _, lam_free, _ = constrained_acceleration(robot, plane, q, v, tau)
        moved += abs(lam - lam_free) > 1e-3 * abs(lam)
    assert moved >= 3
