"""The third-order plan's law on each interval (planning/third_order_plan.py), against its formulas worked here.

On interval i, with theta in [0, 1], phi = theta + c theta (1 - theta) and beta = phi (1 - phi):
u = u_i + (u_i+1 - u_i) phi + m beta, x = x_i + 2 Delta int_0^theta u, w = du/dxi = (du/dtheta) / Delta,
and the time t(theta) = Delta int_0^theta x^-1/2 (the module's docstring). Here u is evaluated from
those definitions directly, x by numpy's exact antiderivative of that polynomial, t by scipy's adaptive quadrature, w by central differences; the
plan's state at a time by the chain rule through s(xi) (planning/rest_map.py) and, independently of
that, by central differences of the plan's own s(t) in time. A SIGMA Case 1 plan under a jerk limit
(5 m/s^3 per axis) on 60 gridpoints.

Written for the mutants of third_order_plan.py (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import quad

from toppra_contact import load_task, plan_contour
from toppra_contact.planning.rest_map import RestMap
from toppra_contact.planning.third_order_plan import IntervalLaw, ThirdOrderPlan, model_coefficients

from .conftest import SIGMA

#: (x_i, u_i, u_i+1, m_i, c, Delta) of three intervals: x positive throughout each.
CASES = np.array([
    [2.0, 0.5, -1.5, 0.7, 0.3, 0.25],
    [0.8, -0.4, 0.9, -1.2, -0.6, 0.1],
    [1.5, 1.0, 1.0, 0.0, 0.0, 0.5],
])


def u_polynomial(u0: float, u1: float, m: float, c: float) -> Polynomial:
    """u(theta) from its definition, as numpy's polynomial (phi and beta multiplied out by numpy)."""
    phi = Polynomial([0.0, 1.0]) + c * Polynomial([0.0, 1.0, -1.0])
    return u0 + (u1 - u0) * phi + m * phi * (1.0 - phi)


def u_of(theta: float, x0: float, u0: float, u1: float, m: float, c: float) -> float:
    return float(u_polynomial(u0, u1, m, c)(theta))


def x_of(theta: float, x0: float, u0: float, u1: float, m: float, c: float, step: float) -> float:
    """x_i + 2 Delta int_0^theta u, the integral exact (numpy's antiderivative)."""
    return float(x0 + 2.0 * step * u_polynomial(u0, u1, m, c).integ()(theta))


def law_of(cases: np.ndarray) -> IntervalLaw:
    step = cases[:, 5]
    return IntervalLaw(np.zeros(len(cases), int), np.concatenate([[0.0], np.cumsum(step)[:-1]]), step,
                       cases[:, 0], cases[:, 1], cases[:, 2], cases[:, 3], cases[:, 4])


@pytest.mark.parametrize("k", range(len(CASES)))
def test_the_coefficients_are_the_laws_x_u_and_w_as_linear_forms(k):
    x0, u0, u1, m, c, step = CASES[k]
    theta = np.array([0.0, 0.2, 0.5, 0.9, 1.0])
    fx, fu, fw = model_coefficients(theta, np.full(5, c), np.full(5, step))
    z = (x0, u0, u1, m)
    x, u, w = (sum(f[j] * z[j] for j in range(4)) for f in (fx, fu, fw))
    for j, th in enumerate(theta):
        assert u[j] == pytest.approx(u_of(th, *z, c), abs=1e-13)
        assert x[j] == pytest.approx(x_of(th, *z, c, step), abs=1e-13)
        h = 1e-6
        dudth = (u_of(th + h, *z, c) - u_of(th - h, *z, c)) / (2 * h)  # the polynomial beyond [0, 1] is the same
        assert w[j] == pytest.approx(dudth / step, rel=1e-8, abs=1e-8)
    # each coefficient on its own variable: x has 1 on x_i and nothing of it in u and w
    np.testing.assert_array_equal(fx[0], 1.0)
    np.testing.assert_array_equal(fu[0], 0.0)
    np.testing.assert_array_equal(fw[0], 0.0)
    assert all(f.shape == (5,) for f in (*fx, *fu, *fw))


def test_the_coefficients_broadcast_theta_the_shape_and_the_step():
    fx, fu, fw = model_coefficients(np.array([[0.25], [0.75]]), np.array([0.1, -0.2, 0.3]), 0.5)
    assert all(f.shape == (2, 3) for f in (*fx, *fu, *fw))
    steps, _, _ = model_coefficients(0.5, 0.0, np.array([1.0, 2.0]))  # only the step an array: its shape
    assert all(f.shape == (2,) for f in steps) and steps[0].tolist() == [1.0, 1.0]
    one, _, _ = model_coefficients(0.5, 0.0, 2.0)
    assert one[0].shape == () and one[1] == pytest.approx(2.0 * 2.0 * (0.5 - 0.125))  # 2 Delta (theta - theta^2/2)


def test_the_law_evaluates_each_intervals_own_variables():
    law = law_of(CASES)
    i = np.array([0, 1, 2, 1])
    theta = np.array([0.3, 0.6, 0.5, 1.0])
    for j, (k, th) in enumerate(zip(i, theta)):
        x0, u0, u1, m, c, step = CASES[k]
        assert law.u(i, theta)[j] == pytest.approx(u_of(th, x0, u0, u1, m, c), abs=1e-13)
        assert law.x(i, theta)[j] == pytest.approx(x_of(th, x0, u0, u1, m, c, step), abs=1e-13)
        h = 1e-6
        w = (u_of(th + h, x0, u0, u1, m, c) - u_of(th - h, x0, u0, u1, m, c)) / (2 * h * step)
        assert law.w(i, theta)[j] == pytest.approx(w, rel=1e-8, abs=1e-8)


def test_the_time_is_the_integral_of_one_over_the_speed_in_xi():
    law = law_of(CASES)
    i = np.array([0, 1, 2, 0])
    theta = np.array([0.4, 1.0, 0.5, 0.0])
    got = law.elapsed(i, theta)
    for j, (k, th) in enumerate(zip(i, theta)):
        x0, u0, u1, m, c, step = CASES[k]
        expected = step * quad(lambda a: x_of(a, x0, u0, u1, m, c, step) ** -0.5, 0.0, th, epsabs=1e-15, epsrel=1e-12)[0]
        assert got[j] == pytest.approx(expected, rel=1e-10, abs=1e-15)
    grid = law.elapsed(i.reshape(2, 2), theta.reshape(2, 2))  # any shape of samples: each its own time
    np.testing.assert_allclose(grid.ravel(), got, rtol=1e-15)
    durations = law.durations()
    assert durations.shape == (3,)
    np.testing.assert_allclose(durations, law.elapsed(np.arange(3), np.ones(3)), rtol=1e-15)
    # a constant x: t = Delta theta / sqrt(x) exactly
    assert durations[2] == pytest.approx(0.5 / np.sqrt(1.5 + 2 * 0.5 * 1.0 * 0.5), rel=0.05)
    flat = law_of(np.array([[4.0, 0.0, 0.0, 0.0, 0.0, 0.3]]))
    assert flat.durations()[0] == pytest.approx(0.3 / 2.0, rel=1e-14)
    assert flat.elapsed(np.array([0]), np.array([0.5]))[0] == pytest.approx(0.075, rel=1e-14)


def test_the_time_shape_is_the_time_fraction_at_the_middle_clipped():
    """c = 4 (t(1/2) / t(1) - 1/2), in [-0.9, 0.9]: 0 where x is constant; positive where the interval is
    slow at first (x rising), negative where it slows down; the clip where the speed nearly vanishes."""
    cases = np.array([
        [4.0, 0.0, 0.0, 0.0, 0.0, 0.3],  # constant x: half the time at half the interval
        [1.0, 2.0, 2.0, 0.0, 0.0, 0.5],  # x from 1 to 3
        [3.0, -2.0, -2.0, 0.0, 0.0, 0.5],  # x from 3 to 1
        [1e-6, 0.0, 2.0, 0.0, 0.0, 0.5],  # x = 1e-6 + theta^2: from (almost) rest, most of the time early
    ])
    law = law_of(cases)
    c = law.time_shape()
    half = [quad(lambda a, k=k: x_of(a, *cases[k, :4], 0.0, cases[k, 5]) ** -0.5, 0.0, 0.5)[0]
            / quad(lambda a, k=k: x_of(a, *cases[k, :4], 0.0, cases[k, 5]) ** -0.5, 0.0, 1.0)[0] for k in range(3)]
    assert c[0] == pytest.approx(0.0, abs=1e-14)
    assert c[1] == pytest.approx(4.0 * (half[1] - 0.5), rel=1e-9) and c[1] > 0.0
    assert c[2] == pytest.approx(4.0 * (half[2] - 0.5), rel=1e-9) and c[2] < 0.0
    assert 4.0 * (half[1] - 0.5) < 0.9 and c[3] == 0.9
    falling = law_of(np.array([[1.0 + 1e-6, -2.0, 0.0, 0.0, 0.0, 0.5]]))  # x = (1 - theta)^2 + 1e-6: to (almost) rest
    assert falling.time_shape()[0] == -0.9


def test_the_map_of_each_sample_is_its_own_pieces():
    maps = [RestMap(0.0, 1.0), RestMap(1.0, 3.0)]
    law = dataclasses.replace(law_of(np.tile(CASES[2], (4, 1))), piece=np.array([0, 0, 1, 1]), maps=maps)
    i = np.array([3, 0, 2, 1])
    xi = np.array([2.5, 0.1, 1.2, 0.7])
    got = law.map_derivatives(i, xi)
    for j, k in enumerate([1, 0, 1, 0]):
        expected = maps[k].derivatives(xi[j : j + 1])
        for o in range(4):
            assert got[o][j] == pytest.approx(float(expected[o][0]), rel=1e-14, abs=1e-14)
    only = law.map_derivatives(np.array([0, 1]), np.array([0.2, 0.3]))  # the second piece has no sample
    assert only[0] == pytest.approx(maps[0].derivatives(np.array([0.2, 0.3]))[0])


@pytest.fixture(scope="module")
def jerk_plan():
    return plan_contour(dataclasses.replace(load_task(SIGMA / "case1.toml"), jerk_limit=np.array([5.0, 5.0])), 60)


def test_the_plans_grid_times_are_the_laws_durations_and_its_sdd_their_mean(jerk_plan):
    plan = jerk_plan
    assert isinstance(plan, ThirdOrderPlan)
    np.testing.assert_allclose(np.diff(plan.t_grid), plan.law.durations(), rtol=1e-14)
    assert plan.t_grid[0] == 0.0 and plan.tf == plan.t_grid[-1]
    np.testing.assert_allclose(plan.sdd, np.diff(plan.sd) / np.diff(plan.t_grid), rtol=1e-14)


def test_a_state_at_a_time_is_the_law_there_through_the_map(jerk_plan):
    """t = t_i + f dt_i (Newton on t(theta)); s = s(xi), s' = s_xi sqrt(x), s'' = s_xi u + s_xixi x,
    s''' = s_xi w sqrt(x) + 3 s_xixi sqrt(x) u + s_xixixi x sqrt(x), at xi = xi_i + theta Delta_i."""
    plan = jerk_plan
    law = plan.law
    n = plan.gridpoints.size - 1
    i = np.repeat(np.arange(n), 5)
    f = np.tile([0.0, 0.1, 0.5, 0.93, 1.0], n)
    t, s, sd, sdd, sddd = plan.path_states(i, f)
    span = np.diff(plan.t_grid)[i]
    np.testing.assert_allclose(t, plan.t_grid[i] + f * span, rtol=1e-13, atol=1e-15)
    # theta from t: the time is the law's elapsed time
    lo, hi = np.zeros(i.size), np.ones(i.size)
    for _ in range(60):  # bisection, every sample at once
        mid = 0.5 * (lo + hi)
        early = law.elapsed(i, mid) < f * span
        lo, hi = np.where(early, mid, lo), np.where(early, hi, mid)
    theta = 0.5 * (lo + hi)
    theta[f == 0.0], theta[f == 1.0] = 0.0, 1.0
    xi = law.xi[i] + theta * law.step[i]
    d0, d1, d2, d3 = law.map_derivatives(i, xi)
    x, u, w = law.x(i, theta), law.u(i, theta), law.w(i, theta)
    v = np.sqrt(x)
    np.testing.assert_allclose(s, np.clip(d0, plan.gridpoints[i], plan.gridpoints[i + 1]), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(sd, d1 * v, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sdd, d1 * u + d2 * x, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(sddd, d1 * w * v + 3 * d2 * v * u + d3 * x * v, rtol=1e-7, atol=1e-9)
    np.testing.assert_array_equal(s[f == 1.0], np.clip(s[f == 1.0], plan.gridpoints[i + 1][f == 1.0], None))
    assert np.all((s >= plan.gridpoints[i]) & (s <= plan.gridpoints[i + 1]))
    assert sd[0] == 0.0 and sdd[0] == 0.0  # rest at the start, by construction


def test_the_states_are_derivatives_of_each_other_in_time(jerk_plan):
    """Central differences of s(t), s'(t), s''(t) from the plan itself give s', s'', s''' (inside intervals)."""
    plan = jerk_plan
    n = plan.gridpoints.size - 1
    i = np.arange(0, n, 3)
    f = np.full(i.size, 0.5)
    span = np.diff(plan.t_grid)[i]
    h = 1e-4
    _, s, sd, sdd, sddd = plan.path_states(i, f)
    after, before = plan.path_states(i, f + h / span), plan.path_states(i, f - h / span)
    for k, derivative in ((1, sd), (2, sdd), (3, sddd)):
        central = (after[k] - before[k]) / (2 * h)
        scale = np.abs(derivative).max()
        np.testing.assert_allclose(central, derivative, atol=1e-5 * scale + 1e-9)


def test_a_state_at_an_intervals_end_is_at_its_end_time_exactly(jerk_plan):
    plan = jerk_plan
    n = plan.gridpoints.size - 1
    i = np.arange(n)
    t, s, *_ = plan.path_states(i, np.ones(n))
    np.testing.assert_array_equal(t, plan.t_grid[1:])
    t0, s0, *_ = plan.path_states(i, np.zeros(n))
    np.testing.assert_array_equal(t0, plan.t_grid[:-1])
    np.testing.assert_allclose(s0, plan.gridpoints[:-1], rtol=1e-12, atol=1e-14)
    # a scalar fraction for every sample, and a 2-D array of intervals
    t2, *_ = plan.path_states(np.array([[1, 2], [3, 4]]), 0.5)
    np.testing.assert_allclose(t2, plan.t_grid[1:5] + 0.5 * np.diff(plan.t_grid)[1:5], rtol=1e-13)
