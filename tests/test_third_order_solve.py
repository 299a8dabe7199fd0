"""The third-order planner end to end on small grids (planning/third_order.py), against closed forms.

SIGMA (M = I) on Case 1's straight approach and retract, rest to rest: under a jerk limit J per axis
the minimum time is the S-curve's (tests/test_third_order.py's :func:`s_curve_time`, |s''| <= 1/|a1|,
|s'''| <= J/|a1|). The plan is feasible and continuous, so it never beats it; on 60 gridpoints it is
within 0.6 % of it (measured 0.3 to 0.4 %; 1.3 to 1.5 % on 30). The torque-rate limit R is a jerk
limit R on SIGMA (the forces' rate is (a1, a3) s'''), with the contact force ramped. The command's
continuity rule (a force that steps on or off, a holding torque that steps at a breakpoint) and the
planner's small pieces (the rest points where Q'' jumps, the grid's marks, the snapped breakpoints,
the start from TOPP-RA's speeds, the caps, the coarse plan carried to a finer grid) are checked on
their own definitions.

Written for the mutants of third_order.py and third_order_program.py (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import dataclasses
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact import DynamicsError, load_task, plan_contour
from toppra_contact.constraints.forces import law_kinks
from toppra_contact.planning import third_order
from toppra_contact.planning.rest_map import RestMap
from toppra_contact.planning.third_order_plan import ThirdOrderPlan
from toppra_contact.planning.third_order_program import local_law

from .conftest import SIGMA, replace_contact
from .test_third_order import _line, s_curve_time

#: The plan on 60 gridpoints against the S-curve: measured 0.30 % (approach) and 0.38 % (retract).
COARSE_ERROR = 6e-3
JERK = 5.0


@pytest.fixture(scope="module")
def case1():
    return load_task(SIGMA / "case1.toml")


@pytest.fixture(scope="module")
def jerk_plan(case1):
    return plan_contour(dataclasses.replace(case1, jerk_limit=np.array([JERK, JERK])), 60)


@pytest.mark.parametrize("which", ["approach", "retract"])
def test_a_jerk_limited_line_is_the_s_curve(case1, jerk_plan, which):
    length, share = _line(case1, which)
    expected = s_curve_time(length, 1.0 / share, JERK / share)
    got = jerk_plan.durations[which]
    assert expected <= got <= expected * (1.0 + COARSE_ERROR)


def test_the_jerk_limited_plan_keeps_its_limits_and_stops_to_third_order(jerk_plan):
    from toppra_contact.analysis.checks import check_plan, failed_checks

    plan = jerk_plan
    assert isinstance(plan, ThirdOrderPlan) and plan.jerk_limit.tolist() == [JERK, JERK] and plan.torque_rate_limit is None
    checks = check_plan(plan)
    assert not failed_checks(checks)
    assert checks["max_jerk_ratio"] == pytest.approx(1.0, abs=1e-5)
    assert plan.gridpoints.size == 60 and plan.gridpoints[0] == 0.0
    breaks = plan.joint_path.cartesian.breakpoints
    assert np.isin(breaks, plan.gridpoints).all()  # every breakpoint on the grid, exactly
    assert [tr.rest for tr in plan.transitions] == [True, True]
    for t in (plan.t_entry, plan.t_exit):
        for side in ("left", "right"):
            state = plan.at(t, side)
            assert np.abs(state["qd"]).max() < 1e-9 and np.abs(state["qdd"]).max() < 1e-9
    assert len(plan.solver) == 3 and plan.coarse_solver == []  # three rest-to-rest pieces, one grid
    assert plan.second_order is not None and plan.second_order.gridpoints.size == third_order.INNER_GRIDPOINTS
    assert plan.solve_seconds == pytest.approx(sum(p.seconds + p.setup_seconds for p in plan.solver))
    # the third-order stage's wall time holds its programs' and lies within plan_contour's own
    assert 0.0 < plan.solve_seconds <= plan.timings["third_order"] <= plan.timings["plan"] and "solve" in plan.timings
    # docs/usage.md's timings: each stage a share of the plan, none negative (the fine samples' IK is IK's)
    stages = {k: v for k, v in plan.timings.items() if k != "plan"}
    assert set(stages) == {"path", "inverse_kinematics", "constraints", "solve", "checks", "third_order"}
    assert min(stages.values()) >= 0.0 and sum(stages.values()) <= plan.timings["plan"] * (1.0 + 1e-9), plan.timings
    assert plan.laws is plan.second_order.laws and plan.gravity_compensated is False
    np.testing.assert_allclose(plan.sd[[0, -1]], 0.0, atol=1e-12)
    # the first piece's s(xi) starts at the path's start, the last one's ends at its end, and so does the motion
    assert plan.law.maps[0].s_a == breaks[0] and plan.law.maps[-1].s_b == breaks[-1]
    np.testing.assert_allclose(plan.at(np.array([0.0, plan.t_grid[-1]]))["s"], breaks[[0, -1]], rtol=0.0, atol=1e-12)
    # sd at each gridpoint is the law's s'(xi) sqrt(x) there (rest_map.py: sd = s' xi', x = xi'^2): at the start
    # of the interval after it, and at the end of the one before (x_i+1 = x(1), the program's tie)
    n = plan.gridpoints.size
    _, s_start, sd_start, _, _ = plan.path_states(np.arange(n - 1), np.zeros(n - 1))
    _, _, sd_end, _, _ = plan.path_states(np.arange(n - 1), np.ones(n - 1))
    np.testing.assert_array_equal(s_start, plan.gridpoints[:-1])
    np.testing.assert_allclose(plan.sd[:-1], sd_start, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(plan.sd[1:], sd_end, rtol=0.0, atol=1e-9)
    assert plan.gridpoints[plan.sd == 0.0].tolist() == breaks.tolist()  # it stands still at its four rests only
    # Case 1's lines meet the circle at an angle (not tangent); each entry is a rest, so the impulse (3.2) of its
    # speed is 0: the same transitions as TOPP-RA's plan
    expected = [(breaks[1], False, 0.0), (breaks[2], False, 0.0)]
    assert [(tr.s, tr.tangent, tr.impulse) for tr in plan.second_order.transitions] == expected
    assert [(tr.s, tr.tangent, tr.impulse) for tr in plan.transitions] == expected


@pytest.mark.parametrize("limit", ["jerk", "torque_rate"])
def test_a_coarse_plan_places_and_starts_the_fine_grid(case1, monkeypatch, limit):
    """With the coarse grid below the count (no gridpoints asked: DEFAULT_GRIDPOINTS, set to 60 here), the
    coarse plan's times place the fine grid, which is then solved from it: the fine plan is the S-curve as
    closely and keeps its limit (jerk, or the torque rate with the force ramped) on dense samples; the coarse
    one is kept. COARSE_GRIDPOINTS is set below the coarse grid's floor of three gridpoints a mark
    (plan_third_order), which then sets it."""
    monkeypatch.setattr(third_order, "COARSE_GRIDPOINTS", 20)
    monkeypatch.setattr(third_order, "DEFAULT_GRIDPOINTS", 60)
    if limit == "jerk":
        task = dataclasses.replace(case1, jerk_limit=np.array([JERK, JERK]))
    else:
        task = replace_contact(dataclasses.replace(case1, torque_rate_limit=np.array([JERK, JERK])), ramp=0.02)
    assert task.gridpoints is None
    plan = plan_contour(task)
    breaks = plan.joint_path.cartesian.breakpoints
    marks = third_order._marks(plan.law.maps, np.union1d(breaks, law_kinks(plan.laws)))
    # the pieces' four ends and six ramp joints; with the force ramped, its two kinks inside the contact piece
    assert marks.size == (10 if limit == "jerk" else 12)
    assert len(plan.coarse_solver) == 3 and sum(p.xi.size - 1 for p in plan.coarse_solver) == 3 * marks.size - 1
    assert sum(p.xi.size - 1 for p in plan.solver) == 59 and plan.gridpoints.size == 60
    for which in ("approach", "retract"):  # free lines: on SIGMA (M = I) the torque rate is the jerk there
        length, share = _line(case1, which)
        expected = s_curve_time(length, 1.0 / share, JERK / share)
        assert expected <= plan.durations[which] <= expected * (1.0 + COARSE_ERROR)
    samples = plan.sample()
    assert np.abs(samples["qddd" if limit == "jerk" else "tau_rate"]).max() / JERK <= 1.0 + 1e-4  # measured 1e-5, 2.8e-5
    assert np.isin(plan.joint_path.cartesian.breakpoints, plan.gridpoints).all()
    # the fine grid is evenly spaced, between the marks (all on it), in F = 0.3 xi / xi_f + 0.7 t_c(xi) / t_c,f:
    # a blend of xi and the coarse plan's time t_c (linear in xi between its gridpoints: the density is constant
    # on each coarse interval, grid.py's make_gridpoints)
    assert third_order.UNIFORM_SHARE == 0.3 and third_order.TIME_SHARE == 0.7
    xi_c = np.concatenate([plan.coarse_solver[0].xi] + [p.xi[1:] for p in plan.coarse_solver[1:]])
    t_c = np.concatenate([[0.0], np.cumsum(np.concatenate([p.law().durations() for p in plan.coarse_solver]))])
    xi = np.concatenate([plan.solver[0].xi] + [p.xi[1:] for p in plan.solver[1:]])
    F = 0.3 * (xi - xi_c[0]) / (xi_c[-1] - xi_c[0]) + 0.7 * np.interp(xi, xi_c, t_c) / t_c[-1]
    at_marks = np.flatnonzero(np.isin(xi, marks))
    assert at_marks.size == marks.size
    for a, b in zip(at_marks[:-1], at_marks[1:]):
        step = np.diff(F[a : b + 1])
        np.testing.assert_allclose(step, step.mean(), rtol=1e-9)  # measured 3e-14
    # and started from the coarse plan carried to it: each law's time shape c is that start's
    # (solve_piece: c follows the start's time fractions)
    for fine, coarse in zip(plan.solver, plan.coarse_solver):
        start = np.concatenate(third_order._interpolated(coarse, fine.xi))
        np.testing.assert_allclose(fine.shape, local_law(fine.xi, start, np.zeros(fine.xi.size - 1)).time_shape(),
                                   rtol=1e-12, atol=1e-15)


def test_a_torque_rate_limited_line_is_the_s_curve_of_the_rate(case1):
    rate = 5.0
    task = replace_contact(dataclasses.replace(case1, torque_rate_limit=np.array([rate, rate])), ramp=0.02)
    plan = plan_contour(task, 60)
    assert plan.jerk_limit is None and plan.torque_rate_limit.tolist() == [rate, rate]  # the limit it keeps
    length, share = _line(case1, "approach")
    expected = s_curve_time(length, 1.0 / share, rate / share)
    assert expected <= plan.durations["approach"] <= expected * (1.0 + COARSE_ERROR)
    samples = plan.sample()
    assert np.abs(samples["tau_rate"]).max() / rate <= 1.0 + 1e-4  # measured 2.7e-5 beyond it between the nodes
    step = np.abs(np.diff(samples["tau"], axis=0)).max(axis=1)
    assert np.all(step <= rate * np.diff(samples["t"]) * (1.0 + 1e-4) + 1e-12)  # no step: the command is continuous


def test_a_force_that_steps_on_or_off_is_refused_with_a_torque_rate_limit(case1):
    """The force starts at 1 N at the entry (no ramp): the command would step; at 1e-9 x the smallest rate
    limit (1 s of it) it would not count."""
    with pytest.raises(DynamicsError) as error:
        plan_contour(dataclasses.replace(case1, torque_rate_limit=np.array([5.0, 3.0])), 60)
    s1 = plan_contour(case1, 40).transitions[0].s
    assert str(error.value) == (
        f"[contact]: the normal force starts at 1 N at s = {s1:.6g} m, so the commanded torque would step there, "
        "and [limits] torque_rate asks for a continuous command: give the contact a force ramp ([contact] ramp = a "
        "length in m, over which the force rises from 0 and falls back to 0)")


def test_the_step_rule_names_the_piece_and_its_end(case1):
    """check_continuous_command on a TOPP-RA plan: a force that ends at 4e-9 N passes where the smallest rate
    limit is 4 (the tolerance: 1e-9 x it, N per 1 s), not where it is 3, and the exit is named; two contact
    pieces are numbered."""
    second = plan_contour(replace_contact(case1, ramp=0.02), 40)
    third_order.check_continuous_command(second, np.array([5.0, 3.0]), False)  # ramped: 0 at both ends
    (s1, s2), = second.joint_path.cartesian.contact_intervals
    laws = [dataclasses.replace(second.laws[0], force=lambda s: np.where(np.asarray(s) >= s2, 4e-9, 0.0))]
    tiny = dataclasses.replace(second, laws=laws)
    third_order.check_continuous_command(tiny, np.array([5.0, 4.0]), False)  # 4e-9 N: at 1e-9 x 4, not above
    with pytest.raises(DynamicsError, match=rf"^\[contact\]: the normal force stops at 4e-09 N at s = {s2:.6g} m"):
        third_order.check_continuous_command(tiny, np.array([5.0, 3.0]), False)
    two = plan_contour(load_task(SIGMA / "two_circles.toml"), 40)
    with pytest.raises(DynamicsError, match=r"^contact piece 1: the normal force starts at 1 N"):
        third_order.check_continuous_command(two, np.array([5.0, 5.0]), False)
    ramped = dataclasses.replace(two, laws=[two.laws[0], dataclasses.replace(two.laws[0], force=lambda s: 0.3 + 0 * s)])
    ramped = dataclasses.replace(ramped, laws=[dataclasses.replace(two.laws[0], force=lambda s: 0.0 * s), ramped.laws[1]])
    with pytest.raises(DynamicsError, match=r"^contact piece 2: the normal force starts at 0.3 N"):
        third_order.check_continuous_command(ramped, np.array([5.0, 5.0]), False)


def holding_terms(g: dict, w: dict, f: dict):
    """A stand-in torque constraint whose terms at each side of a breakpoint are written out."""
    return SimpleNamespace(terms=lambda joint, samples, side: SimpleNamespace(
        g=np.array([g[side]]), w=np.array([w[side]]), f_lo=np.array([f[side]])))


def test_a_holding_torque_that_steps_at_a_breakpoint_is_refused(case1):
    """c = g - w f from each side of every interior breakpoint (g left out where the robot adds it itself):
    a step beyond 1e-9 x the rate limit is an error naming the point and the step."""
    second = plan_contour(replace_contact(case1, ramp=0.02), 40)
    b = second.joint_path.cartesian.breakpoints[1]
    same = {"left": [0.0, 2.0], "right": [0.0, 2.0]}
    jump = {"left": [0.0, 2.0], "right": [0.0, 2.5]}
    zero = {"left": [0.0, 0.0], "right": [0.0, 0.0]}
    ones = {"left": 1.0, "right": 1.0}

    def with_terms(g, w, f):
        sub = SimpleNamespace(constraints=[holding_terms(g, w, f)])
        return dataclasses.replace(second, subproblems=[sub])

    third_order.check_continuous_command(with_terms(same, jump, {"left": 0.0, "right": 0.0}), np.array([5.0, 5.0]), False)
    with pytest.raises(DynamicsError) as error:
        third_order.check_continuous_command(with_terms(same, jump, ones), np.array([5.0, 5.0]), False)
    assert str(error.value) == (
        f"at s = {b:.6g} m the torque that holds the tool steps by 0.5 N m (the contact force or its friction changes "
        "direction there), and [limits] torque_rate asks for a continuous command: ramp the force to 0 there, or "
        "round the corner")
    third_order.check_continuous_command(with_terms(jump, zero, ones), np.array([5.0, 5.0]), True)  # g: the robot's
    with pytest.raises(DynamicsError, match="steps by 0.5 N m"):
        third_order.check_continuous_command(with_terms(jump, zero, ones), np.array([5.0, 5.0]), False)
    twice = {"left": 2.0, "right": 2.0}  # the step is w times the force: 0.5 x 2 N
    with pytest.raises(DynamicsError, match="steps by 1 N m"):
        third_order.check_continuous_command(with_terms(same, jump, twice), np.array([5.0, 5.0]), False)
    last = second.joint_path.cartesian.breakpoints[-2]  # only at the last interior breakpoint

    def at_last(joint, samples, side):
        step = side == "right" and samples.s[0] == last
        return SimpleNamespace(g=np.array([[0.0, 2.5 if step else 2.0]]), w=np.zeros((1, 2)), f_lo=np.ones(1))

    with pytest.raises(DynamicsError, match=rf"^at s = {last:.6g} m the torque that holds the tool steps by 0.5 N m"):
        third_order.check_continuous_command(
            dataclasses.replace(second, subproblems=[SimpleNamespace(constraints=[SimpleNamespace(terms=at_last)])]),
            np.array([5.0, 5.0]), False)
    small = {"left": [0.0, 2.0], "right": [0.0, 2.0 + 4e-9]}
    third_order.check_continuous_command(with_terms(small, zero, ones), np.array([5.0, 5.0]), False)
    with pytest.raises(DynamicsError, match="steps by 4e-09 N m"):
        third_order.check_continuous_command(with_terms(small, zero, ones), np.array([5.0, 3.0]), False)


def test_curvature_jumps_are_the_breakpoints_where_q_two_primes_jumps(case1):
    """Case 1's lines meet the circle at an angle: Bbar jumps at both ends of the arc (0 on a line, the
    circle's curvature on it); a point inside a piece is not a jump; Case 2's quadratic blends also jump
    (a C^1 blend's touch-down), by less than the circle's 1/r^2 but far above 1e-8."""
    plan = plan_contour(case1, 40)
    breaks = plan.joint_path.cartesian.breakpoints
    inside = 0.5 * (breaks[0] + breaks[1])
    assert third_order.curvature_jumps(plan.joint_path, np.array([breaks[1], inside, breaks[2]])) == [breaks[1], breaks[2]]
    assert all(type(b) is float for b in third_order.curvature_jumps(plan.joint_path, breaks[1:3]))
    straight = plan.joint_path.restrict(breaks[0], breaks[1])
    assert third_order.curvature_jumps(straight, np.array([0.3 * breaks[1]])) == []
    on_arc = 0.5 * (breaks[1] + breaks[2])  # Q'' = the circle's curvature, the same from both sides
    assert third_order.curvature_jumps(plan.joint_path, np.array([on_arc])) == []


def test_a_c1_blends_touch_down_is_a_rest_of_the_third_order_plan():
    """Case 2's quadratic approach meets the circle tangentially (no stop for TOPP-RA) but Q'' jumps there:
    under a jerk limit the plan stops at entry and exit."""
    task = dataclasses.replace(load_task(SIGMA / "case2.toml"), jerk_limit=np.array([JERK, JERK]))
    plan = plan_contour(task, 60)
    assert [tr.rest for tr in plan.second_order.transitions] == [False, False]
    assert [tr.rest for tr in plan.transitions] == [True, True] and len(plan.solver) == 3
    # tangent entries and exits, as TOPP-RA's: no impact (D P' = 0, so the impulse (3.2) is 0 at any speed)
    assert [tr.tangent for tr in plan.transitions] == [tr.tangent for tr in plan.second_order.transitions] == [True, True]
    assert all(abs(tr.impulse) <= 1e-12 for tr in plan.transitions)
    for t in (plan.t_entry, plan.t_exit):
        assert np.abs(plan.at(t)["qd"]).max() < 1e-9


def test_the_marks_are_each_pieces_ends_its_breakpoints_in_xi_and_its_ramp_joints():
    maps = [RestMap(0.0, 1.0), RestMap(1.0, 3.0)]
    marks = third_order._marks(maps, np.array([0.0, 0.5, 1.0, 2.0, 3.0]))
    expected = np.unique(np.concatenate([[0.0, 1.0, 3.0], maps[0].inverse(np.array([0.5])), maps[1].inverse(np.array([2.0])),
                                         maps[0].joints, maps[1].joints]))
    np.testing.assert_allclose(marks, expected, rtol=1e-14)
    assert marks.size == 9


def test_snap_puts_a_breakpoint_on_the_gridpoint_within_1e_9_of_it():
    s = np.array([0.0, 0.3 + 5e-10, 0.6 + 2e-9, 1.0])
    got = third_order._snap(s, np.array([0.3, 0.6]))
    assert got.tolist() == [0.0, 0.3, 0.6 + 2e-9, 1.0]
    assert s[1] == 0.3 + 5e-10  # a copy
    big = third_order._snap(np.array([1000.0 + 5e-7, 2000.0]), np.array([1000.0]))  # relative beyond 1
    assert big[0] == 1000.0


def test_split_gives_each_piece_its_gridpoints_ends_included():
    parts = third_order._split([RestMap(0.0, 1.0), RestMap(1.0, 2.0)], np.array([0.0, 0.5, 1.0, 1.5, 2.0]))
    assert [p.tolist() for p in parts] == [[0.0, 0.5, 1.0], [1.0, 1.5, 2.0]]


@pytest.fixture(scope="module")
def second(case1):
    return plan_contour(case1, 200)


def test_the_first_start_is_a_quarter_of_topp_ras_speeds_in_xi(second):
    """x = (s'(t) / s_xi)^2 of TOPP-RA's speeds, clipped to [1e-2, 1] x its largest at the ramp joints (where
    s_xi is 1 / (1 - 0.8 x 0.3)), then a quarter; where s_xi = 0 (the ends) that largest."""
    entry = second.transitions[0].s
    m = RestMap(0.0, entry)
    xi = np.linspace(0.0, entry, 41)
    x = third_order._guess(second, m, xi)
    s, d1, _, _ = m.derivatives(xi)
    sd = np.interp(s, second.gridpoints, second.sd)
    s_j, d1_j, _, _ = m.derivatives(m.joints)
    cap = np.max((np.interp(s_j, second.gridpoints, second.sd) / d1_j) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        expected = 0.25 * np.clip(np.where(d1 > 0, (sd / d1) ** 2, cap), 1e-2 * cap, cap)
    np.testing.assert_allclose(x, expected, rtol=1e-12)
    assert x[0] == x[-1] == 0.25 * cap and x.min() >= 0.25e-2 * cap
    assert d1_j[0] == pytest.approx(1.0 / (1.0 - 0.8 * 0.3), rel=1e-12)


def test_the_cap_is_twice_topp_ras_controllable_set_in_xi(second):
    entry, exit = second.transitions[0].s, second.transitions[-1].s
    m = RestMap(entry, exit)
    xi = np.linspace(entry, exit, 31)
    cap = third_order._cap(second, m, xi)
    bound = np.concatenate([second.subproblems[0].controllable[:, 1]] + [p.controllable[1:, 1] for p in second.subproblems[1:]])
    assert bound.size == second.gridpoints.size
    s, d1, _, _ = m.derivatives(xi)
    inner = slice(1, -1)
    np.testing.assert_allclose(cap[inner], np.maximum(2.0 * np.interp(s, second.gridpoints, bound)[inner] / d1[inner] ** 2, 1e-9),
                               rtol=1e-12)
    assert cap[0] == cap[-1] == np.inf  # s_xi = 0 at a rest: no cap
    assert np.all(cap[inner] >= 1e-9)


def test_a_solved_piece_on_another_grid_keeps_x_u_and_the_bumps_bend(jerk_plan):
    """x and u linearly in xi; each interval's bump at its midpoint, scaled by the square of its length
    against the solved one's (an interval half as long bends a quarter as much)."""
    piece = jerk_plan.solver[0]
    xi = np.linspace(piece.xi[0], piece.xi[-1], 2 * (piece.xi.size - 1) + 1)  # every interval halved (if even)
    x, u, m = third_order._interpolated(piece, xi)
    np.testing.assert_allclose(x, np.interp(xi, piece.xi, piece.x), rtol=1e-14)
    np.testing.assert_allclose(u, np.interp(xi, piece.xi, piece.u), rtol=1e-14)
    mid = 0.5 * (xi[:-1] + xi[1:])
    solved_mid = 0.5 * (piece.xi[:-1] + piece.xi[1:])
    ratio = np.interp(mid, solved_mid, np.diff(piece.xi)) / np.diff(xi)
    np.testing.assert_allclose(m, np.interp(mid, solved_mid, piece.bump) / ratio**2, rtol=1e-12, atol=1e-15)
    same = third_order._interpolated(piece, piece.xi)
    np.testing.assert_allclose(same[2], piece.bump, rtol=1e-12, atol=1e-15)


def test_a_solved_piece_on_an_uneven_grid_scales_each_bump_by_its_own_solved_interval():
    """Solved intervals 0.1, 0.3 and 0.6 long (a hand-made solution): the new grid's interval about xi = 0.7
    lies inside the third, so its bump is that interval's over (0.6 / its length)^2; x and u linearly."""
    from toppra_contact.planning.third_order_program import PieceSolution

    solved_xi = np.array([0.0, 0.1, 0.4, 1.0])
    piece = PieceSolution(RestMap(0.0, 1.0), solved_xi, np.array([1.0, 2.0, 4.0, 3.0]), np.array([0.5, 1.5, -1.0, 0.0]),
                          np.array([0.2, -0.4, 0.9]), np.zeros(3))
    xi = np.array([0.0, 0.05, 0.25, 0.6, 0.8, 1.0])
    x, u, m = third_order._interpolated(piece, xi)
    np.testing.assert_allclose(x, np.interp(xi, solved_xi, piece.x), rtol=1e-14)
    np.testing.assert_allclose(u, np.interp(xi, solved_xi, piece.u), rtol=1e-14)
    mid, solved_mid = 0.5 * (xi[:-1] + xi[1:]), np.array([0.05, 0.25, 0.7])
    expected = np.interp(mid, solved_mid, piece.bump) / (np.interp(mid, solved_mid, [0.1, 0.3, 0.6]) / np.diff(xi)) ** 2
    np.testing.assert_allclose(m, expected, rtol=1e-12)
    assert m[0] == pytest.approx(0.2 * (0.05 / 0.1) ** 2) and m[-1] == pytest.approx(0.9 * (0.2 / 0.6) ** 2)


def test_a_robot_that_adds_gravity_is_planned_on_its_command():
    """SIGMA under gravity (9.81 N on its y slide, tests/test_plan_states.py) with gravity compensated and a
    jerk limit: the torque rows bound the command tau - g = (0, 9.81) N less, not tau itself (which no 1 N box
    holds), so the plan is the weightless one's: the same approach time, its command within 1 N."""
    from toppra_contact import plan_path
    from toppra_contact.constraints.forces import ContactLaw, ForceTable

    from .test_plan_states import G, heavy_sigma

    plans = []
    for gravity in (True, False):
        task, joint, (s1, s2) = heavy_sigma() if gravity else heavy_sigma(0.0)
        law = [ContactLaw.along(ForceTable.constant(0.5), s1, s2)]
        plans.append(plan_path(joint, task.torque_limit, law, gridpoints=60, jerk_limit=np.array([JERK, JERK]),
                               gravity_compensated=gravity))
    heavy, light = plans
    assert heavy.gravity_compensated and heavy.durations["approach"] == pytest.approx(light.durations["approach"], rel=1e-6)
    d = heavy.sample()
    command = heavy.command_torques(d)
    np.testing.assert_allclose(command, d["tau"] - [0.0, G], atol=1e-12)
    assert np.abs(command).max() <= 1.0 + 1e-6 and np.abs(d["tau"][:, 1]).max() > G - 1.0


def test_a_curved_approach_keeps_its_jerk_limit_on_200_gridpoints(case1):
    """docs/limits.md's advice: the third-order rows' Q''' is fourth order in the step, so Case 1 with the
    curvature-varying "cubic" approach overshoots its jerk limit on coarse grids (1 + 3.8e-5 on 60); on 200
    gridpoints every dense check holds (measured 1 + 2.9e-7 against the checks' 1e-6)."""
    from toppra_contact.analysis.checks import check_plan, failed_checks

    plan = plan_contour(dataclasses.replace(case1, jerk_limit=np.array([JERK, JERK]), approach="cubic"), 200)
    checks = check_plan(plan)
    assert not failed_checks(checks)
    assert checks["max_jerk_ratio"] == pytest.approx(1.0, abs=1e-6)


def test_a_ctrl_c_during_the_program_is_the_ctrl_c_not_a_failed_solve(case1, monkeypatch):
    """CasADi checks for signals as IPOPT iterates and stops on a KeyboardInterrupt, but catches it: the solve
    came back NonIpopt_Exception_Thrown and the plan was refused as "found no plan: check the jerk limits"
    (status 2). The interrupt noticed during the solve is raised as one (the command line's status 130).
    Here the solver is stood in by one that takes the Ctrl-C as CasADi does."""
    import signal

    from toppra_contact.planning import third_order_program

    def interrupted_solve(self, z0, lin_rows, cub_rows, solver="ipopt"):
        try:
            signal.raise_signal(signal.SIGINT)  # the Ctrl-C, in the middle of the solve
        except KeyboardInterrupt:
            pass  # CasADi's catch
        return z0, {"return_status": "NonIpopt_Exception_Thrown", "iter_count": 22}

    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own, as the command line runs
    monkeypatch.setattr(third_order_program.PieceProgram, "solve", interrupted_solve)
    try:
        with pytest.raises(KeyboardInterrupt):
            plan_contour(dataclasses.replace(case1, jerk_limit=np.array([JERK, JERK])), 60)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back after the solve
    finally:
        signal.signal(signal.SIGINT, saved)


def test_casadis_own_warning_on_a_ctrl_c_is_left_out_and_its_other_lines_kept(case1, monkeypatch, capsys):
    """CasADi writes WARNING("KeyboardInterruptException") on sys.stderr, in pieces, when the Ctrl-C stops the
    solver: it stood beside the command line's one line. Only that line goes, and only after a Ctrl-C; another
    line of the solve is written (the stand-in writes both as CasADi 3.8 does, a piece at a time)."""
    import signal

    from toppra_contact.planning import third_order_program

    pieces = ["CasADi - ", "2026", "-12-25 07:15:52", ' WARNING("', "KeyboardInterruptException", '") [',
              ".../casadi/interfaces/ipopt/ipopt_nlp.cpp:95", "]\n"]

    def interrupted_solve(self, z0, lin_rows, cub_rows, solver="ipopt"):
        sys.stderr.write("a warning of the solve's own\n")
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            for piece in pieces:  # CasADi's catch, and its message
                sys.stderr.write(piece)
        return z0, {"return_status": "NonIpopt_Exception_Thrown", "iter_count": 22}

    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    monkeypatch.setattr(third_order_program.PieceProgram, "solve", interrupted_solve)
    capsys.readouterr()
    try:
        with pytest.raises(KeyboardInterrupt):
            plan_contour(dataclasses.replace(case1, jerk_limit=np.array([JERK, JERK])), 60)
    finally:
        signal.signal(signal.SIGINT, saved)
    assert capsys.readouterr().err == "a warning of the solve's own\n"
    assert not isinstance(sys.stderr, third_order_program._WithoutCasadiInterrupt)  # put back
    stream = third_order_program._WithoutCasadiInterrupt(sys.stderr, [])  # without a Ctrl-C, CasADi's line is kept
    for piece in pieces:
        stream.write(piece)
    assert capsys.readouterr().err == "".join(pieces)
