"""The planner's messages where a printed number is -0, and the rest check's IK time in ``timings``.

Written for mutants of planning/planner.py left "not killed" in docs/development.md: ``_interval`` 12 and
``_diagnose`` 43 (``- 0.0`` for the ``+ 0.0`` that turns -0.0 into 0.0 before printing: a point's
coordinate within 5e-7 below 0, an LP's -0.0), ``_solve`` 32 (the check's IK seconds added to its time).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toppra_contact import JointPath, contour_path, plan_contour
from toppra_contact.exceptions import DynamicsError
from toppra_contact.planning import planner

from .conftest import replace_contact
from .test_feasibility import _at_120, _band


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
