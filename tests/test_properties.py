"""Property tests on random SIGMA-style tasks (hypothesis): a plan that keeps every limit, or a clear error.

Random circles, start and end points, entry and exit points on the arcs
visible from them, both senses, both approaches, forces and torque limits.
For each task independent oracles say what must happen:

- geometry, from the task's points alone: an arc shorter than 1e-6 m, or a
  quadratic blend that dips into the circle (sampled densely here from its
  closed form), must give a GeometryError; lines to visible points never cut;
- holding, in closed form: the force above what the torques can hold at rest
  somewhere on the arc, min over the arc of tau_x |cos theta| + tau_y |sin theta|
  (M = I, J = [I; 0], so T = t u - f n at rest), must give a DynamicsError;
- the motion, by HiGHS: the discretized problem on the planner's grid as one
  linear program (tests/lp.py, the rows checked against closed forms in
  test_constraint_rows.py). Infeasible: a DynamicsError or SolverError, never
  a plan. Feasible: a plan, whose tf is within 5 % of the LP's. Not closer:
  the LP maximises sum(sd^2), TOPP-RA builds its profile greedily, and where
  the discretized feasible profiles have no greatest element (a joint the path
  barely moves while the curvature loads it, on a coarse grid) the two cross.
  Over 600 random tasks at 60-300 gridpoints the gap was -0.1 % to +2.6 %, and
  it vanishes with the grid (the 2.6 % task: 5e-7 at 400 gridpoints). toppra
  alone, on its own two-block rows and unscaled, shows the same gap (0.1 % on
  a 0.1 m circle at 1000 gridpoints), so it is toppra's, not the planner's;
  on the paper's tasks it is below 1e-5 (test_lp_reference.py).

Near the oracles' boundaries either answer is accepted: a force within 1e-6
relative of the holdable one, a blend within 1e-9 m of the circle, and an LP
optimum whose speed nearly vanishes away from the rest points (sd^2 below 1e-6
of its peak), where toppra's fixed margin (1e-8 on sd^2 per step) decides.
Every plan is then checked on dense samples (every gridpoint and 3 points
inside each interval, evaluated exactly from the path and s(t)):

- |T_i| <= tau_i (1 + 1e-6): the rows hold at the gridpoints and midpoints and
  keep the quadratic model of T in the box, so what is left inside an interval
  is the cubic remainder, O(delta^3) (1e-7 at these grids);
- in contact the tool on the circle (1e-9 m) and the force as asked: the one the planned torques
  produce, from Pinocchio's constrained dynamics, within 1e-6 relative;
  off contact strictly outside the circle;
- sd = 0 at non-tangent entries and exits, no impulse at tangent ones, time
  increasing.

And raising a torque limit never makes tf longer, beyond toppra's forward-pass
margin (1e-5 relative; test_lp_reference measures it up to 9.3e-6), nor the task
infeasible.

Examples: 30 per test (20 for the monotonicity, which plans twice), derandomized so CI is
reproducible, 60 to 300 gridpoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from toppra_contact import (
    ContactTorqueConstraint,
    Cylinder,
    DynamicsError,
    GeometryError,
    JointPath,
    SolverError,
    ToppraContactError,
    constant_force,
    contour_path,
    load_task,
    plan_contour,
)
from toppra_contact.analysis.checks import check_plan as dense_checks
from toppra_contact.planning.planner import make_gridpoints
from toppra_contact.task import Task

from .conftest import SIGMA, replace_task
from .lp import duration, solve_lp

TORQUE_RTOL = 1e-6
MONOTONE_RTOL = 1e-5
BOUNDARY_RTOL = 1e-6
NEARLY_STOPPED = 1e-6
LP_RTOL = 5e-2
SETTINGS = settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
BASE = load_task(SIGMA / "case1.toml")


@dataclass
class Scenario:
    task: Task
    theta1: float
    theta2: float  # reached from theta1 in the task's sense (cw: theta2 < theta1)
    gridpoints: int

    @property
    def center(self) -> np.ndarray:
        return self.task.surface.center

    @property
    def radius(self) -> float:
        return self.task.surface.radius

    @property
    def force(self) -> float:
        """The requested normal force in newtons (constant along the arc)."""
        return float(self.task.normal_force(np.array([0.0]))[0])


def _point(center, radius, theta):
    return center + radius * np.array([math.cos(theta), math.sin(theta), 0.0])


@st.composite
def scenarios(draw) -> Scenario:
    center = np.array([draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)), 0.0])
    radius = draw(st.floats(0.1, 1.0))

    def outside_point():
        angle = draw(st.floats(-math.pi, math.pi))
        distance = radius * draw(st.floats(1.1, 3.0))
        return angle, distance, _point(center, distance, angle)

    def visible_angle(angle, distance):
        # the arc seen from a point at this distance: within acos(r/d) of its direction
        half = math.acos(radius / distance)
        return angle + draw(st.floats(-0.95, 0.95)) * half

    a0, d0, start = outside_point()
    same_end = draw(st.booleans())
    af, df, end = (a0, d0, start) if same_end else outside_point()
    entry = _point(center, radius, visible_angle(a0, d0))
    exit = _point(center, radius, visible_angle(af, df))
    # entry and exit a rounding apart would mean no arc or a full turn: tests/test_errors.py has equal ones
    assume(np.linalg.norm(entry - exit) > 1e-9)
    direction = draw(st.sampled_from(["ccw", "cw"]))
    sense = 1.0 if direction == "ccw" else -1.0
    # the arc as the points give it (as a user's task file would)
    theta1, theta2 = (math.atan2(p[1] - center[1], p[0] - center[0]) for p in (entry, exit))
    turn = (sense * (theta2 - theta1)) % (2 * math.pi)
    task = replace_task(
        BASE,
        surface=Cylinder(center, [0.0, 0.0, 1.0], radius),
        start=start,
        entry=entry,
        exit=exit,
        end=end,
        approach=draw(st.sampled_from(["line", "quadratic"])),
        direction=direction,
        # no force, or at least 1 mN: below that the dense check's force floor (1e-6 N, at a relative 1e-6)
        # asks 1e-12 N of torques of order 1 N, their rounding, which differs between BLAS code paths
        # (a force of 1e-292 N failed under pytest-xdist only, by 1.7e-12 N)
        normal_force=draw(st.one_of(st.just(0.0), st.floats(1e-3, 2.0))),
        torque_limit=np.array([draw(st.floats(0.2, 3.0)), draw(st.floats(0.2, 3.0))]),
    )
    return Scenario(task, theta1, theta1 + sense * turn, draw(st.integers(60, 300)))


def least_held_force(sc: Scenario) -> float:
    """min over the arc of tau_x |cos| + tau_y |sin|: concave between axis crossings, so ends and crossings."""
    lo, hi = sorted((sc.theta1, sc.theta2))
    axes = [k * math.pi / 2 for k in range(math.ceil(lo / (math.pi / 2)), math.floor(hi / (math.pi / 2)) + 1)]
    tx, ty = sc.task.torque_limit
    return min(tx * abs(math.cos(t)) + ty * abs(math.sin(t)) for t in [lo, hi, *axes])


def blend_depth(sc: Scenario) -> float:
    """Deepest point of the quadratic blends inside the circle (negative inside), from their closed forms."""
    c, r, task = sc.center, sc.radius, sc.task
    sense = 1.0 if task.direction == "ccw" else -1.0
    deepest = np.inf
    for p_free, theta, leaving in ((task.start, sc.theta1, False), (task.end, sc.theta2, True)):
        p_on = _point(c, r, theta)
        t = sense * np.array([-math.sin(theta), math.cos(theta), 0.0])
        L = np.linalg.norm(p_free - p_on)
        # from the contact point at sigma = 0, tangent t (sign: the direction of travel away from it)
        direction = t if leaving else -t
        sigma = np.concatenate([np.linspace(0.0, L, 20001)[1:], L * 0.5 ** np.arange(2, 40)])
        k = (p_free - p_on - direction * L) / L**2
        points = p_on + direction * sigma[:, None] + k * sigma[:, None] ** 2
        deepest = min(deepest, float((np.linalg.norm((points - c)[:, :2], axis=1) - r).min()))
    return deepest


def discrete_problem(sc: Scenario):
    """The planner's grid, the rest points, and the rest-to-rest pieces with their torque rows.

    Split at entry and exit for lines (Case 1), the whole path for tangent blends (Case 2).
    """
    task = sc.task
    cartesian = contour_path(task.surface, task.start, task.entry, task.exit, task.end, task.approach, task.direction)
    joint = JointPath(task.load_robot(), cartesian)
    breaks = cartesian.breakpoints
    grid = make_gridpoints(breaks, sc.gridpoints)
    cuts = breaks if task.approach == "line" else breaks[[0, -1]]
    constraint = ContactTorqueConstraint(task.torque_limit, constant_force(sc.force))
    blocks = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        sub = grid[(grid >= a) & (grid <= b)]
        blocks.append((sub, constraint.compute_constraint_params(joint.restrict(a, b), sub)))
    return grid, cuts, blocks


def lp_optimum(sc: Scenario) -> np.ndarray | None:
    """The discretized problem's optimal sd^2 on the planner's grid (HiGHS), None if infeasible."""
    return solve_lp(discrete_problem(sc)[2])


@dataclass
class Verdict:
    allowed: set
    x_lp: np.ndarray | None = None


def geometry_verdict(sc: Scenario) -> set:
    """{GeometryError} if the geometry oracle says so, {GeometryError, None} on its boundary, else {None}."""
    arc = sc.radius * abs(sc.theta2 - sc.theta1)
    if arc < 1e-6:
        return {GeometryError}
    if sc.task.approach == "quadratic":
        depth = blend_depth(sc)
        if depth < -1e-9:
            return {GeometryError}
        if depth < 1e-9:
            return {GeometryError, None}
    return {None}


def expected(sc: Scenario) -> Verdict:
    """The outcomes the oracles allow: a subset of {None (a plan), GeometryError, DynamicsError, SolverError}."""
    geometry = geometry_verdict(sc)
    if None not in geometry:
        return Verdict(geometry)
    either = geometry - {None}
    held, asked = least_held_force(sc), sc.force
    if asked > held * (1 + BOUNDARY_RTOL):
        return Verdict(either | {DynamicsError})
    grid, cuts, blocks = discrete_problem(sc)
    x = solve_lp(blocks)
    if x is None:
        return Verdict(either | {DynamicsError, SolverError})
    moving = ~np.isin(grid, cuts)
    if asked >= held * (1 - BOUNDARY_RTOL) or x[moving].min() < NEARLY_STOPPED * x.max():
        return Verdict(either | {DynamicsError, SolverError, None}, x)
    return Verdict(either | {None}, x)


def check_plan(sc: Scenario, plan) -> None:
    task = sc.task
    assert np.isfinite(plan.tf) and plan.tf > 0.0
    assert np.all(np.isfinite(plan.sd)) and np.all(plan.sd >= 0.0) and plan.sd[0] == plan.sd[-1] == 0.0
    out = plan.sample(3)
    assert np.all(np.diff(out["t"]) > 0.0)
    limit = task.torque_limit
    assert np.all(np.abs(out["tau"]) <= limit * (1.0 + TORQUE_RTOL)), np.max(np.abs(out["tau"]) / limit)
    s1, s2 = plan.joint_path.cartesian.contact_intervals[0]
    radial = np.linalg.norm(out["q"] - sc.center[:2], axis=1) - sc.radius
    inside = (out["s"] > s1) & (out["s"] < s2)
    free = (out["s"] < s1) | (out["s"] > s2)
    np.testing.assert_allclose(radial[inside], 0.0, atol=1e-9)
    np.testing.assert_array_equal(out["normal_force"][inside], sc.force)
    if sc.force > 0.0:  # the force the planned torques produce, from Pinocchio's constrained dynamics
        assert dense_checks(plan, out)["contact_force_error"] <= 1e-6
    assert np.all(radial[free] > -1e-12) and np.all(out["normal_force"][free] == 0.0)
    for tr in plan.transitions:
        i = int(np.flatnonzero(plan.gridpoints == tr.s)[0])
        if tr.rest:
            assert plan.sd[i] == 0.0
        else:
            assert tr.tangent
    assert abs(plan.transitions[0].impulse) <= 1e-9 * max(1.0, plan.sd.max())


def outcome(task: Task, n: int):
    try:
        return plan_contour(task, n)
    except ToppraContactError as exc:
        message = str(exc)
        assert message and "\n" not in message
        return exc


@SETTINGS
@given(scenarios())
def test_random_sigma_task_plans_within_limits_or_fails_clearly(sc):
    result = outcome(sc.task, sc.gridpoints)
    kind = None if not isinstance(result, ToppraContactError) else type(result)
    event("a plan" if kind is None else kind.__name__)
    verdict = expected(sc)
    assert kind in verdict.allowed, (kind, verdict.allowed, str(result))
    if kind is None:
        check_plan(sc, result)
        if verdict.x_lp is not None:
            gap = result.tf / duration(result.gridpoints, verdict.x_lp) - 1.0
            event(f"tf gap to the LP: {'below' if gap < 0 else 'above'} 1e{math.ceil(math.log10(max(abs(gap), 1e-12)))}")
            assert abs(gap) <= LP_RTOL


@settings(SETTINGS, max_examples=20)
@given(scenarios(), st.sampled_from([0, 1]), st.floats(0.01, 1.0))
def test_raising_a_torque_limit_never_makes_the_plan_longer(sc, joint, raise_by):
    assume(expected(sc).allowed == {None})
    plan = outcome(sc.task, sc.gridpoints)
    assert not isinstance(plan, ToppraContactError), str(plan)
    limit = sc.task.torque_limit.copy()
    limit[joint] *= 1.0 + raise_by
    raised = outcome(replace_task(sc.task, torque_limit=limit), sc.gridpoints)
    assert not isinstance(raised, ToppraContactError), str(raised)  # more torque cannot make a task infeasible
    assert raised.tf <= plan.tf * (1.0 + MONOTONE_RTOL)


def test_oracle_sees_both_outcomes():
    """The oracles are not vacuous: the paper's Case 1 plans; at 1.3 N its arc cannot be held; cw it passes
    theta = -pi/2 where exactly 1 N is held, the boundary."""
    theta1, theta2 = math.atan2(1.0173 - 1.5, 0.1303), math.atan2(1.1654 - 1.5, 0.3716)
    sc = Scenario(BASE, theta1, theta2, 200)
    assert expected(sc).allowed == {None}
    assert least_held_force(sc) == pytest.approx(1.22606, abs=1e-5)
    assert expected(replace(sc, task=replace_task(BASE, normal_force=1.3))).allowed == {DynamicsError}
    assert DynamicsError in expected(replace(sc, task=replace_task(BASE, direction="cw"), theta2=theta2 - 2 * math.pi)).allowed


def test_lp_oracle_finds_the_task_that_cannot_slow_down():
    """Found by these tests: tau = (1, 2), 1.5 N on a unit circle, leaving it tangentially at theta = 2.785.

    From theta = 2.30 on, holding 1.5 N needs T_x = 1.5 |cos theta| > 1 unless the tool accelerates
    forward, so it gathers speed it cannot carry round the exit's turn: holdable at rest everywhere,
    yet infeasible. The LP says so, and the planner's error names the place.
    """
    task = replace_task(
        BASE, torque_limit=np.array([1.0, 2.0]), surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0),
        start=np.array([1.08060461, 1.68294197, 0.0]), entry=np.array([0.54030231, 0.84147098, 0.0]),
        exit=np.array([-0.93723063, 0.34871013, 0.0]), end=np.array([-0.83229367, 1.81859485, 0.0]),
        normal_force=1.5, direction="ccw", approach="quadratic",
    )
    sc = Scenario(task, 1.0, math.atan2(0.34871013, -0.93723063), 100)
    assert least_held_force(sc) > 1.5 and lp_optimum(sc) is None
    with pytest.raises(DynamicsError, match=r"no speed carries the tool on from the grid interval \[2\.6"):
        plan_contour(task, 100)
