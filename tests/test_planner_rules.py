"""The planner's own rules, each against the number it must give: where a breakpoint becomes a rest point
(KINK_TOLERANCE), how each stage's time sums over the pieces, which limits an error is blamed on.

Fast (SIGMA on 100 to 300 gridpoints, each test planning its own task): in the mutation-testing subset
(docs/development.md), where mutmut runs for each mutant only the tests during which its function ran.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import types
import warnings

import numpy as np
import pinocchio as pin
import pytest
from toppra.algorithm.algorithm import ParameterizationReturnCode

from toppra_contact import Cylinder, DynamicsError, JointPath, SolverError, contour_path, load_task, plan_contour, plan_path
from toppra_contact.analysis.checks import check_plan
from toppra_contact.constraints.forces import ContactLaw, ForceBand, ForceTable, ramped
from toppra_contact.constraints.process import ToolSpeed, Touchdown
from toppra_contact.planning import planner
from toppra_contact.planning.planner import KINK_TOLERANCE
from toppra_contact.planning.third_order import INNER_GRIDPOINTS

from .conftest import SIGMA, replace_contact, replace_task


class _Kinked:
    """A joint path whose B = Q' is ``scale`` times the real one, plus a jump of norm ``jump`` on the right
    of every breakpoint (a unit vector along the first joint): |B(s-)| = ``scale`` on SIGMA, where |B| = |P'| = 1."""

    def __init__(self, joint, scale: float, jump: float) -> None:
        self.joint, self.scale, self.jump = joint, scale, jump

    def evaluate(self, s, side: str = "right"):
        samples = self.joint.evaluate(s, side)
        B = samples.B * self.scale
        if side == "right":
            B = B + self.jump * np.eye(B.shape[1])[0]
        return dataclasses.replace(samples, B=B)


@pytest.mark.parametrize("scale, jump, rest", [
    (1.0, 1.5 * KINK_TOLERANCE, True),   # above 1e-8 x max(1, |B|) = 1e-8
    (1.0, 0.5 * KINK_TOLERANCE, False),
    (3.0, 2.0 * KINK_TOLERANCE, False),  # below 1e-8 x |B| = 3e-8: relative where |B| > 1
    (3.0, 4.0 * KINK_TOLERANCE, True),
])
def test_a_breakpoint_is_a_rest_point_where_b_jumps_beyond_the_tolerance(case2_task, scale, jump, rest):
    """Case 2's entry and exit are tangent and C^1 (B continuous to rounding): with a jump added to B on
    their right, each is a rest point exactly when the jump exceeds KINK_TOLERANCE x max(1, |B(s-)|)."""
    joint = plan_contour(case2_task, 100).joint_path
    exact = planner._transitions(joint, joint.cartesian)
    assert [tr.rest for tr in exact] == [False, False] and all(tr.tangent for tr in exact)
    for tr in planner._transitions(_Kinked(joint, scale, jump), joint.cartesian):
        assert tr.rest is rest and tr.tangent


STAGES = ("path", "inverse_kinematics", "constraints", "solve", "checks")


class _Clock:
    """A perf_counter that reads 1 s later each time it is read."""

    def __init__(self) -> None:
        self.reads = itertools.count()

    def __call__(self) -> float:
        return float(next(self.reads))


def _ticked(monkeypatch, task, gridpoints: int):
    """``task`` planned with the planner's clock ticking 1 s a read (IK keeps the real clock, milliseconds here)."""
    monkeypatch.setattr(planner, "time", types.SimpleNamespace(perf_counter=_Clock()))
    return plan_contour(task, gridpoints)


def _band(lo: float, hi: float) -> ForceBand:
    return ForceBand(ForceTable.constant(lo), ForceTable.constant(hi))


def test_each_stage_sums_over_the_pieces(case1_task, monkeypatch):
    """Case 1 has three rest-to-rest pieces (Theorem 4.1), one TOPP-RA solve each. With a clock that ticks
    1 s a read, a solve, read just before and just after, takes one tick: "solve" is 3 s, one per piece.
    The rows' evaluation and the checks take at least one tick a piece each, less the IK samples moved to
    "inverse_kinematics" (on the real clock): at least 3 s less that."""
    plan = _ticked(monkeypatch, case1_task, 300)
    assert len(plan.subproblems) == 3
    timings = plan.timings
    assert timings["solve"] == 3.0
    for stage in ("constraints", "checks"):
        assert timings[stage] >= 3.0 - timings["inverse_kinematics"], timings
    assert sum(timings[k] for k in STAGES) <= timings["plan"]


def _slanted_retract(case1_task, slant: float):
    """tests/test_holes.py's retract from (1, sin(slant)) on the unit circle straight out to (2, 0): its y rows
    are 1e-6 of its x rows at a slant of 1e-6, and the retract is solved twice (tiny rows zeroed the second time)."""
    return replace_task(case1_task, surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0), start=np.array([2.0, 0.0, 0.0]),
                        end=np.array([2.0, 0.0, 0.0]), entry=np.array([0.8660254, 0.5, 0.0]),
                        exit=np.array([math.cos(slant), math.sin(slant), 0.0]), normal_force=0.0, direction="cw")


@pytest.mark.parametrize("which", ["band", "retried"])
def test_each_stage_is_a_share_of_the_plans_time(case1_task, which):
    """As tests/test_timings.py for a requested force: each stage >= 0, together within the plan's (real)
    time. A force band has no rest-margin check before TOPP-RA (the diagnosis checks it), so nothing is
    moved from its rows' time to the checks'; a piece solved twice counts both solves' rows and nothing of
    the first's check again."""
    task = (replace_contact(case1_task, normal_force=_band(0.5, 1.0)) if which == "band"
            else _slanted_retract(case1_task, 1e-6))
    plan = plan_contour(task, 300)
    assert all(plan.timings[k] >= 0.0 for k in STAGES), plan.timings
    assert sum(plan.timings[k] for k in STAGES) <= plan.timings["plan"] * (1.0 + 1e-9), plan.timings


def test_a_force_the_torques_cannot_hold_is_blamed_on_them_beside_a_loose_velocity_limit(case1_task):
    """tests/test_diagnose.py's band above what the 1 N m box holds at the entry (at most |n_x| + |n_y| N
    there), now beside joint velocity limits of 100 m/s, far above any speed the torques allow on Case 1:
    the torque rows alone do not plan it either, so the error is the torques' (their diagnosis stands)."""
    task = replace_task(case1_task, velocity_limit=np.array([100.0, 100.0]))
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_contact(task, normal_force=_band(1.3, 1.4)), 300)
    assert str(caught.value).startswith("the torque limits cannot hold the path at s = 0.34633 m, p = [")


#: Case 1's plan on 400 gridpoints reaches |qd| 0.52 and 0.60 m/s and |qdd| 1.0 m/s^2 on its joints: these bind.
INNER_LIMITS = dict(velocity_limit=np.array([0.5, 0.5]), acceleration_limit=np.array([0.8, 0.8]),
                    tool_speed=ToolSpeed(0.15, None), touchdown=Touchdown(0.05, 0.05))


def _heavy_sigma():
    """tests/test_gravity_compensated.py's SIGMA with gravity pulling its y slide (9.81 N, ten times its 1 N
    limit): it plans only if every stage bounds the command tau - g, not tau. Its Case 1 path, and the law
    with the force ramped over a fifth of the arc at each end (a torque-rate limit asks for a continuous command)."""
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    robot.model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0, 0.0, 0.0, 0.0]))
    robot.data = robot.model.createData()
    path = contour_path(task.surface, task.start, task.entry, task.exit, task.end, "line", "ccw")
    s1, s2 = path.contact_intervals[0]
    return task, JointPath(robot, path), [ContactLaw.along(ramped(task.normal_force, 0.2), s1, s2)]


def test_the_third_order_plan_starts_from_plan_paths_own_plan_of_its_limits():
    """With a jerk or torque-rate limit, plan_path first plans TOPP-RA with the same lower-order limits on
    INNER_GRIDPOINTS (docs: "after a TOPP-RA plan with the same lower-order limits"): that plan is the one
    plan_path gives for those arguments without the third-order limits, each of which binds here. The
    third-order plan keeps the limits it was given, on the gridpoints asked for, and bounds the command."""
    task, joint, law = _heavy_sigma()
    jerk, rate = np.array([20.0, 20.0]), np.array([50.0, 50.0])
    calls = []
    plan = plan_path(joint, task.torque_limit, law, 300, jerk_limit=jerk, torque_rate_limit=rate,
                     gravity_compensated=True, progress=lambda done, total: calls.append((done, total)), **INNER_LIMITS)
    direct = plan_path(joint, task.torque_limit, law, INNER_GRIDPOINTS, gravity_compensated=True, **INNER_LIMITS)
    np.testing.assert_array_equal(plan.second_order.gridpoints, direct.gridpoints)
    np.testing.assert_allclose(plan.second_order.sd, direct.sd, rtol=1e-12, atol=1e-15)
    for name in INNER_LIMITS:  # each limit binds: without it the plan is faster
        loose = plan_path(joint, task.torque_limit, law, INNER_GRIDPOINTS, gravity_compensated=True,
                          **{k: v for k, v in INNER_LIMITS.items() if k != name})
        assert loose.tf < direct.tf * (1.0 - 1e-6), name
    # the progress is the inner plan's, told to the end (INNER_GRIDPOINTS of INNER_GRIDPOINTS)
    assert calls and calls[-1] == (INNER_GRIDPOINTS, INNER_GRIDPOINTS)
    assert plan.gridpoints.size == 300 and plan.gravity_compensated
    np.testing.assert_array_equal(plan.jerk_limit, jerk)
    np.testing.assert_array_equal(plan.torque_rate_limit, rate)
    assert check_plan(plan)["max_torque_ratio"] <= 1.0 + 1e-6  # of the command: tau itself carries 9.81 N on y
    assert plan.tf >= direct.tf * (1.0 - 1e-9)  # the third-order limits only add to TOPP-RA's bound


def _unit_circle_task(case1_task, force):
    """tests/test_diagnose.py's (and tests/test_properties.py's) case: ``force`` on the unit circle from 1 rad to
    the exit at 2.785 rad, with T_x <= 1 and T_y <= 2 N; tangent blends, so one piece from start to end."""
    return replace_task(
        case1_task, torque_limit=np.array([1.0, 2.0]), surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0),
        start=np.array([1.08060461, 1.68294197, 0.0]), entry=np.array([0.54030231, 0.84147098, 0.0]),
        exit=EXIT, end=np.array([-0.83229367, 1.81859485, 0.0]), normal_force=force, direction="ccw",
        approach="quadratic",
    )


EXIT = np.array([-0.93723063, 0.34871013, 0.0])
#: At rest at angle theta on the circle, T = u sdd - f n with sdd free fits the box |T_x| <= 1, |T_y| <= 2 for
#: f up to |n_x| + 2 |n_y| (tests/test_diagnose.py's b (|n_x| + |n_y|) for a box of b); that is least at the exit
#: on this arc (it peaks at tan theta = -2 in between), 1.635 N. With the torques at (1 - m) of the box, m of
#: the range is left: m = 1 - f / (|n_x| + 2 |n_y|).
HELD_AT_EXIT = abs(EXIT[0]) + 2.0 * abs(EXIT[1])


@pytest.mark.parametrize("scale", [1.0, 1e10])
def test_a_band_held_at_rest_but_not_carried_on_names_the_interval(case1_task, scale):
    """The band [1.5, 1.6] N on tests/test_diagnose.py's unit circle, where 1.5 N cannot be carried on: held at
    rest everywhere (1.5 < 1.635 N), it passes the band's rest checks (it can set off and come to rest), and
    the error names the interval. The rows are linear in the force and the torque limits together: both
    times 1e10 (path accelerations 1e10 times the first's at rest) it fails on the same interval."""
    task = replace_task(_unit_circle_task(case1_task, _band(1.5 * scale, 1.6 * scale)),
                        torque_limit=np.array([1.0, 2.0]) * scale)
    with pytest.raises(DynamicsError) as caught:
        plan_contour(task, 100)
    text = str(caught.value)
    assert text.startswith("no speed carries the tool on from the grid interval [")
    assert "though the tool can be held at rest everywhere" in text and "tightest spot" not in text
    p = np.array([float(v) for v in text.split("(p = [")[1].split("]")[0].split(",")])
    assert np.linalg.norm(p[:2]) == pytest.approx(1.0, abs=1e-6)
    reference = str(caught.value) if scale == 1.0 else _band_error(case1_task)
    assert text.split(" to the end")[0] == reference.split(" to the end")[0]


def _band_error(case1_task) -> str:
    with pytest.raises(DynamicsError) as caught:
        plan_contour(_unit_circle_task(case1_task, _band(1.5, 1.6)), 100)
    return str(caught.value)


@pytest.mark.parametrize("spare", [5e-4, 2e-3])
def test_a_force_held_with_little_to_spare_names_the_tightest_spot(case1_task, spare):
    """A requested force of (1 - spare) x 1.635 N: held at rest everywhere, with ``spare`` of the range left at
    the exit, and more than 1.5 N, which cannot be carried on. Within 1e-3 of the box the error adds where
    the tool is held tightest and how much is left (the closed form above); at 2e-3 it does not. With so
    little room the rows of two neighbouring gridpoints (interpolation: x_i+1 = x_i + 2 delta u) leave no
    speed at all at a gridpoint before the exit: the error says the torques cannot be kept there."""
    f = (1.0 - spare) * HELD_AT_EXIT
    task = _unit_circle_task(case1_task, f)
    with pytest.raises(DynamicsError) as caught:
        plan_contour(task, 100)
    text = str(caught.value)
    assert text.startswith("no speed keeps the torques within their limits on the grid interval [")
    a, b = (float(v) for v in text.split("interval [")[1].split("]")[0].split(", "))
    grid = plan_contour(replace_task(task, normal_force=1.0), 100).gridpoints  # the same path and grid
    k = int(np.argmin(np.abs(grid - a)))
    assert a == pytest.approx(grid[k], abs=1e-5) and b == pytest.approx(grid[k + 1], abs=1e-5)
    if spare > 1e-3:
        assert "tightest spot" not in text
        return
    tight = text.split(" The tightest spot is holding the tool at rest at s = ")[1]
    p = np.array([float(v) for v in tight.split("p = [")[1].split("]")[0].split(",")])
    assert np.linalg.norm(p - EXIT) < 1e-6
    left = float(tight.split("m, with ")[1].split(" of a joint's")[0])
    assert left == pytest.approx(1.0 - f / HELD_AT_EXIT, rel=0.05)  # printed to 2 digits
    assert text.endswith("below what toppra's fixed margin (1e-8 on sd^2 per step) resolves.")


def test_the_controllable_sets_are_in_squared_speeds(case1_task):
    """Case 1 with torque limits of 100 N: speeds 10 times the paper's, so the instances' time unit x_ref
    (constraints/scaling.py) is about 100 m^2/s^2, not 1. Each piece's controllable sets K, in physical
    units, hold TOPP-RA's x = sd^2 and lie within the feasible sets; the greedy forward pass rides K's upper
    bound (x_i+1 is the largest reachable in K_i+1), so the largest x / K_hi is 1 to toppra's margins."""
    plan = plan_contour(replace_task(case1_task, torque_limit=np.array([100.0, 100.0])), 300)
    for sub in plan.subproblems:
        assert sub.x_ref > 50.0
        K, X, x = sub.controllable, sub.feasible_sets(), sub.sd**2
        assert np.all(x <= K[:, 1] * (1.0 + 1e-9) + 1e-12) and np.all(K[:, 1] <= X[:, 1] * (1.0 + 1e-9) + 1e-12)
        assert np.max(x / np.where(K[:, 1] > 0.0, K[:, 1], np.inf)) == pytest.approx(1.0, abs=1e-6)


def test_the_other_limits_error_names_the_whole_piece(case2_task):
    """tests/test_diagnose.py's Case 2 with joint velocity limits of 1e-20 m/s, blamed on the other limits:
    the plan the torque rows alone leave is of the whole piece, Case 2 being one (tangent, C^1), from 0 to
    the end of the path (the grid's last point in a plan without the limit)."""
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_task(case2_task, velocity_limit=np.array([1e-20, 1e-20])), 100)
    text = str(caught.value)
    a, b = (float(v) for v in text.split("leave a plan of [")[1].split("]")[0].split(", "))
    assert a == 0.0 and b == pytest.approx(plan_contour(case2_task, 100).gridpoints[-1], abs=1e-5)


def test_an_interval_crossed_at_zero_speed_is_an_error_not_an_infinite_time(case1_task, monkeypatch):
    """A TOPP-RA solution with sd = 0 at two neighbouring gridpoints would cross that interval in infinite
    time (dt = 2 ds / (sd_i + sd_i+1)). No task of the suite makes one any more (a cap that small fails
    first in constraints/process.py), so the contact piece's solution is stalled by hand on the interval
    [g_k, g_k+1] in its middle: the plan is refused with that interval and the tool's point at g_k, and
    the division by zero that found it does not warn."""
    real = planner._solve
    stalled = {}

    def stall(constraint, others, path, grid, timings, progress=None):
        sub = real(constraint, others, path, grid, timings, progress)
        if grid[0] == path.cartesian.contact_intervals[0][0]:  # the contact piece, from the entry (a rest point)
            k = grid.size // 2
            sd = sub.sd.copy()
            sd[k : k + 2] = 0.0
            stalled["interval"] = (float(grid[k]), float(grid[k + 1]))
            stalled["p"] = path.cartesian.evaluate([grid[k]], 0, "right")[0]
            return dataclasses.replace(sub, sd=sd)
        return sub

    monkeypatch.setattr(planner, "_solve", stall)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(SolverError) as caught:
            plan_contour(case1_task, 300)
    text = str(caught.value)
    a, b = (float(v) for v in text.split("speed is zero on [")[1].split("]")[0].split(", "))
    assert (a, b) == pytest.approx(stalled["interval"], abs=1e-5)
    p = np.array([float(v) for v in text.split("(p = [")[1].split("]")[0].split(",")])
    np.testing.assert_allclose(p, stalled["p"], atol=1e-6)
    assert text.startswith("the plan would take forever: ")
    assert "check the velocity and acceleration limits" in text


#: A unit circle about (0.5, 0): at 120 degrees (plus 1e-9 rad) its point is x = -8.7e-10, y = sqrt(3) / 2, and
#: its normal n = (-1/2, sqrt(3)/2). At rest there the 1 N box holds at most |n_x| + |n_y| = 1.366 N, and
#: from 1 / max(|n_x|, |n_y|) = 1.155 N on only while braking (tests/test_diagnose.py's closed forms).
OFF_CENTER, AT_120 = np.array([0.5, 0.0, 0.0]), 2.0 * math.pi / 3.0 + 1e-9


def _on_off_center(theta: float, radius: float = 1.0) -> np.ndarray:
    return OFF_CENTER + radius * np.array([math.cos(theta), math.sin(theta), 0.0])


@pytest.mark.parametrize("lower, start", [(1.4, "the torque limits cannot hold the path at s = 0.3 m, p = "),
                                          (1.25, "the tool cannot set off forwards from rest at s = 0.3 m, p = ")])
def test_a_point_just_left_of_zero_is_printed_as_0(case1_task, lower, start):
    """A contact from 120 degrees on that circle, reached by a 0.3 m radial line and so at rest there: a band
    from 1.4 N cannot be held at the entry, one from 1.25 N cannot set off from it. The entry's x of -8.7e-10
    m is printed to the micrometre as 0.0, not -0.0."""
    task = replace_task(case1_task, torque_limit=np.array([1.0, 1.0]), surface=Cylinder(OFF_CENTER, [0, 0, 1], 1.0),
                        start=_on_off_center(AT_120, 1.3), entry=_on_off_center(AT_120),
                        exit=_on_off_center(AT_120 + 0.5), end=_on_off_center(AT_120 + 0.5, 1.3),
                        normal_force=_band(lower, 1.5), direction="ccw", approach="line")
    with pytest.raises(DynamicsError) as caught:
        plan_contour(task, 100)
    text = str(caught.value)
    assert text.startswith(start + f"[0.0, {math.sqrt(3.0) / 2.0:.6f}, 0.0] m"), text
    if lower == 1.4:
        held = float(text.split("at most ")[1].split(" N")[0])
        assert held == pytest.approx(0.5 + math.sqrt(3.0) / 2.0, rel=1e-5)


def _failing_contact_piece(real):
    """``toppra_instance`` whose instances of the contact piece with more than the torque rows fail as toppra
    can where the sets say a speed exists: no solution, ErrUnknown, the controllable sets intact."""

    def make(constraints, path, grid):
        instance = real(constraints, path, grid)
        if len(constraints) > 1 and grid[0] == path.cartesian.contact_intervals[0][0]:
            solve = instance.compute_parameterization

            def failed(sd_start, sd_end, return_data=False):
                K = solve(sd_start, sd_end, return_data=True)[3]
                instance.problem_data.return_code = ParameterizationReturnCode.ErrUnknown
                return None, None, None, K

            instance.compute_parameterization = failed
        return instance

    return make


def test_toppra_failing_where_the_sets_allow_a_speed_is_a_solver_error(case1_task, monkeypatch):
    """Case 1 beside velocity limits of 100 m/s, its contact piece's TOPP-RA made to fail (as it can
    numerically) with every feasible and controllable set non-empty: nothing to blame on the torques or on
    the other limits (the torque rows alone plan it), so a SolverError names the piece, from entry to exit,
    its gridpoint count and toppra's return code, and suggests another count."""
    task = replace_task(case1_task, velocity_limit=np.array([100.0, 100.0]))
    grid = plan_contour(task, 300).gridpoints
    monkeypatch.setattr(planner, "toppra_instance", _failing_contact_piece(planner.toppra_instance))
    with pytest.raises(SolverError) as caught:
        plan_contour(task, 300)
    s1, s2 = plan_contour(case1_task, 50).joint_path.cartesian.contact_intervals[0]
    count = int(np.count_nonzero((grid >= s1) & (grid <= s2)))
    assert str(caught.value) == (
        f"TOPP-RA found no parameterization of [{s1:.6g}, {s2:.6g}] m with {count} gridpoints (ErrUnknown): "
        "try another gridpoint count."
    )


def test_the_gridpoints_with_no_speed_and_the_interval_named():
    """_empty_sets and _stuck_at on sets written out (six gridpoints, five intervals): a feasible set
    [lo, hi] of x = sd^2 is empty where hi < 0 or NaN, not where it is {0} (rest is a speed); the interval
    named is the first with an empty feasible set, else the last whose controllable set is empty (NaN rows),
    never past the last interval, and none if no set is empty."""
    X = np.array([[0.0, 1.0], [0.0, 0.0], [np.nan, np.nan], [0.0, 2.0], [0.0, -1e-12], [0.0, 0.0]])
    np.testing.assert_array_equal(planner._empty_sets(types.SimpleNamespace(feasible_sets=lambda: X)), [2, 4])
    grid, nan = np.linspace(0.0, 1.0, 6), [np.nan, np.nan]

    def stuck(empty, uncontrollable):
        K = np.array([nan if k in uncontrollable else [0.0, 1.0] for k in range(6)])
        return planner._stuck_at(types.SimpleNamespace(controllable=K, gridpoints=grid), np.array(empty, int))

    assert stuck([2, 4], [0, 1, 2, 4]) == 2
    assert stuck([], [0, 1]) == 1
    assert stuck([], [0, 1, 2, 3, 4, 5]) == 4  # the last gridpoint's set: the last interval, [0.8, 1]
    assert stuck([5], [0, 1, 2, 3, 4, 5]) == 4
    assert stuck([], []) is None
