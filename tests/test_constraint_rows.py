"""The rows toppra gets, against closed forms for SIGMA; the rest margin against an LP; time scaling.

For SIGMA (M = I, F = 0, J = [I; 0]) the torque along the path is
T = P' u + P'' x - f n on the contact piece (5.14)-(5.16), (5.19)-(5.21).
P', P'' and n are written here from the task's geometry alone (lines, the
quadratic blends through p0, p1 tangent to the arc, the arc theta(s)), not
from the package's segments. Every block of every interpolation row must
equal the closed form to 1e-12 (rounding of the trigonometry), but the
interpolated midpoint on the arc, within the quintic's error bound.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from toppra_contact import ContactTorqueConstraint, Cylinder, JointPath, Robot, constant_force, contour_path
from toppra_contact.constraints.rows import rest_margin
from toppra_contact.planning.planner import make_gridpoints
from toppra_contact.constraints.scaling import TimeScaled

from .conftest import SIGMA


@pytest.fixture(scope="module")
def sigma():
    return Robot.from_urdf(SIGMA / "sigma.urdf", "tool")


def closed_form(center, radius, p0, theta1, theta2, pf, sense, approach):
    """s1, s2, sf and P'(s), P''(s), n(s) (or None off contact) on each piece, from the geometry only."""
    p1 = center + radius * np.array([np.cos(theta1), np.sin(theta1), 0.0])
    p2 = center + radius * np.array([np.cos(theta2), np.sin(theta2), 0.0])
    s1 = np.linalg.norm(p1 - p0)
    s2 = s1 + radius * abs(theta2 - theta1)
    sf = s2 + np.linalg.norm(pf - p2)

    def arc(s):
        th = theta1 + sense * (s - s1) / radius
        t = sense * np.array([-np.sin(th), np.cos(th), 0.0])
        n = np.array([np.cos(th), np.sin(th), 0.0])
        return t, -n / radius, n

    t1, _, _ = arc(s1)
    t2, _, _ = arc(s2)

    def approach_piece(s):
        if approach == "line":
            return (p1 - p0) / s1, np.zeros(3), None
        # P(s) = p1 + t1 (s - s1) + (p0 - p1 + t1 s1)(s - s1)^2 / s1^2
        k = (p0 - p1 + t1 * s1) / s1**2
        return t1 + 2.0 * k * (s - s1), 2.0 * k, None

    def retract_piece(s):
        L = sf - s2
        if approach == "line":
            return (pf - p2) / L, np.zeros(3), None
        k = (pf - p2 - t2 * L) / L**2
        return t2 + 2.0 * k * (s - s2), 2.0 * k, None

    return (s1, s2, sf), (approach_piece, arc, retract_piece)


def torque_coefficients(pieces, on_grid, s, side, force):
    """(a, b, c) of T = a u + b x + c at s; at the breakpoints s1, s2 the side picks the piece."""
    s1, s2 = on_grid
    inside = (s < s1 or (s == s1 and side == "left"), s > s2 or (s == s2 and side == "right"))
    piece = pieces[0] if inside[0] else pieces[2] if inside[1] else pieces[1]
    dp, ddp, n = piece(s)
    c = np.zeros(3) if n is None else -force * n
    return dp[:2], ddp[:2], c[:2]


CASES = {
    "paper case 1": dict(center=[0.0, 1.5, 0.0], radius=0.5, p0=[0.4, 0.8, 0.0], pf=[0.4, 0.8, 0.0],
                         theta=(np.arctan2(1.0173 - 1.5, 0.1303), np.arctan2(1.1654 - 1.5, 0.3716)),
                         direction="ccw", approach="line", force=1.0, limit=[1.0, 1.0]),
    "other circle, cw, quadratic": dict(center=[0.3, 1.2, 0.0], radius=0.4, p0=[0.9, 0.6, 0.0], pf=[-0.2, 0.6, 0.0],
                                        theta=(-0.6, -1.9), direction="cw",
                                        approach="quadratic", force=0.7, limit=[0.8, 1.5]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_every_interpolation_row_matches_the_closed_form(sigma, name):
    k = CASES[name]
    center, p0, pf = (np.array(k[x], float) for x in ("center", "p0", "pf"))
    th1, th2 = k["theta"]
    sense = 1.0 if k["direction"] == "ccw" else -1.0
    if sense * (th2 - th1) < 0:
        th2 += sense * 2 * np.pi
    breaks, pieces = closed_form(center, k["radius"], p0, th1, th2, pf, sense, k["approach"])
    surface = Cylinder(center, [0.0, 0.0, 1.0], k["radius"])
    entry = center + k["radius"] * np.array([np.cos(th1), np.sin(th1), 0.0])
    exit = center + k["radius"] * np.array([np.cos(th2), np.sin(th2), 0.0])
    cart = contour_path(surface, p0, entry, exit, pf, k["approach"], k["direction"])
    np.testing.assert_allclose(cart.breakpoints[1:], breaks, rtol=1e-12)
    on_grid = cart.breakpoints[1:3]  # the grid holds these values exactly: they choose the pieces
    grid = make_gridpoints(cart.breakpoints, 61)
    limit = np.array(k["limit"])
    con = ContactTorqueConstraint(limit, constant_force(k["force"]))
    a, b, c, F, h, _, _ = con.compute_constraint_params(JointPath(sigma, cart), grid)
    np.testing.assert_array_equal(h, 1.0)  # |v| <= 1 with v = T / limit
    r, f = k["radius"], k["force"]
    for i in range(grid.size - 1):
        d = grid[i + 1] - grid[i]
        a0, b0, c0 = torque_coefficients(pieces, on_grid, grid[i], "right", k["force"])
        a1, b1, c1 = torque_coefficients(pieces, on_grid, grid[i + 1], "left", k["force"])
        am, bm, cm = torque_coefficients(pieces, on_grid, grid[i] + d / 2, "right", k["force"])
        blocks = [
            (a0, b0, c0),  # T at s_i
            (a1 + 2 * d * b1, b1, c1),  # T at s_i+1 with x_i+1 = x_i + 2 delta u
        ]
        middle = (am + d * bm, bm, cm)  # T at the midpoint with x_m = x_i + delta u
        # the Bernstein control point P = 2 T_m - (T_0 + T_1)/2 of the quadratic through the three
        blocks.append(tuple(2 * m - 0.5 * (p + q) for m, p, q in zip(middle, blocks[0], blocks[1])))
        # the midpoint is interpolated by the quintic through six gridpoints of its piece: exact on the
        # lines and quadratic blends, off by at most 0.021 d^6 max |6th derivative| on the arc (an even
        # grid), where P' = t, P'' = -n / r and f n have sixth derivatives of size 1/r^6, 1/r^7, f/r^6
        on_arc = on_grid[0] <= grid[i] < on_grid[1]

        def bound(m6):
            return 1e-12 + (0.021 * d**6 * m6 / limit if on_arc else 0.0)

        # P weighs T_m by 2
        tolerance = [(1e-12, 1e-12, 1e-12)] * 2 + [(2 * bound(r**-6 + d * r**-7), 2 * bound(r**-7), 2 * bound(f * r**-6))]
        for j, ((aa, bb, cc), (ta, tb, tc)) in enumerate(zip(blocks, tolerance)):
            cols = slice(2 * j, 2 * j + 2)
            assert np.all(np.abs(a[i, cols] - aa / limit) <= ta), (i, j)
            assert np.all(np.abs(b[i, cols] - bb / limit) <= tb), (i, j)
            assert np.all(np.abs(c[i, cols] - cc / limit) <= tc), (i, j)


def test_bernstein_rows_keep_the_quadratic_inside_the_box():
    """If T_0, T_1 and P = 2 T_m - (T_0 + T_1)/2 are in [-1, 1], the quadratic through T_0, T_m, T_1 is too.

    Exhaustive over random triples: the rows' condition is sufficient, and it is
    tight where the quadratic's extremum is an end (P between T_0 and T_1 or the
    quadratic monotone): there the rows admit the quadratics that touch 1.
    """
    rng = np.random.default_rng(0)
    t0, tm, t1 = rng.uniform(-1.2, 1.2, (3, 200000))
    control = 2.0 * tm - 0.5 * (t0 + t1)
    rows_ok = np.all(np.abs([t0, t1, control]) <= 1.0, axis=0)
    sigma = np.linspace(0.0, 1.0, 201)[:, None]
    quadratic = t0 * (1 - sigma) ** 2 + 2 * control * sigma * (1 - sigma) + t1 * sigma**2
    np.testing.assert_allclose(quadratic[100], tm, atol=1e-12)  # the quadratic through T_m
    assert rows_ok.sum() > 10000
    assert np.abs(quadratic[:, rows_ok]).max() <= 1.0 + 1e-12
    assert np.abs(quadratic[:, rows_ok]).max() >= 1.0 - 1e-3


@pytest.mark.parametrize("sign, u_bounds", [(0, (None, None)), (-1, (None, 0.0)), (1, (0.0, None))])
def test_rest_margin_closed_form_against_an_lp(sign, u_bounds):
    """max over u (any, u <= 0, u >= 0) of min_i (1 - |a_i u + c_i|): the pairwise formula equals the LP
    max t s.t. |a u + c| <= 1 - t, u in its half-line."""
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 6):
        a = rng.normal(size=(40, n)) * rng.choice([0.0, 1.0], size=(40, n), p=[0.2, 0.8])
        c = rng.uniform(-1.5, 1.5, size=(40, n))
        closed = rest_margin(a, c, sign)
        for i in range(40):
            # variables (u, t): maximise t s.t. a u + c + t <= 1, -(a u + c) + t <= 1, t <= 1
            A = np.vstack([np.column_stack([a[i], np.ones(n)]), np.column_stack([-a[i], np.ones(n)])])
            b = np.concatenate([1.0 - c[i], 1.0 + c[i]])
            res = linprog([0.0, -1.0], A_ub=A, b_ub=b, bounds=[u_bounds, (None, 1.0)], method="highs")
            assert res.status == 0
            assert closed[i] == pytest.approx(res.x[1], abs=1e-9)


def test_time_scaling_changes_only_units(sigma):
    """The same instance solved with x_ref = 1 and x_ref = 3.7: the same x = sd^2.

    Up to toppra's margin: it lowers each x_i+1 by at most 1e-8 in its scaled
    units, 1e-8 x_ref in x, once per step; so the tolerance is N 1e-8 x_ref.
    """
    import toppra

    cart = contour_path(Cylinder([0.0, 1.5, 0.0], [0, 0, 1], 0.5), [0.4, 0.8, 0.0], [0.1303, 1.0173, 0.0],
                        [0.3716, 1.1654, 0.0], None, "quadratic")
    joint = JointPath(sigma, cart)
    grid = make_gridpoints(cart.breakpoints, 200)
    con = ContactTorqueConstraint([1.0, 1.0], constant_force(1.0))
    sds = []
    for x_ref in (1.0, 3.7):
        inst = toppra.algorithm.TOPPRA([TimeScaled(con, x_ref)], joint, gridpoints=grid, solver_wrapper="seidel")
        sds.append(inst.compute_parameterization(0.0, 0.0)[1] * np.sqrt(x_ref))
    np.testing.assert_allclose(sds[0] ** 2, sds[1] ** 2, atol=grid.size * 1e-8 * 3.7)
    assert not np.array_equal(sds[0], sds[1])  # the two solves really differ in units


@pytest.mark.parametrize("case", ["case1_task", "case2_task"])
def test_plans_scale_exactly_with_the_limits(case, request):
    """Torque limits and force times k: the same path in time / sqrt(k). tf sqrt(k) is the same from k = 1e-7 to 1e3.

    Before the time scaling toppra's absolute margins made this 1.6 % off at 1e-3
    and 2.3x too slow at 1e9; the tolerance is 1e-6 relative (toppra's margin
    of 1e-8 per step on x in its scaled units, at 400 gridpoints).
    """
    from toppra_contact import plan_contour

    from .conftest import replace_task

    task = request.getfixturevalue(case)
    reference = plan_contour(task, 400).tf
    for k in (1e-7, 1e-3, 1e3):
        scaled = replace_task(task, torque_limit=task.torque_limit * k, normal_force=1.0 * k)
        plan = plan_contour(scaled, 400)
        assert plan.tf * np.sqrt(k) == pytest.approx(reference, rel=1e-6)
        assert np.abs(plan.sample(3)["tau"]).max() <= k * (1 + 1e-6)


def test_midpoint_weights_reproduce_polynomials_piece_by_piece():
    """On an uneven grid cut into pieces of 1, 2, 3, 5 and 9 intervals, each piece's midpoints come
    from its own gridpoints only: a polynomial of degree below the nodes a piece has is reproduced
    to rounding, and another piece's values (here a jump) never leak in. The short pieces' unused
    nodes divide by 0 on the way (their weights are then set to 0): no RuntimeWarning may reach the
    user, and every weight is finite."""
    import warnings

    from toppra_contact.constraints.rows import STENCIL, midpoint_weights

    rng = np.random.default_rng(3)
    sizes = [1, 2, 3, 5, 9]
    cuts = np.concatenate([[0], np.cumsum(sizes)])
    grid = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, cuts[-1])]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        nodes, weights, at_end = midpoint_weights(grid, cuts)
    assert np.isfinite(weights).all()
    mid = 0.5 * (grid[:-1] + grid[1:])
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    for p, (lo, hi) in enumerate(zip(cuts[:-1], cuts[1:])):
        degree = min(STENCIL, hi - lo + 1) - 1
        coefficients = rng.normal(size=degree + 1)
        jump = 100.0 * p  # a different offset on every piece: a node from a neighbour would show
        values = np.polynomial.polynomial.polyval(grid, coefficients) + jump
        rows = slice(lo, hi)
        estimate = (weights[rows] * values[nodes[rows]]).sum(axis=1)
        exact = np.polynomial.polynomial.polyval(mid[rows], coefficients) + jump
        np.testing.assert_allclose(estimate, exact, rtol=1e-9, atol=1e-9)
        assert np.all((nodes[rows] >= lo) & (nodes[rows] <= hi))
        assert np.array_equal(at_end[rows], nodes[rows] == hi)


def test_midpoint_stencil_is_centred_on_each_interval():
    """The quintic of each midpoint goes through the gridpoints i - 2 ... i + 3, shifted only to stay in its piece.

    For v(s) = s^6 the quintic's error at the midpoint m is exactly the node polynomial
    prod_j (m - s_j) (the sixth derivative is 6!): on an even grid of step 1, -(2.5 * 1.5 * 0.5)^2
    = -3.515625 for a centred stencil, -(3.5 * 2.5 * 1.5 * 0.5^2 * 1.5) = -4.921875 shifted by one,
    -14.765625 at a piece's first and last interval. Any other stencil gives another error.
    """
    from toppra_contact.constraints.rows import midpoint_weights

    n = 30
    grid = np.arange(n + 1, dtype=float)
    cuts = np.array([0, 12, n])  # two pieces, of 12 and 18 intervals
    nodes, weights, _ = midpoint_weights(grid, cuts)
    mid = grid[:-1] + 0.5
    error = mid**6 - (weights * grid[nodes] ** 6).sum(axis=1)
    expected = np.empty(n)
    for i in range(n):
        lo, hi = (0, 12) if i < 12 else (12, n)
        first = min(max(i - 2, lo), hi - 5)
        expected[i] = np.prod(mid[i] - grid[first : first + 6])
    np.testing.assert_allclose(error, expected, rtol=1e-9)
    assert error[5] == pytest.approx(-3.515625, rel=1e-9)  # interior: centred
    assert error[0] == pytest.approx(-14.765625, rel=1e-9) and error[11] == pytest.approx(-14.765625, rel=1e-9)


@pytest.mark.parametrize("dense_below", [0, 10**9])
def test_midpoint_rows_take_each_pieces_own_values(monkeypatch, dense_below):
    """The midpoint rows (dense product at small grids, sparse at large ones: both forced here) are
    the stencil sums of the gridpoint rows of the interval's own piece: at a breakpoint the left-hand
    row for the piece that ends there, the right-hand one for the piece that starts there."""
    from toppra_contact.constraints import rows as R

    monkeypatch.setattr(R, "DENSE_STENCIL_BELOW", dense_below)
    rng = np.random.default_rng(5)
    n, nq, inner, kinks = 40, 3, np.array([14]), np.array([25])  # interval 14 ends at the breakpoint s_15
    grid = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, n)]))
    samples = R.Rows(*(rng.normal(size=(n + 2, nq)) for _ in range(3)))  # N + 1 starts, then s_15 from the left
    got = R.GridRows.from_samples(grid, samples, inner, kinks)
    cuts = np.array([0, 15, 25, n])
    nodes, weights, _ = R.midpoint_weights(grid, cuts)
    for field in ("a", "b", "c"):
        values = getattr(samples, field)
        expected = np.empty((n, nq))
        for i in range(n):
            left = i < 15  # intervals 0 ... 14 end at or before the breakpoint
            rows = [n + 1 if (left and g == 15) else g for g in nodes[i]]
            assert left or all(g >= 15 for g in nodes[i])
            expected[i] = weights[i] @ values[rows]
        np.testing.assert_allclose(getattr(got.mid, field), expected, rtol=1e-13, atol=1e-13)
        end = values[1 : n + 1].copy()
        end[14] = values[n + 1]
        np.testing.assert_array_equal(getattr(got.end, field), end)
