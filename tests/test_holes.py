"""Regression tests for robustness holes found while hardening the planner.

Each test names what used to happen. Plans are checked on dense samples:
every torque within 1e-6 of its limit (see tests/test_properties.py for why
that tolerance), and tf against a closed form or a neighbouring task.
"""

from __future__ import annotations

import math
import numpy as np
import pytest

from toppra_contact import Cylinder, DynamicsError, load_task, plan_contour

from .conftest import SIGMA
from .conftest import replace_task as replace

BASE = load_task(SIGMA / "case1.toml")
CENTER, RADIUS = np.array([0.0, 1.5, 0.0]), 0.5
THETA1 = math.atan2(1.0173 - 1.5, 0.1303)


def on_circle(theta, radius=RADIUS):
    return CENTER + radius * np.array([math.cos(theta), math.sin(theta), 0.0])


def within_limits(plan, limit):
    return np.abs(plan.sample(3)["tau"]).max(axis=0) <= np.asarray(limit) * (1 + 1e-6)


@pytest.mark.parametrize("approach", ["line", "quadratic"])
@pytest.mark.parametrize("gap", [1e-4, 1e-6])
def test_start_just_off_the_surface(approach, gap):
    """Start radially 1e-4 or 1e-6 m outside the entry: the approach got a single interval, so
    a rest-to-rest piece crossed at zero speed (tf = inf, then a KeyError on sampling).

    The line's time is the bang-bang closed form, lengthened by the headroom the rows keep for
    toppra's margin (1e-8 on sd^2 per step, |a| 1e-8 / 2 delta of the range on each of its two
    intervals, delta = gap / 2): at most 2e-8 / gap relative (1e-2 for a micron).
    """
    task = replace(BASE, approach=approach, start=on_circle(THETA1, RADIUS + gap), end=np.array([0.4, 0.8, 0.0]))
    plan = plan_contour(task, 200)
    assert np.isfinite(plan.tf) and all(within_limits(plan, [1.0, 1.0]))
    if approach == "line":
        # rest to rest on a unit-speed line along the normal: tau = 2 sqrt(L / sdd_max), sdd_max = 1 / max|n_i|
        n = on_circle(THETA1) - CENTER
        sdd_max = 1.0 / np.abs(n[:2] / RADIUS).max()
        closed_form = 2 * math.sqrt(gap / sdd_max)
        assert closed_form * (1 - 1e-9) <= plan.durations["approach"] <= closed_form * (1 + 2e-8 / gap)


@pytest.mark.parametrize("approach", ["line", "quadratic"])
def test_two_micron_arc(approach):
    """A 2e-6 m contact arc: a single interval there (tf = inf) with lines; with tangent blends, toppra's
    margin of 1e-8 on sd^2 per step made the 1e-12 m interval's acceleration 5000 (torques 4830x the limit)."""
    task = replace(BASE, approach=approach, exit=on_circle(THETA1 + 4e-6))
    plan = plan_contour(task, 300)
    assert np.isfinite(plan.tf) and all(within_limits(plan, [1.0, 1.0]))


@pytest.mark.parametrize("slant", [1e-5, 1e-6, 1e-7, 0.0])
def test_straight_retract_with_a_tiny_slant(slant):
    """Retract from (1, sin(slant)) straight out to (2, 0): the y joint's rows are 1e-6 of the x joint's,
    and toppra's seidel solver called the piece uncontrollable for slants of 1e-7 to 1e-6 (also before
    this work). The planner retries with such rows zeroed and checks the result against the exact rows;
    tf changes continuously with the slant."""
    task = replace(BASE, surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0), start=np.array([2.0, 0.0, 0.0]),
                   end=np.array([2.0, 0.0, 0.0]), entry=np.array([0.8660254, 0.5, 0.0]),
                   exit=np.array([math.cos(slant), math.sin(slant), 0.0]), normal_force=0.0, direction="cw")
    plan = plan_contour(task, 300)
    straight = plan_contour(replace(task, exit=np.array([1.0, 0.0, 0.0])), 300)
    assert plan.tf == pytest.approx(straight.tf, rel=1e-4)
    assert all(within_limits(plan, [1.0, 1.0]))


def test_huge_torque_limits():
    """Limits of 1e9: seidel's bounds of 1e8 on u and x clipped the solution, 2.3x too slow."""
    reference = plan_contour(BASE, 300).tf
    k = 1e9
    plan = plan_contour(replace(BASE, torque_limit=BASE.torque_limit * k, normal_force=k), 300)
    assert plan.tf * math.sqrt(k) == pytest.approx(reference, rel=1e-6)


def test_a_rest_point_the_tool_cannot_stop_at():
    """tau = (2, 0.5), 1 N, a rest-to-rest arc ending at theta = -pi/6: holding the force there takes
    T_y = 0.5 = its limit, so no deceleration is left to stop (toppra: 'not controllable')."""
    task = replace(BASE, torque_limit=np.array([2.0, 0.5]), surface=Cylinder([0.0, 0.0, 0.0], [0, 0, 1], 1.0),
                   start=np.array([2.0, 0.0, 0.0]), end=np.array([2.0, 0.0, 0.0]), entry=np.array([1.0, 0.0, 0.0]),
                   exit=np.array([math.cos(-math.pi / 6), math.sin(-math.pi / 6), 0.0]), direction="cw")
    with pytest.raises(DynamicsError, match=r"cannot come to rest at s = 1\.5236.*joint 'y' to its torque limit"):
        plan_contour(task, 60)
    # 1 % less force leaves deceleration, and the plan stops there
    plan = plan_contour(replace(task, normal_force=0.99), 60)
    assert plan.transitions[1].rest and all(within_limits(plan, [2.0, 0.5]))


def test_force_at_the_limit_inside_the_arc_is_an_error_not_a_crawl():
    """ccw almost all the way round, f = 1 = what |cos| + |sin| holds at theta = 0, pi/2, ...: the plan used
    to crawl there (tf 728 s at 50 gridpoints, 91 s at 1000) instead of saying so."""
    task = replace(BASE, exit=on_circle(THETA1 - 0.1))
    for n in (50, 1000):
        with pytest.raises(DynamicsError, match="not traversable"):
            plan_contour(task, n)
