"""The planner's diagnosis of a TOPP-RA instance that found no plan (planner._diagnose), in process.

Fast (SIGMA on 100 to 300 gridpoints): in the mutation-testing subset (docs/development.md), where the
command-line tests of the same messages (tests/test_errors.py) and the hypothesis tasks
(tests/test_properties.py) are not.

- A force band whose lower end the torques cannot hold even at rest: the first gridpoint where the
  feasible set is empty, and the largest force held there. On SIGMA at rest on the circle the torque
  T = -f n must fit the box |T_x|, |T_y| <= 1, so at most 1 / max(|n_x|, |n_y|) is held, and the
  Jacobian is I (tests/test_errors.py's held_at is the same for a tangential force).
- A requested force holdable at rest everywhere, yet infeasible: holding 1.5 N on the unit circle
  needs |T_x| = 1.5 |cos theta| > 1 from theta = 2.30 on unless the tool accelerates forward, so it
  gathers speed it cannot carry round the exit's turn (tests/test_properties.py, where an LP says so).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toppra_contact import Cylinder, plan_contour
from toppra_contact.constraints.forces import ForceBand, ForceTable
from toppra_contact.exceptions import DynamicsError

from .conftest import named_point, replace_contact, replace_task

CENTER = np.array([0.0, 1.5, 0.0])
ENTRY = np.array([0.1303, 1.0173, 0.0])


def _band(lo: float, hi: float) -> ForceBand:
    return ForceBand(ForceTable.constant(lo), ForceTable.constant(hi))


def _normal_and_tangent(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The circle's outward normal at p and the path's direction there (ccw about z, as Case 1 runs)."""
    n = (p - CENTER) / np.linalg.norm(p - CENTER)
    return n, np.array([-n[1], n[0], 0.0])


def _best_sdd_at_rest(f: float, p: np.ndarray) -> float:
    """max sdd with T = u sdd - f n in the box |T_i| <= 1 (M = I, J = I, at rest), or -inf if none."""
    n, u = _normal_and_tangent(p)
    upper, lower = np.inf, -np.inf
    for ui, ni in zip(u[:2], n[:2]):  # -1 <= ui sdd - f ni <= 1
        a, b = (f * ni - 1.0) / ui, (f * ni + 1.0) / ui
        lower, upper = max(lower, min(a, b)), min(upper, max(a, b))
    return upper if upper >= lower else -np.inf


def task_exit_s(task) -> float:
    """The exit's s on the planned path: where its contact piece ends."""
    plan = plan_contour(task, 50)
    return float(plan.transitions[1].s)


@pytest.mark.parametrize("box, band", [(1.0, (1.3, 1.4)), (0.5, (0.7, 0.8))], ids=["1 N m", "0.5 N m"])
def test_a_band_the_torques_cannot_hold_says_where_and_how_much(case1_task, box, band):
    """Case 1 with a band above what the box holds: at rest at the entry, the arc's weakest point here, the
    box |T_i| <= b holds at most b (|n_x| + |n_y|) N (T = u sdd - f n with sdd free: tests/test_errors.py's
    held_at), less than the band's lower end: the error names that s, the entry p and that force, and
    what to do."""
    task = replace_task(case1_task, torque_limit=np.array([box, box]))
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_contact(task, normal_force=_band(*band)), 300)
    text = str(caught.value)
    assert text.startswith("the torque limits cannot hold the path at s = 0.34633 m, p = [")
    p = named_point(text)
    assert np.linalg.norm(p - ENTRY) < 1e-4 and np.linalg.norm(p - CENTER) == pytest.approx(0.5, abs=1e-6)
    n, _ = _normal_and_tangent(p)
    held = float(text.split("at most ")[1].split(" N")[0])
    assert held == pytest.approx(box * (abs(n[0]) + abs(n[1])), rel=1e-5)
    assert held < band[0] and ", even at rest: " in text and f"at least {band[0]:g} N (the band's min) is asked" in text
    assert text.endswith("can be held there; lower the normal force or raise the torque limits")


def _just_below_plans_just_above_fails(task) -> tuple[float, str]:
    """A band from 0.99 of 1 / max(|n_x|, |n_y|) at the paper's entry point plans; from 1.01 of it, the
    error: that lower end and the error's text."""
    n, _ = _normal_and_tangent(ENTRY)
    limit = 1.0 / max(abs(n[0]), abs(n[1]))
    assert plan_contour(replace_contact(task, normal_force=_band(0.99 * limit, 1.4)), 100).tf > 0.0
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_contact(task, normal_force=_band(1.01 * limit, 1.4)), 100)
    return 1.01 * limit, str(caught.value)


def test_a_band_too_strong_to_set_off_from_rest_at_the_entry(case1_task):
    """Between 1 / max(|n_x|, |n_y|) and |n_x| + |n_y| at the entry the force is held at rest only while the
    tool brakes (sdd < 0): Case 1 stops at the entry, so its contact piece cannot start. Just below the
    first bound the band's lower end plans; just above, the error says so, with the best sdd of the closed
    form."""
    f, text = _just_below_plans_just_above_fails(case1_task)
    assert text.startswith("the tool cannot set off forwards from rest at s = 0.34633 m, p = [")
    p = named_point(text)
    assert f"at least {f:.6g} N (the band's min) is asked" in text
    best = float(text.split("at best sdd = ")[1].split(")")[0])
    assert best < 0.0 and best == pytest.approx(_best_sdd_at_rest(f, p), rel=5e-3)  # printed to 3 digits
    assert text.endswith("lower the normal force or the friction, or raise the torque limits")


def test_a_force_held_at_rest_but_not_carried_on_names_the_interval(case1_task):
    """tests/test_properties.py's case: 1.5 N on the unit circle with T_x <= 1, T_y <= 2. The error names the
    grid interval after which no speed carries the tool on, its point on the circle, the end of the piece,
    and says that the tool can be held at rest everywhere."""
    task = replace_task(
        case1_task, torque_limit=np.array([1.0, 2.0]), surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0),
        start=np.array([1.08060461, 1.68294197, 0.0]), entry=np.array([0.54030231, 0.84147098, 0.0]),
        exit=np.array([-0.93723063, 0.34871013, 0.0]), end=np.array([-0.83229367, 1.81859485, 0.0]),
        normal_force=1.5, direction="ccw", approach="quadratic",
    )
    with pytest.raises(DynamicsError) as caught:
        plan_contour(task, 100)
    text = str(caught.value)
    assert text.startswith("no speed carries the tool on from the grid interval [2.6")
    a, b = (float(v) for v in text.split("interval [")[1].split("]")[0].split(", "))
    # the same path with a force it can carry: its grid and rest points are the failing plan's
    held = plan_contour(replace_task(task, normal_force=1.0), 100)
    grid = held.gridpoints
    k = int(np.argmin(np.abs(grid - a)))
    assert a == pytest.approx(grid[k], abs=1e-5) and b == pytest.approx(grid[k + 1], abs=1e-5)  # one interval
    p = named_point(text, "(p = [")
    assert np.linalg.norm(p[:2]) == pytest.approx(1.0, abs=1e-6)  # on the unit circle
    theta = math.atan2(p[1], p[0])
    # at the interval's start: the angle from the entry (1 rad, arc length = angle on the unit circle)
    entry = held.transitions[0]
    assert theta == pytest.approx(1.0 + (a - entry.s), abs=1e-5)
    assert theta > 2.30 - 0.1  # where holding 1.5 N needs the tool to accelerate (1.5 |cos| > 1 from 2.30 on)
    end = float(text.split("end of its piece at s = ")[1].split(" m")[0])
    piece_ends = [tr.s for tr in held.transitions if tr.rest and tr.s > b] + [float(grid[-1])]
    assert end == pytest.approx(min(piece_ends), abs=1e-5)
    assert "though the tool can be held at rest everywhere" in text
    assert text.endswith("(or use more gridpoints).")


def test_a_band_too_strong_to_come_to_rest_at_the_exit(case1_task):
    """Case 1's arc the other way round (cw from the paper's exit to its entry): the weak point is now the
    exit, where the tool must stop, and at rest there only sdd > 0 holds the band's lower end (the closed
    form's best, now positive): the error says the tool cannot come to rest there."""
    task = replace_contact(case1_task, entry=np.array([0.3716, 1.1654, 0.0]), exit=ENTRY, direction="cw")
    f, text = _just_below_plans_just_above_fails(task)
    assert text.startswith("the tool cannot come to rest at s = ")
    p = named_point(text)
    assert np.linalg.norm(p - ENTRY) < 1e-4
    s_exit = float(text.split("at s = ")[1].split(" m")[0])
    assert s_exit == pytest.approx(task_exit_s(task), abs=1e-5)
    best = float(text.split("at best sdd = ")[1].split(")")[0])
    # running cw, the path's direction at the exit is -u of the ccw tangent: the best braking is the
    # negative of the ccw closed form's best acceleration
    assert best > 0.0 and best == pytest.approx(-_best_sdd_at_rest(f, p), rel=5e-3)


@pytest.mark.parametrize("velocity", [1e-100, 1e-20])
def test_a_velocity_limit_the_grid_cannot_resolve_is_named_not_the_torques(case2_task, velocity):
    """Case 2 with joint velocity limits of 1e-20 or 1e-100 m/s (positive, but far below what the torques
    allow): TOPP-RA finds no speed near the end of the retract. The torque rows alone plan the same grid,
    so the error names the other limits, not the torques (it used to say "lower the normal force or the
    friction, raise the torque limits"); 1e-300 is tests/test_errors.py's "would take forever"."""
    with pytest.raises(DynamicsError) as caught:
        plan_contour(replace_task(case2_task, velocity_limit=np.array([velocity, velocity])), 100)
    text = str(caught.value)
    assert text.startswith("the torque limits alone leave a plan of [0, ")
    assert "with the joint velocity, acceleration or process limits" in text and "finds no speed on the grid interval [" in text
    assert text.endswith("check those limits (one many orders of magnitude below what the torques allow cannot be resolved)")
    assert "normal force" not in text and "raise the torque limits" not in text
    named_point(text, "(p = [")
