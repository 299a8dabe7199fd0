"""The default placement's density (planning/placement.py, ``gridpoint_density``) on plans written by hand.

The module's docstring states the density: on interval i of a coarse plan, the error weight
w_i = |u'_i| A_i, where |u'_i| is the smaller of the changes of u = sdd to the neighbouring intervals
over the interval's length, and A_i sums the time sensitivity ds_j / (2 xbar_j^1.5) (xbar: the
interval's mean of x = sd^2) along i's arc, downstream (j >= i) on an arc of the forward pass and
upstream (j <= i) on one that follows the controllable sets' upper bound (x_i+1 within 2e-4 relative
and 2e-8 absolute of it); the density is 0.2 / length + 0.2 (dt/ds) / tf + 0.6 sqrt(w) / integral of
sqrt(w), each share normalised to one over the path, and uniform and time only where nothing varies.

Written for the mutants of ``gridpoint_density`` (docs/development.md, "Mutation testing"): the planner's
tests see the placement only through tf on the shipped tasks (tests/test_placement.py, outside the subset).
Here the density is written out by loops from that statement, on plans of a few intervals whose speeds
put each case in play; no TOPP-RA runs but for one coarse Case 1 plan.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import plan_contour
from toppra_contact.planning.placement import gridpoint_density
from toppra_contact.planning.plan_types import SubProblem
from toppra_contact.planning.trajectory import ContourPlan

TINY = np.finfo(float).tiny


def _plan(s, x, bounds) -> ContourPlan:
    """A plan of squared speeds ``x`` on gridpoints ``s``, one sub-problem per (start, end, upper bounds of K)
    in ``bounds`` (gridpoint indices, both ends included; K's lower bounds 0)."""
    s, sd = np.asarray(s, dtype=float), np.sqrt(np.asarray(x, dtype=float))
    subs = []
    for start, end, upper in bounds:
        K = np.column_stack([np.zeros(end - start + 1), np.asarray(upper, dtype=float)])
        subs.append(SubProblem(s[start : end + 1], sd[start : end + 1], K, instance=None))
    return ContourPlan(joint_path=None, laws=[], torque_limit=np.zeros((1, 2)), gridpoints=s, sd=sd, transitions=[],
                       subproblems=subs)


def _by_hand(plan: ContourPlan) -> tuple[np.ndarray, float]:
    """The density as the module's docstring states it, interval by interval; and the integral of sqrt(w)."""
    s, x = plan.gridpoints, plan.sd**2
    n = s.size - 1
    ds = [s[i + 1] - s[i] for i in range(n)]
    u = [(x[i + 1] - x[i]) / (2.0 * ds[i]) for i in range(n)]
    dt = [2.0 * ds[i] / (plan.sd[i] + plan.sd[i + 1]) for i in range(n)]
    tf = sum(dt)
    upper = [b for sub in plan.subproblems for b in sub.controllable[1:, 1]]
    follows = [x[i + 1] >= upper[i] * (1.0 - 2e-4) - 2e-8 for i in range(n)]
    sensitivity = [ds[i] / (2.0 * max(0.5 * (x[i] + x[i + 1]), TINY) ** 1.5) for i in range(n)]
    jumps = [abs(u[i + 1] - u[i]) for i in range(n - 1)]
    error = []
    for i in range(n):
        if n == 1:
            change = 0.0
        elif i == 0:
            change = jumps[0]
        elif i == n - 1:
            change = jumps[-1]
        else:
            change = min(jumps[i - 1], jumps[i])
        first, last = i, i  # i's arc: the run of intervals of the same kind around it
        while first > 0 and follows[first - 1] == follows[i]:
            first -= 1
        while last < n - 1 and follows[last + 1] == follows[i]:
            last += 1
        arc = range(first, i + 1) if follows[i] else range(i, last + 1)
        error.append(np.sqrt(change / ds[i] * sum(sensitivity[j] for j in arc)))
    total = sum(e * d for e, d in zip(error, ds))
    length = s[-1] - s[0]
    if total > 0.0:
        density = [0.2 / length + 0.2 * dt[i] / ds[i] / tf + 0.6 * error[i] / total for i in range(n)]
    else:
        density = [(0.2 / length + 0.2 * dt[i] / ds[i] / tf) / 0.4 for i in range(n)]
    return np.array(density), total


#: Two rest-to-rest pieces (rest at gridpoints 0, 4 and 8) of uneven intervals, from s = 1. Intervals 0-1 and
#: 5-6 are the forward pass's (x well below K's bound), 2-4 and 7 follow the bound: 2 within the relative
#: tolerance (x = 4 at 1 - 1e-4 of it), 3 and 7 end at rest (x = K = 0), 4 within the absolute one (x = 1e-6,
#: 1.5e-8 below; its relative share is 2e-10).
TWO_PIECES = dict(
    s=[1.0, 1.5, 2.5, 3.0, 4.0, 4.25, 5.0, 5.5, 6.5],
    x=[0.0, 1.0, 4.0, 5.0, 0.0, 1e-6, 2.0, 3.0, 0.0],
    bounds=[(0, 4, [0.0, 3.0, 6.0, 5.0 / (1.0 - 1e-4), 0.0]), (4, 8, [0.0, 1e-6 + 1.5e-8, 5.0, 7.0, 0.0])],
)
#: One piece at speed, little change of u: the error's integral below 1.
GENTLE = dict(
    s=[0.0, 0.4, 1.0, 1.3, 2.0],
    x=[1.0, 1.02, 1.1, 1.12, 1.05],
    bounds=[(0, 4, [2.0, 2.0, 1.1, 3.0, 1.05])],
)


@pytest.mark.parametrize("case", [TWO_PIECES, GENTLE], ids=["two pieces", "gentle"])
def test_the_density_is_the_documented_blend(case) -> None:
    plan = _plan(**case)
    grid, density = gridpoint_density(plan)
    expected, total = _by_hand(plan)
    np.testing.assert_array_equal(grid, plan.gridpoints)
    assert grid is not plan.gridpoints  # a copy: the caller may change it
    np.testing.assert_allclose(density, expected, rtol=1e-12)
    assert np.sum(density * np.diff(grid)) == pytest.approx(1.0, rel=1e-12)  # three shares of one each
    assert np.all(density > 0.0)
    if case is GENTLE:
        assert 0.0 < total < 1.0
    else:
        assert total > 1.0


def test_the_two_pieces_case_puts_every_rule_in_play() -> None:
    """What makes TWO_PIECES a test of each rule: each kind of arc, both tolerances, arcs of two intervals."""
    plan = _plan(**TWO_PIECES)
    x = plan.sd**2
    upper = np.concatenate([sub.controllable[1:, 1] for sub in plan.subproblems])
    follows = x[1:] >= upper * (1.0 - 2e-4) - 2e-8
    np.testing.assert_array_equal(follows, [False, False, True, True, True, False, False, True])
    assert not x[3] >= upper[2] * (1.0 + 2e-4) - 2e-8 and not x[5] >= upper[4] * (1.0 - 2e-4) + 2e-8
    u = plan.sdd
    jumps = np.abs(np.diff(u))
    assert np.any(jumps[1:] < jumps[:-1]) and np.any(jumps[1:] > jumps[:-1])  # min takes either side


def test_where_nothing_varies_the_density_is_uniform_and_time_only() -> None:
    """u = 1 on every interval (x = 1, 4, 9, 16, squares so that sd^2 is x to the last bit, 2 ds apart; the
    forward pass throughout): no error share; the other two renormalised to one over the path,
    0.5 / length + 0.5 (dt/ds) / tf."""
    s = np.array([2.0, 3.5, 6.0, 9.5])
    plan = _plan(s, [1.0, 4.0, 9.0, 16.0], [(0, 3, [20.0, 20.0, 20.0, 20.0])])
    np.testing.assert_array_equal(plan.sdd, [1.0, 1.0, 1.0])
    _, density = gridpoint_density(plan)
    dt, ds = np.diff(plan.t_grid), np.diff(s)
    np.testing.assert_allclose(density, 0.5 / 7.5 + 0.5 * (dt / ds) / plan.tf, rtol=1e-12)
    assert np.sum(density * ds) == pytest.approx(1.0, rel=1e-12)


def test_one_interval_is_uniform() -> None:
    """A single interval (no change of u to measure): the density is 1 / length."""
    plan = _plan([0.5, 2.0], [0.0, 3.0], [(0, 1, [0.0, 4.0])])
    grid, density = gridpoint_density(plan)
    np.testing.assert_allclose(density, [1.0 / 1.5], rtol=1e-12)
    np.testing.assert_array_equal(grid, [0.5, 2.0])


def test_the_density_of_a_real_coarse_plan(case1_task) -> None:
    """Case 1's plan on 60 even gridpoints, as the default placement's first plan: the same blend, one in all."""
    plan = plan_contour(case1_task, 60)
    grid, density = gridpoint_density(plan)
    expected, total = _by_hand(plan)
    np.testing.assert_allclose(density, expected, rtol=1e-9)
    assert total > 0.0 and np.sum(density * np.diff(grid)) == pytest.approx(1.0, rel=1e-12)
