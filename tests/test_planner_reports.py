"""The planner's messages where a printed number is -0, the rest check's IK time in ``timings``, and the
errors no shipped task reaches: the other limits blamed with no interval to name, a transition neither
tangent nor kinked.

Written for mutants of planning/planner.py left "not killed" in docs/development.md: ``_interval`` 12 and
``_diagnose`` 43 (``- 0.0`` for the ``+ 0.0`` that turns -0.0 into 0.0 before printing: a point's
coordinate within 5e-7 below 0, an LP's -0.0), ``_solve`` 32 (the check's IK seconds added to its time),
``_blame_the_other_limits`` 42, 50, 51, 52 (the whole piece's ends), ``_planned_transitions`` 9 (its
error's text), ``_solve`` 133, 134 (the retry's sets diagnosed, or blamed, for the first try's).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from toppra_contact import JointPath, contour_path, plan_contour
from toppra_contact.exceptions import DynamicsError, SolverError
from toppra_contact.planning import planner
from toppra_contact.planning.plan_types import SubProblem

from .conftest import replace_contact, replace_task
from .test_feasibility import _at_120, _band
from .test_planner_rules import _unit_circle_task


def test_an_interval_starting_at_x_just_below_0_is_printed_with_no_minus_zero(case1_task):
    """tests/test_feasibility.py's entry at 120 degrees (plus 1e-9 rad) on the off-centre unit circle: x =
    -8.7e-10 m, printed to the micrometre as 0.0 in the interval's point."""
    task = _at_120(case1_task, 1.0)
    contact = task.contacts[0]
    path = contour_path(contact.surface, task.start, contact.entry, contact.exit, task.end, task.approach,
                        contact.direction)
    s1, s2 = path.contact_intervals[0]
    assert -1e-9 < path.evaluate([s1], 0, "right")[0][0] < 0.0
    grid = np.linspace(s1, s2, 5)
    text = planner._interval(JointPath(task.load_robot(), path), grid, 0)
    assert text == f"grid interval [{s1:.6g}, {grid[1]:.6g}] m (p = [0.0, {math.sqrt(3.0) / 2.0:.6f}, 0.0] m)"


def test_a_largest_force_of_minus_zero_is_printed_as_0_n(case1_task, monkeypatch):
    """A band Case 1 cannot hold at its entry (1.3 to 1.4 N; at most 1.226 N is held, tests/test_diagnose.py),
    with the LP's largest force stood in by -0.0 (what it may return for a largest force of 0): "at most
    0 N", never "-0 N"."""
    monkeypatch.setattr(planner, "largest_force", lambda *args, **kwargs: -0.0)
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_contact(case1_task, normal_force=_band(1.3, 1.4)), 100)
    assert "at most 0 N can be held there; lower the normal force or raise the torque limits" in str(caught.value)


def test_the_rest_checks_inverse_kinematics_counts_as_ik_not_as_the_check(case1_task, monkeypatch):
    """Case 1 (300 gridpoints, three pieces), each piece's rest check made to sample the path at 10000 new
    points (as its search between samples does, here far more): those seconds go to ``inverse_kinematics``,
    and neither ``checks`` (the checks' own time without them, and the solution's checks) nor ``constraints``
    (from which the checks' time is taken out) is charged them, or goes below 0."""
    spent = []
    check = planner.check_holdable

    def sampling_check(constraint, path, rows):
        before = path.ik_seconds
        grid = rows.gridpoints
        path.evaluate(np.linspace(grid[0], grid[-1], 10001)[:-1] + 0.37 * (grid[1] - grid[0]))
        spent.append(path.ik_seconds - before)
        check(constraint, path, rows)

    monkeypatch.setattr(planner, "check_holdable", sampling_check)
    timings = plan_contour(case1_task, 300).timings
    ik = sum(spent)
    assert len(spent) == 3 and ik > 0.05
    assert timings["inverse_kinematics"] >= ik
    assert 0.0 <= timings["checks"] < ik and timings["constraints"] >= 0.0


def test_the_other_limits_blamed_where_no_interval_stops_the_speed_name_the_whole_piece(case2_task, monkeypatch):
    """Where TOPP-RA fails with every feasible and controllable set non-empty, no grid interval is where
    the speed stops: the other limits' error names the whole piece, [s_0, s_N]. _diagnose gives a
    DynamicsError with no interval only from its rest check, which no task fails while the torque rows
    alone plan the piece but by a best sdd at rest within its 1e-9 of 0; so the diagnosis is stood in here,
    beside a real piece: Case 2 (one piece, 100 gridpoints) with a joint velocity limit of 100 m/s, the
    torque rows alone planning it (checked by _blame_the_other_limits itself), its sets all non-empty."""
    solve, pieces = planner._solve, []

    def keep(constraint, others, path, grid, timings, progress=None):
        sub = solve(constraint, others, path, grid, timings, progress)
        pieces.append((constraint, others, path, sub))
        return sub

    monkeypatch.setattr(planner, "_solve", keep)
    plan_contour(replace_task(case2_task, velocity_limit=np.array([100.0, 100.0])), 100)
    (constraint, others, path, sub), = pieces
    assert others and planner._stuck_at(sub, planner._empty_sets(sub)) is None
    grid = sub.gridpoints
    stood_in = DynamicsError("the tool cannot set off forwards from rest (stood in)")
    blamed = planner._blame_the_other_limits(stood_in, sub, constraint, others, path, sub.x_ref)
    assert blamed is not stood_in and isinstance(blamed, DynamicsError)
    ends = f"[{grid[0]:.6g}, {grid[-1]:.6g}] m"
    assert grid[0] == 0.0 and ends != f"[{grid[1]:.6g}, {grid[-2]:.6g}] m"
    assert str(blamed) == (
        f"the torque limits alone leave a plan of {ends}, but with the joint velocity, acceleration or process "
        f"limits (tool speed, touch-down speed) TOPP-RA finds no speed on {ends}: check those limits (one many "
        "orders of magnitude below what the torques allow cannot be resolved)"
    )


def test_a_transition_neither_tangent_nor_kinked_is_refused_where_it_is(case2_task, monkeypatch):
    """An entry where P' leaves the tangent plane but Q' does not jump would meet the surface at speed with
    nothing planned to stop there: refused, naming its s. No shipped task makes one (on SIGMA Q' jumps by at
    least P''s normal component; on an arm it takes a normal component above is_tangent's 1e-8 with a jump
    of Q' below KINK_TOLERANCE), so Case 2's tangent, C^1 entry is called not tangent here."""
    joint = plan_contour(case2_task, 100).joint_path
    real = planner._transitions(joint, joint.cartesian)
    assert [(tr.tangent, tr.rest) for tr in real] == [(True, False), (True, False)]
    entry = real[0].s
    assert entry > 0.0
    monkeypatch.setattr(planner, "_transitions",
                        lambda joint, cartesian: [dataclasses.replace(real[0], tangent=False), real[1]])
    with pytest.raises(SolverError) as caught:
        planner._planned_transitions(joint, True)
    assert str(caught.value) == f"at s = {entry:.6g} m the path is neither tangent nor kinked: impact cannot be avoided"


#: The retry's DROP_TINY_ROWS raised so far that on SIGMA it zeroes a joint's row wherever both its coefficients
#: are within 0.9 of the other joint's: its sets then stop elsewhere than the exact rows' on the two tasks below.
WIDE_DROP = 0.9


def _both_tries(task, gridpoints: int, ratio: float, monkeypatch):
    """The error planning ``task`` raises with the retry dropping rows below ``ratio`` of the largest, and the
    interval each try's sets stop at (planner._stuck_at of the first try's and the retry's SubProblem)."""
    made = []

    def kept(*args, **kwargs):
        made.append(SubProblem(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(planner, "DROP_TINY_ROWS", ratio)
    monkeypatch.setattr(planner, "SubProblem", kept)
    with pytest.raises(DynamicsError) as caught:
        plan_contour(task, gridpoints)
    first, retry = made[-2:]
    np.testing.assert_array_equal(first.gridpoints, retry.gridpoints)
    return str(caught.value), [planner._stuck_at(sub, planner._empty_sets(sub)) for sub in (first, retry)]


@pytest.mark.parametrize("which, gridpoints", [("torques", 300), ("velocity", 150)])
def test_when_the_retry_fails_too_the_error_is_the_exact_rows(case1_task, case2_task, which, gridpoints, monkeypatch):
    """TOPP-RA failing on the exact rows is tried again with the tiny rows zeroed (DROP_TINY_ROWS); if that fails
    too, the error is what the exact rows' sets say, the rows a plan is checked against, whatever the retry's
    say. With the retry zeroing far more (WIDE_DROP) its sets stop at another interval, and the error is the one
    raised when the retry is the first try again (DROP_TINY_ROWS 0: the same rows). "torques": the band
    [1.5, 1.6] N on tests/test_diagnose.py's unit circle, which the torques cannot carry on (their own
    diagnosis); "velocity": Case 2 with joint velocity limits of 1e-20 m/s, the torque rows alone planning it
    (the other limits blamed, on the interval where the exact rows stop)."""
    task = (_unit_circle_task(case1_task, _band(1.5, 1.6)) if which == "torques"
            else replace_task(case2_task, velocity_limit=np.array([1e-20, 1e-20])))
    exact, (stop, same) = _both_tries(task, gridpoints, 0.0, monkeypatch)
    assert stop is not None and same == stop
    error, (first, retry) = _both_tries(task, gridpoints, WIDE_DROP, monkeypatch)
    assert first == stop and retry is not None and retry != stop
    assert error == exact
    grid = plan_contour(replace_task(task, velocity_limit=None) if which == "velocity" else
                        _unit_circle_task(case1_task, 1.0), gridpoints).gridpoints
    assert f"the grid interval [{grid[stop]:.6g}, {grid[stop + 1]:.6g}] m (p = " in exact


def test_a_band_where_not_even_0_n_is_held_says_so(case1_task, monkeypatch):
    """The band of the test above, with the LP's largest force stood in by its "not even none" answer (-1):
    the planner's message says that not even 0 N can be held there, as the holdable check words it, not
    "at most 0 N"."""
    monkeypatch.setattr(planner, "largest_force", lambda *args, **kwargs: -1.0)
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_contact(case1_task, normal_force=_band(1.3, 1.4)), 100)
    text = str(caught.value)
    assert "is asked, and not even 0 N can be held there (the robot's weight alone exceeds the limits); lower" in text
    assert "at most" not in text
