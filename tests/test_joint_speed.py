"""Joint velocity limits hold between the gridpoints, not only at them (issue 14's defect).

toppra's own ``JointVelocityConstraint`` bounds |B_i(s)| sd at the gridpoints only; between them the
planned joint speeds rose above their limits (1.0001 on the shipped arms, 1.002 on the UR5 at 200
gridpoints). ``JointSpeedConstraint`` keeps each one under its limit inside every interval. Checked
on dense samples against the limits read independently, from example-robot-data's Pinocchio model.
"""

from __future__ import annotations

import numpy as np
import pytest
from toppra.constraint import JointVelocityConstraint

from .conftest import PANDA_TASK, UR5_TASK
from .independent import example_robot
from toppra_contact import load_task, plan_contour
from toppra_contact.analysis.checks import PROCESS_TOLERANCES, check_plan, failed_checks
from toppra_contact.cli import main
from toppra_contact.constraints.limits import JointSpeedConstraint
from toppra_contact.planning import planner

#: Dense samples per grid interval, evenly in time.
INNER = 7
TOLERANCE = PROCESS_TOLERANCES["max_velocity_ratio"]
assert TOLERANCE == 1.0 + 1e-6
TASKS = {"ur5": UR5_TASK, "panda": PANDA_TASK}


def model_velocity_limit(task) -> np.ndarray:
    """The velocity limits of the task's joints from Pinocchio's model.velocityLimit, by joint name."""
    full, _ = example_robot(task.example_robot_data)
    names = list(task.load_robot().model.names)[1:]
    return np.array([full.velocityLimit[full.joints[full.getJointId(n)].idx_v] for n in names])


def speed_ratio(plan, limit: np.ndarray) -> np.ndarray:
    """|qd_i| / v_i on the plan's dense samples, shape (N, nq)."""
    return np.abs(plan.sample(INNER)["qd"]) / limit


@pytest.fixture(scope="module")
def plans():
    """Each arm's plan at the default gridpoints and at 200, with its task (planned once per module)."""
    out = {}
    for arm, path in TASKS.items():
        task = load_task(path)
        out[arm] = task, {"default": plan_contour(task), 200: plan_contour(task, 200)}
    return out


@pytest.mark.parametrize("grid", ["default", 200])
@pytest.mark.parametrize("arm", sorted(TASKS))
def test_joint_speeds_stay_within_their_limits_between_gridpoints(plans, arm, grid):
    task, by_grid = plans[arm]
    plan = by_grid[grid]
    limit = model_velocity_limit(task)
    ratio = speed_ratio(plan, limit)
    assert ratio.max() <= TOLERANCE
    assert ratio.max() > 0.999  # the limits bind (the shipped arms are speed-limited), so the check has teeth
    checks = check_plan(plan, plan.sample(INNER))
    assert checks["max_velocity_ratio"] == pytest.approx(ratio.max(), rel=1e-12)
    assert failed_checks(checks) == []


def test_toppra_own_velocity_constraint_breaks_the_limits_between_gridpoints(plans, monkeypatch):
    """The control: the same UR5 task at 200 gridpoints with toppra's gridpoint-only constraint."""
    task, _ = plans["ur5"]
    real = planner.limit_constraints

    def toppra_only(velocity, acceleration, *args):
        out = [c for c in real(velocity, acceleration, *args) if not isinstance(c, JointSpeedConstraint)]
        return out + [JointVelocityConstraint(np.stack([-velocity, velocity], axis=1))]

    monkeypatch.setattr(planner, "limit_constraints", toppra_only)
    plan = plan_contour(task, 200)
    assert speed_ratio(plan, model_velocity_limit(task)).max() > 1.0005
    assert "max_velocity_ratio" not in check_plan(plan)  # the dense check looks for our constraint


def test_no_velocity_check_without_velocity_limits(case2_plan):
    assert "max_velocity_ratio" not in check_plan(case2_plan)


def _tighten(plan, factor: float) -> None:
    """Lower every joint speed limit of a finished plan: the plan then breaks them."""
    for sub in plan.subproblems:
        for c in sub.constraints:
            if isinstance(c, JointSpeedConstraint):
                c.velocity_limit = c.velocity_limit * factor


def test_a_plan_whose_velocity_limit_is_broken_fails_its_dense_check(plans, monkeypatch, tmp_path, capsys):
    task, _ = plans["ur5"]
    plan = plan_contour(task, 200)
    before = check_plan(plan)["max_velocity_ratio"]
    _tighten(plan, 0.999)
    checks = check_plan(plan)
    assert checks["max_velocity_ratio"] == pytest.approx(before / 0.999, rel=1e-12)
    assert [f.split(" = ")[0] for f in failed_checks(checks)] == ["max_velocity_ratio"]
    # through the command line: planned, then the limit lowered, status 3 and the check named
    real = planner.plan_contour

    def broken(*args, **kwargs):
        out = real(*args, **kwargs)
        _tighten(out, 0.999)
        return out

    monkeypatch.setattr(planner, "plan_contour", broken)  # the command line imports it from there when it plans
    code = main(["plan", str(UR5_TASK), "--gridpoints", "200"])
    captured = capsys.readouterr()
    assert code == 3, captured.err
    assert "fails its dense checks" in captured.err and "max_velocity_ratio" in captured.err


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_bernstein_coefficients_reproduce_the_polynomial_through_the_samples(degree):
    """C y against numpy: the Bernstein sum of C y is the polynomial through y at j / n, and its
    coefficients bound it (the rows' premise); degree 2 is the tool speed's control point."""
    from math import comb

    from toppra_contact.constraints.process import bernstein_from_values

    rng = np.random.default_rng(degree)
    nodes = np.linspace(0.0, 1.0, degree + 1)
    y = rng.uniform(-1.0, 1.0, degree + 1)
    c = bernstein_from_values(degree) @ y
    theta = np.linspace(0.0, 1.0, 201)
    bern = sum(c[k] * comb(degree, k) * theta**k * (1 - theta) ** (degree - k) for k in range(degree + 1))
    np.testing.assert_allclose(bern, np.polyval(np.polyfit(nodes, y, degree), theta), atol=1e-12)
    assert bern.max() <= c.max() + 1e-12 and bern.min() >= c.min() - 1e-12
    if degree == 2:
        np.testing.assert_allclose(c, [y[0], 2 * y[1] - (y[0] + y[2]) / 2, y[2]], atol=1e-14)
