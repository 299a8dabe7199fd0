"""A third-order plan's state at a time where Newton's first step leaves the interval (planning/third_order_plan.py).

``ThirdOrderPlan.path_states`` inverts t(theta) = Delta int_0^theta x^-1/2 by Newton's method from
theta = f. Where x grows from near rest across the interval (x = a + b theta, a << b) t(theta) is concave,
and from theta = f the first step lands near f (2 sqrt(f) - 1), below 0 for f < 1/4; where x falls to near
rest t is convex and the step lands beyond 1 for f near 1. The steps are clipped to [0, 1]: the sample
is still at its time, t_i + f (t_i+1 - t_i), with x there (sd / s')^2 as the law's closed form
x(theta) = a + b theta at the theta of that time: (sqrt(a) + b (t - t_i) / (2 Delta))^2 accelerating. The
plan is written by hand (two intervals of xi in the middle of a rest map, where s' is constant and s'' = 0),
no planner: written for the mutants of ``path_states`` (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from toppra_contact.planning.rest_map import RestMap
from toppra_contact.planning.third_order_plan import IntervalLaw, ThirdOrderPlan

A, B, DELTA = 1e-3, 10.0, 0.5  # x from 1e-3 to 10 on interval 0 (b = 2 Delta u, u = 10), and back on interval 1


def _plan():
    rest = RestMap(0.0, 10.0)
    xi = np.array([4.0, 4.5, 5.0])  # the middle of the map: s' = 1 / (1 - 0.8 x 0.3), s'' = 0
    law = IntervalLaw(np.zeros(2, int), xi[:2], np.full(2, DELTA), np.array([A, A + B]), np.array([10.0, -10.0]),
                      np.array([10.0, -10.0]), np.zeros(2), np.zeros(2), [rest])
    s = rest.derivatives(xi)[0]
    x_ends = np.array([A, A + B, A])  # x is continuous across the gridpoints
    plan = ThirdOrderPlan(None, [], np.array([[-1.0, 1.0]]), s, rest.derivatives(xi)[1] * np.sqrt(x_ends), [], [])
    plan.law = law  # as planning/third_order.py sets it
    plan._t_grid = np.concatenate([[0.0], np.cumsum(law.durations())])
    return plan, rest.derivatives(xi)[1][0]


@pytest.mark.parametrize("interval", [0, 1], ids=["from near rest", "to near rest"])
def test_a_sample_is_at_its_time_where_newtons_first_step_leaves_the_interval(interval):
    plan, slope = _plan()
    f = np.linspace(0.0, 1.0, 41)
    i = np.full(f.size, interval)
    span = np.diff(plan.t_grid)[interval]
    t, s, sd, sdd, _ = plan.path_states(i, f)
    np.testing.assert_allclose(t, plan.t_grid[interval] + f * span, rtol=1e-12, atol=1e-15)
    assert np.all((s >= plan.gridpoints[interval]) & (s <= plan.gridpoints[interval + 1]))
    law = plan.law
    theta = [brentq(lambda th: float(law.elapsed(i[:1], np.array([th]))[0]) - fk * span, 0.0, 1.0, xtol=1e-15)
             for fk in f]
    x = A + B * np.array(theta) if interval == 0 else A + B * (1.0 - np.array(theta))
    np.testing.assert_allclose((sd / slope) ** 2, x, rtol=1e-9)
    np.testing.assert_allclose(sdd, slope * (10.0 if interval == 0 else -10.0), rtol=1e-12)


@pytest.mark.parametrize("offset", [5e-10, -5e-10], ids=["snapped up", "snapped down"])
def test_every_sample_stays_in_its_interval_at_a_snapped_breakpoint(offset):
    """A breakpoint snapped onto the middle gridpoint (planning/third_order.py's ``_snap``: within 1e-9 of
    s(xi), as the inverse map is exact to rounding only), above or below s(xi) there: the samples at that
    gridpoint, the end of interval 0 (f = 1) and the start of interval 1 (f = 0), each stay in their own
    interval: the one that would lie outside it is on the gridpoint exactly; the others are s(xi) itself."""
    plan, _ = _plan()
    exact = plan.gridpoints.copy()
    plan.gridpoints = exact + np.array([0.0, offset, 0.0])
    i, f = np.array([0, 0, 1, 1]), np.array([0.0, 1.0, 0.0, 1.0])
    _, s, *_ = plan.path_states(i, f)
    assert np.all((s >= plan.gridpoints[i]) & (s <= plan.gridpoints[i + 1]))
    moved = plan.gridpoints[1]
    assert (s[1], s[2]) == (min(exact[1], moved), max(exact[1], moved))  # clipped onto it only from outside
    np.testing.assert_allclose(s[[0, 3]], exact[[0, 2]], rtol=0, atol=1e-15)
