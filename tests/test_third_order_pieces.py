"""The third-order program's pieces (planning/third_order_program.py), on programs written out here.

Each piece against its definition: z = (x_0..x_N, u_0..u_N, m_0..m_N-1); the maps z -> x, u, w at a
fraction of every interval against the law (planning/third_order_plan.py, tested on its own in
tests/test_third_order_law.py); a row's Bernstein coefficients against those of the quartic through
its five node values, found by numpy's polynomial fit and the power-to-Bernstein formula
b_j = sum_i C(j, i) / C(4, i) a_i; the third-order rows' values at the nodes. The solver on a toy
piece whose optimum is known: xi in [0, 1], the cap x <= 1 (s'^2 at most 1), |u| <= 2 and a jerk-like
row |sqrt(x) w / 2| <= 1, free ends: the optimum is x = 1, u = 0, time 1. And on a piece of the
planner's own (SIGMA's jerk-limited approach), IPOPT and FATROP agree.

Written for the mutants of third_order_program.py (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import dataclasses
import math
import re
import time

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy import sparse

from toppra_contact import DynamicsError, SolverError, load_task, plan_contour
from toppra_contact.constraints.third_order import NODES, CubicRows, LinearRows
from toppra_contact.planning import third_order_program as tp
from toppra_contact.planning.rest_map import RestMap

from .conftest import SIGMA


def z_of(x, u, m) -> np.ndarray:
    return np.concatenate([x, u, m])


def test_a_pieces_variables_are_x_then_u_then_the_bumps():
    xi = np.array([0.0, 0.25, 0.75, 1.0])
    z = z_of([1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], [9.0, 10.0, 11.0])
    law = tp.local_law(xi, z, np.array([0.1, 0.2, 0.3]))
    assert law.piece.tolist() == [0, 0, 0] and law.xi.tolist() == [0.0, 0.25, 0.75]
    assert law.step.tolist() == [0.25, 0.5, 0.25]
    assert law.x0.tolist() == [1.0, 2.0, 3.0] and law.u0.tolist() == [5.0, 6.0, 7.0] and law.u1.tolist() == [6.0, 7.0, 8.0]
    assert law.bump.tolist() == [9.0, 10.0, 11.0] and law.shape.tolist() == [0.1, 0.2, 0.3]
    solved = tp.PieceSolution(RestMap(0.0, 1.0), xi, z[:4], z[4:8], z[8:], np.array([0.1, 0.2, 0.3]))
    other = solved.law(2)
    assert other.piece.tolist() == [2, 2, 2]
    for name in ("xi", "step", "x0", "u0", "u1", "bump", "shape"):
        np.testing.assert_array_equal(getattr(other, name), getattr(law, name), err_msg=name)
    assert solved.law().piece.tolist() == [0, 0, 0]
    assert tp._columns(3, np.array([0, 2])) == (pytest.approx([0, 2]), pytest.approx([4, 6]), pytest.approx([5, 7]),
                                                 pytest.approx([8, 10]))


def test_forms_put_each_coefficient_on_its_intervals_variable():
    n = 3
    z = np.arange(1.0, 3 * n + 3)  # 11 variables
    A = tp._forms(n, np.array([2, 0]), (np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]), 0.5))
    assert A.shape == (2, 3 * n + 2)
    # row 0 reads interval 2: x_2 = z[2], u_2 = z[6], u_3 = z[7], m_2 = z[10]; row 1 interval 0
    assert (A @ z).tolist() == [1 * 3 + 3 * 7 + 5 * 8 + 0.5 * 11, 2 * 1 + 4 * 5 + 6 * 6 + 0.5 * 9]
    first = tp._forms(n, np.array([0]), (1.0, 1.0, 1.0, 1.0))  # rows of the first interval: still all of z's columns
    assert first.shape == (1, 3 * n + 2) and (first @ z).tolist() == [1 + 5 + 6 + 9]


def test_node_maps_give_the_laws_x_u_and_w_at_each_fraction():
    rng = np.random.default_rng(3)
    n = 4
    xi = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 0.4, n))])
    step, shape = np.diff(xi), rng.uniform(-0.5, 0.5, n)
    z = z_of(rng.uniform(1.0, 2.0, n + 1), rng.uniform(-1.0, 1.0, n + 1), rng.uniform(-1.0, 1.0, n))
    law = tp.local_law(xi, z, shape)
    thetas = np.array([0.0, 0.3, 1.0])
    X, U, W = tp._node_maps(step, shape, thetas)
    assert len(X) == len(U) == len(W) == 3
    every = np.arange(n)
    for k, th in enumerate(thetas):
        np.testing.assert_allclose(X[k] @ z, law.x(every, np.full(n, th)), rtol=1e-13)
        np.testing.assert_allclose(U[k] @ z, law.u(every, np.full(n, th)), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(W[k] @ z, law.w(every, np.full(n, th)), rtol=1e-13, atol=1e-13)
    X5, _, _ = tp._node_maps(step, shape)  # the five nodes by default
    assert len(X5) == 5
    np.testing.assert_allclose(X5[4] @ z, law.x(every, np.ones(n)), rtol=1e-13)


def test_a_sparse_matrix_becomes_a_casadi_matrix_of_the_same_entries_and_sparsity():
    m = sparse.csr_matrix(np.array([[0.0, 2.0, 0.0], [1.5, 0.0, -3.0]]))
    d = tp._dm(m[:, [2, 0, 1]])  # unsorted indices after the column shuffle
    np.testing.assert_array_equal(np.array(d), [[0.0, 0.0, 2.0], [-3.0, 1.5, 0.0]])
    assert d.nnz() == 3 and d.shape == (2, 3)


def bernstein_of_quartic(values: np.ndarray) -> np.ndarray:
    """The Bernstein coefficients of the quartic through (k / 4, values[k]): power coefficients by numpy's
    exact fit, then b_j = sum_{i <= j} C(j, i) / C(4, i) a_i."""
    a = Polynomial.fit(NODES, values, 4, domain=[0.0, 1.0], window=[0.0, 1.0]).coef
    return np.array([sum(math.comb(j, i) / math.comb(4, i) * a[i] for i in range(j + 1)) for j in range(5)])


def toy_rows(n: int, cap_upper: float = 1.0) -> tuple[LinearRows, CubicRows]:
    """The toy piece's rows: a cap b x <= 1 (b = 1), a box |u| <= 2 (a = 1), and |sqrt(x) w / 2| <= 1."""
    zero, one = np.zeros((n, 5, 1)), np.ones((n, 5, 1))
    linear = LinearRows(np.concatenate([zero, one], axis=2), np.concatenate([one, zero], axis=2), np.zeros((n, 5, 2)),
                        np.array([-np.inf, -2.0]), np.array([cap_upper, 2.0]), [("velocity", 0), ("acceleration", None)])
    cubic = CubicRows(zero.copy(), zero.copy(), 0.5 * one, zero.copy(), [("jerk", 1)])
    return linear, cubic


def test_linear_rows_are_the_bernstein_coefficients_of_each_rows_quartic_at_every_interval():
    """Row (i, j, col): the j-th Bernstein coefficient of the quartic through a u + b x + c at the five nodes;
    j = 4 (the interval's end) only where it is a breakpoint or the last interval (elsewhere it is the next
    interval's j = 0)."""
    rng = np.random.default_rng(7)
    n, m = 3, 2
    rows = LinearRows(rng.normal(size=(n, 5, m)), rng.normal(size=(n, 5, m)), rng.normal(size=(n, 5, m)),
                      np.array([-1.0, -np.inf]), np.array([1.0, 2.0]), [("torque", 0), ("torque", 1)])
    xi = np.array([0.0, 0.2, 0.5, 1.0])
    step, shape = np.diff(xi), np.array([0.2, -0.1, 0.0])
    M, const, lower, upper, interval, col = tp._linear_rows(rows, step, shape, np.array([0]))
    z = z_of(rng.uniform(1.0, 2.0, n + 1), rng.normal(size=n + 1), rng.normal(size=n))
    law = tp.local_law(xi, z, shape)
    # rows kept: j = 0..3 everywhere, j = 4 at interval 0 (a breakpoint) and 2 (the last), for each column
    assert M.shape == (m * (4 * n + 2), 3 * n + 2) and sorted(set(interval.tolist())) == [0, 1, 2]
    got = M @ z + const
    seen = 0
    for i in range(n):
        th = NODES
        values = rows.a[i] * law.u(np.full(5, i), th)[:, None] + rows.b[i] * law.x(np.full(5, i), th)[:, None] + rows.c[i]
        for c in range(m):
            expected = bernstein_of_quartic(values[:, c])
            mine = (interval == i) & (col == c)
            count = 5 if i in (0, 2) else 4
            assert mine.sum() == count
            np.testing.assert_allclose(got[mine], expected[:count], rtol=1e-11, atol=1e-11)
            assert np.all(lower[mine] == rows.lower[c]) and np.all(upper[mine] == rows.upper[c])
            seen += count
    assert seen == got.size


def test_a_row_that_no_motion_changes_is_checked_and_left_out():
    """Where a row's coefficients all vanish (s' = s'' = 0 at a rest) it is dropped if it holds, and named if
    it is broken (beyond 1e-7)."""
    n = 2
    a, b = np.ones((n, 5, 2)), np.ones((n, 5, 2))
    a[0, :2, 1] = b[0, :2, 1] = 0.0  # column 1 dead at interval 0's first two nodes: a rest at xi = 0
    c = np.zeros((n, 5, 2))
    rows = LinearRows(a, b, c, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), [("torque", 0), ("acceleration", 2)])
    # Bernstein coefficient 0 is the node value itself: only it is dead (coefficient 1 mixes in node 2)
    M, const, *_ = tp._linear_rows(rows, np.array([0.5, 0.5]), np.zeros(n), np.array([], dtype=int))
    assert M.shape[0] == 2 * (4 * n + 1) - 1
    broken = dataclasses.replace(rows, c=np.where((np.arange(5) < 2)[None, :, None], 1.0 + 2e-7, 0.0) * np.ones((n, 5, 2)))
    with pytest.raises(DynamicsError) as error:
        tp._linear_rows(broken, np.array([0.5, 0.5]), np.zeros(n), np.array([], dtype=int))
    assert str(error.value) == ("the acceleration limit of joint 3 is broken at a rest point of the path, where no "
                                "motion can help: raise the limit or change the path")
    below = dataclasses.replace(broken, c=-broken.c, names=[("torque", 0), ("tool_speed", None)])
    with pytest.raises(DynamicsError, match=r"^the tool_speed limit is broken at a rest point"):
        tp._linear_rows(below, np.array([0.5, 0.5]), np.zeros(n), np.array([], dtype=int))
    within = dataclasses.replace(rows, c=np.where((np.arange(5) < 2)[None, :, None], 1.0 + 5e-8, 0.0) * np.ones((n, 5, 2)))
    tp._linear_rows(within, np.array([0.5, 0.5]), np.zeros(n), np.array([], dtype=int))


@pytest.fixture
def toy():
    n = 6
    xi = np.linspace(0.0, 1.0, n + 1)
    linear, cubic = toy_rows(n)
    program = tp.PieceProgram(RestMap(0.0, 1.0), xi, [linear], [cubic], np.array([], dtype=int), np.zeros(n), np.full(n + 1, 4.0))
    return program, linear, cubic


def test_the_programs_rows_values_and_their_use_of_their_bounds(toy):
    program, linear, cubic = toy
    n = 6
    assert program.n == n and program.step == pytest.approx(np.full(n, 1 / 6))
    assert program.bump_scale == pytest.approx(np.full(n, 1 / 36))
    rows = 4 * n + 1
    assert program.lin_M.shape == (2 * rows, 3 * n + 2) and program.lin_c.shape == (2 * rows,)
    assert program.lin_names.count(("velocity", 0)) == rows and program.lin_names.count(("acceleration", None)) == rows
    np.testing.assert_array_equal(program.lin_group, [0 if name == ("velocity", 0) else 1 for name in program.lin_names])
    assert program.cub_names == [("jerk", 1)] * n and program.cub_interval.tolist() == list(range(n))
    assert program.cub_group.tolist() == [0] * n
    # a point: x = 1 + xi^2 / 2 sampled at the gridpoints, u from the law's continuity, m = 0
    x = np.linspace(1.0, 1.5, n + 1)
    u = np.full(n + 1, 0.25)  # x rises 0.5 / 6 per interval: 2 Delta u = 1/12 with Delta = 1/6
    z = z_of(x, u, np.zeros(n))
    values = program.linear_values(z)
    cap = np.array([name == ("velocity", 0) for name in program.lin_names])
    assert values[cap].min() >= 1.0 - 1e-12 and values[cap].max() == pytest.approx(1.5)
    np.testing.assert_allclose(values[~cap], 0.25, rtol=1e-12)
    lin_bad, cub_bad = program.violation(z)
    np.testing.assert_allclose(lin_bad[cap], values[cap] - 1.0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(lin_bad[~cap], 0.25 - 2.0, rtol=1e-12)
    lin_use, cub_use = program.usage(z)
    np.testing.assert_allclose(lin_use[cap], values[cap], rtol=1e-12)  # a cap: v itself
    np.testing.assert_allclose(lin_use[~cap], 0.25, rtol=1e-12)  # a box: |v|
    assert program.usage(-z)[0][~cap] == pytest.approx(0.25)  # |v| of a box row, v = -0.25
    np.testing.assert_allclose(program.violation(-z)[0][~cap], 0.25 - 2.0, rtol=1e-12)  # its lower side: -2 - v
    # third-order rows: sqrt(x) w / 2 at the nodes; u constant, so w = 0 and the rows are 0
    np.testing.assert_allclose(program.cubic_values(z), 0.0, atol=1e-14)
    np.testing.assert_allclose(cub_bad, -1.0, atol=1e-14)
    np.testing.assert_allclose(cub_use, 0.0, atol=1e-14)
    # a bend: u from -1 to 1 across each interval's nodes (u_i alternating), w = (u_i+1 - u_i) / Delta
    zb = z_of(np.ones(n + 1) * 4.0, np.array([(-1.0) ** i for i in range(n + 1)]), np.zeros(n))
    law = tp.local_law(program.xi, zb, program.shape)
    every = np.arange(n)
    nodes = np.stack([0.5 * np.sqrt(np.maximum(law.x(every, np.full(n, th)), 0.0)) * law.w(every, np.full(n, th))
                      for th in NODES], axis=1)
    expected = np.stack([bernstein_of_quartic(v) for v in nodes])
    np.testing.assert_allclose(program.cubic_values(zb), expected, rtol=1e-11)
    np.testing.assert_allclose(program.violation(zb)[1], np.abs(expected).max(axis=1) - 1.0, rtol=1e-11)
    np.testing.assert_allclose(program.usage(zb)[1], np.abs(expected).max(axis=1), rtol=1e-11)
    # the interval's end x(1), and x_i + Delta u_i
    np.testing.assert_allclose(program.ends @ zb, law.x(every, np.ones(n)), rtol=1e-13)
    np.testing.assert_allclose(program.P @ zb, zb[:n] + program.step * zb[n + 1 : 2 * n + 1], rtol=1e-13)
    assert len(program.Q) == tp.TIME_NODES


def test_the_programs_time_is_the_laws(toy):
    """The time the solver minimizes, sum_k w_k / 2 * Delta_i / sqrt(x) at the Gauss-Legendre nodes of each
    interval (``Q``, as ``solve`` sums it), is each interval's integral of Delta_i / sqrt(x(theta)) over
    [0, 1] (scipy's adaptive quadrature of the law's x), on a point whose x varies and a law of nonzero c."""
    from scipy import integrate

    program, linear, cubic = toy
    n = program.n
    rng = np.random.default_rng(5)
    shape = rng.uniform(-0.3, 0.3, n)
    bent = tp.PieceProgram(RestMap(0.0, 1.0), program.xi, [linear], [cubic], np.array([], dtype=int), shape)
    z = z_of(np.linspace(1.0, 3.0, n + 1), rng.uniform(-1.0, 1.0, n + 1), rng.uniform(-0.5, 0.5, n))
    law = tp.local_law(program.xi, z, shape)
    weights = 0.5 * np.polynomial.legendre.leggauss(tp.TIME_NODES)[1]
    got = sum(w * bent.step / np.sqrt(Q @ z) for Q, w in zip(bent.Q, weights))
    exact = [integrate.quad(lambda t, i=i: bent.step[i] / np.sqrt(law.x(np.array([i]), np.array([t]))[0]), 0.0, 1.0,
                            epsabs=1e-14, epsrel=1e-13)[0] for i in range(n)]
    np.testing.assert_allclose(got, exact, rtol=1e-10)  # 6 nodes on a smooth x: 3e-12 here
    np.testing.assert_allclose(law.durations(), exact, rtol=1e-12)


def test_the_solvers_third_order_rows_read_each_rows_own_block(toy):
    """The Bernstein rows IPOPT is given (``_cubic_bernstein``, on the rows picked) are ``cubic_values``' rows,
    with two blocks of third-order rows (a jerk's and a torque rate's, of other coefficients) and rows picked
    from both: each picked row reads its own block's coefficients at its own interval."""
    import casadi as ca

    program, linear, cubic = toy
    n = program.n
    rng = np.random.default_rng(11)
    other = CubicRows(*(rng.uniform(-0.5, 0.5, (n, 5, 2)) for _ in range(4)), [("torque_rate", 0), ("torque_rate", 1)])
    two = tp.PieceProgram(RestMap(0.0, 1.0), program.xi, [linear], [cubic, other], np.array([], dtype=int), np.zeros(n),
                          np.full(n + 1, 4.0))
    assert two.cub_names == [("jerk", 1)] * n + [("torque_rate", 0), ("torque_rate", 1)] * n
    # each limit its own group (the rows ``solve_piece`` grows together): one number per name, none shared
    assert two.cub_group.tolist() == [0] * n + [1, 2] * n
    z = z_of(np.linspace(2.0, 4.0, n + 1), np.array([(-1.0) ** i for i in range(n + 1)]), rng.uniform(-0.2, 0.2, n))
    picked = np.array([1, 4, n, n + 5, 3 * n - 1])  # two of the jerk's, three of the torque rate's
    got = two._cubic_bernstein(picked, lambda A, _: ca.DM(sparse.csr_matrix(A) @ z))
    np.testing.assert_allclose(np.hstack([np.array(b) for b in got]), two.cubic_values(z)[picked], rtol=1e-12, atol=1e-14)
    assert np.abs(two.cubic_values(z)[picked]).min() > 1e-3  # none of them vanishes: a wrong row would show


def test_a_program_keeps_a_breakpoints_end_row(toy):
    """At a breakpoint inside a piece (interval 2's end here) the program keeps each limit's end coefficient
    (j = 4) there as well as at the last interval: one more row per limit than without the breakpoint."""
    program, linear, cubic = toy
    n = program.n
    broken = tp.PieceProgram(RestMap(0.0, 1.0), program.xi, [linear], [cubic], np.array([2]), np.zeros(n),
                             np.full(n + 1, 4.0))
    assert program.lin_M.shape[0] == 2 * (4 * n + 1) and broken.lin_M.shape[0] == 2 * (4 * n + 2)
    assert np.count_nonzero(broken.lin_interval == 2) == 2 * 5 and np.count_nonzero(program.lin_interval == 2) == 2 * 4
    solved = solve_toy(breaks=[2])  # solve_piece passes its breaks on: the same rows, the same optimum
    assert solved.rows[1] == 2 * (4 * n + 2)
    np.testing.assert_allclose(solved.x, 1.0, atol=1e-7)


def test_a_program_without_third_order_rows_has_none_to_value(toy):
    program, linear, _ = toy
    bare = tp.PieceProgram(RestMap(0.0, 1.0), program.xi, [linear], [], np.array([], dtype=int), np.zeros(6))
    z = z_of(np.ones(7), np.zeros(7), np.zeros(6))
    assert bare.cubic_values(z).shape == (0, 5) and bare.cub_interval.size == 0 and bare.cub_group.size == 0
    assert bare.violation(z)[1].size == 0 and bare.usage(z)[1].size == 0
    assert bare.x_cap is None


def test_the_casadi_rows_of_the_third_order_limits_are_their_bernstein_coefficients(toy):
    import casadi as ca

    program, _, _ = toy
    n = program.n
    Z = ca.MX.sym("z", 3 * n + 2)
    zb = z_of(np.linspace(1.0, 3.0, n + 1), np.array([(-1.0) ** i * 0.5 for i in range(n + 1)]), np.linspace(-1, 1, n))
    picked = np.array([1, 4])
    betas = program._cubic_bernstein(picked, lambda A, interval: ca.mtimes(tp._dm(sparse.csr_matrix(A)), Z))
    f = ca.Function("f", [Z], betas)
    got = np.column_stack([np.array(v).ravel() for v in f(zb)])
    np.testing.assert_allclose(got, program.cubic_values(zb)[picked], rtol=1e-11, atol=1e-12)


def test_the_start_is_scaled_and_bounded(toy):
    program, _, _ = toy
    n = program.n
    z0 = z_of(np.linspace(1.0, 2.0, n + 1), np.linspace(-1.0, 1.0, n + 1), np.linspace(0.1, 0.6, n))
    scale = np.concatenate([np.full(2 * n + 2, 2.0), 2.0 * program.bump_scale])
    start, lbx, ubx = program._start(z0, 2.0, scale)
    np.testing.assert_allclose(start, z0 / scale, rtol=1e-14)
    assert np.all(lbx[: n + 1] == 1e-12) and np.all(lbx[n + 1 :] == -np.inf)
    assert np.all(ubx[: n + 1] == 4.0 / 2.0) and np.all(ubx[n + 1 :] == np.inf)
    staged, lbs, ubs = program._start(z0, 2.0, None)  # the stage vector (x_i, u_i, u_i+1, b_i)
    assert staged.size == 4 * n + 2
    np.testing.assert_allclose(staged[0::4], z0[: n + 1] / 2.0)
    np.testing.assert_allclose(staged[1::4], z0[n + 1 : 2 * n + 2] / 2.0)
    np.testing.assert_allclose(staged[2::4], z0[n + 2 : 2 * n + 2] / 2.0)
    np.testing.assert_allclose(staged[3::4], z0[2 * n + 2 :] / program.bump_scale / 2.0)
    assert np.all(lbs[0::4] == 1e-12) and np.all(ubs[0::4] == 2.0) and np.all(lbs[1::4] == -np.inf)
    free = tp.PieceProgram(program.rest_map, program.xi, [toy_rows(n)[0]], [], np.array([], dtype=int), np.zeros(n))
    assert np.all(free._start(z0, 1.0, None)[2] == np.inf)


def test_a_start_at_rest_is_scaled_by_one(toy):
    """The solver's scale x_ref is the start's median x; a start at rest (x = 0, no scale in it) is scaled by 1
    instead, and IPOPT, given every row, still ends at the toy's optimum x = 1, u = 0."""
    program, _, _ = toy
    n = program.n
    z, stats = program.solve(np.zeros(3 * n + 2), np.ones(program.lin_c.size, dtype=bool),
                             np.ones(program.cub_interval.size, dtype=bool), "ipopt")
    assert stats["return_status"] in tp.SUCCESS
    np.testing.assert_allclose(z[: n + 1], 1.0, atol=1e-7)
    np.testing.assert_allclose(z[n + 1 : 2 * n + 2], 0.0, atol=1e-6)


def test_a_rows_constant_moves_its_bound(toy):
    """The toy's cap written as the box |x - 1/4| <= 1 (its upper side binds) or |1/2 - x| <= 1 (its lower side):
    the optimum at x = 5/4 or x = 3/2 (the rows' constants c enter the solver's bounds as lower - c, upper - c)."""
    program, linear, cubic = toy
    n = program.n
    one = np.ones((n, 5, 1))
    for b, c, expected in ((1.0, -0.25, 1.25), (-1.0, 0.5, 1.5)):
        rows = dataclasses.replace(linear, b=np.concatenate([b * one, linear.b[:, :, 1:]], axis=2),
                                   c=np.concatenate([c * one, linear.c[:, :, 1:]], axis=2), lower=np.array([-1.0, -2.0]),
                                   upper=np.array([1.0, 2.0]))
        boxed = tp.PieceProgram(RestMap(0.0, 1.0), program.xi, [rows], [cubic], np.array([], dtype=int), np.zeros(n),
                                np.full(n + 1, 4.0))
        z, stats = boxed.solve(z_of(np.full(n + 1, 0.25), np.zeros(n + 1), np.zeros(n)),
                               np.ones(boxed.lin_c.size, dtype=bool), np.ones(boxed.cub_interval.size, dtype=bool))
        assert stats["return_status"] in tp.SUCCESS
        np.testing.assert_allclose(z[: n + 1], expected, rtol=1e-7)


def test_the_staged_map_reads_each_intervals_stage_with_the_bump_scaled(toy):
    program, _, _ = toy
    n = program.n
    z = z_of(np.arange(1.0, n + 2), np.arange(10.0, n + 11), np.arange(100.0, n + 100))
    stage = np.empty(4 * n + 2)
    stage[0::4], stage[1::4], stage[2::4] = z[: n + 1], z[n + 1 : 2 * n + 2], z[n + 2 : 2 * n + 2]
    stage[3::4] = z[2 * n + 2 :] / program.bump_scale
    every = np.arange(n)
    for A in (program.P, program.ends, program.X[2], program.W[1]):
        np.testing.assert_allclose(program._staged(A, every) @ stage, A @ z, rtol=1e-13)
    picked = program.lin_interval[:9]
    np.testing.assert_allclose(program._staged(program.lin_M[:9], picked) @ stage, program.lin_M[:9] @ z, rtol=1e-13)


def test_the_solver_options_are_the_modules_settings():
    ipopt = tp._solver_options(4, None)
    assert ipopt["ipopt.tol"] == ipopt["ipopt.constr_viol_tol"] == tp.SOLVER_TOLERANCE == 1e-10
    assert ipopt["ipopt.max_iter"] == tp.MAX_ITERATIONS and ipopt["ipopt.mumps_mem_percent"] == tp.MUMPS_MEMORY_PERCENT
    assert ipopt["ipopt.print_level"] == 0 and ipopt["ipopt.sb"] == "yes" and ipopt["print_time"] is False
    assert ipopt["ipopt.mu_strategy"] == "adaptive" and ipopt["show_eval_warnings"] is False
    # FATROP: two dynamics rows per stage, the rest of each stage's rows its constraints
    fatrop = tp._solver_options(2, np.array([0, 0, 0, 1, 1, 1, 1, 2]))
    assert fatrop["ng"] == [1, 2, 1] and fatrop["N"] == 2 and fatrop["nx"] == [2, 2, 2] and fatrop["nu"] == [2, 2, 0]
    assert fatrop["fatrop.tol"] == tp.SOLVER_TOLERANCE and fatrop["fatrop.max_iter"] == tp.FATROP_ITERATIONS
    assert fatrop["structure_detection"] == "manual" and fatrop["expand"] is False and fatrop["fatrop.print_level"] == 0
    assert fatrop["print_time"] is False and fatrop["show_eval_warnings"] is False


def solve_toy(select=tp.SELECT_FRACTION, hint=None, solver=None, n=6, cap=4.0, breaks=()):
    xi = np.linspace(0.0, 1.0, n + 1)
    linear, cubic = toy_rows(n)
    return tp.solve_piece(RestMap(0.0, 1.0), xi, [linear], [cubic], (np.full(n + 1, 0.25), None, None),
                          np.array(breaks, dtype=int), np.full(n + 1, cap), select, solver, hint)


def spied_solves(monkeypatch) -> list:
    """Each ``PieceProgram.solve`` that ``solve_piece`` makes, recorded: (solver, linear rows given, third-order
    rows given, z, the solver's iterations, the two masks given, the solver's status, its wall time)."""
    calls = []
    real = tp.PieceProgram.solve

    def spy(self, z0, lin_rows, cub_rows, solver=tp.SOLVER):
        given = (np.array(lin_rows, dtype=bool), np.array(cub_rows, dtype=bool))  # copies: solve_piece adds to them
        began = time.perf_counter()
        z, stats = real(self, z0, lin_rows, cub_rows, solver)
        calls.append((solver, int(given[0].sum()), int(given[1].sum()), z, stats["iter_count"], given, stats["return_status"],
                      time.perf_counter() - began))
        return z, stats

    monkeypatch.setattr(tp.PieceProgram, "solve", spy)
    return calls


def test_the_toy_piece_is_solved_at_its_cap_with_the_rows_it_breaks_added():
    """From x = 0.25 (every row below 0.3 of its bound) the first solve has no rows and runs to x_cap = 4;
    the rows it breaks join (all the cap's, and what its free u broke), and the next solve ends at x = 1:
    time 1."""
    got = solve_toy()
    n = 6
    np.testing.assert_allclose(got.x, 1.0, atol=1e-7)
    np.testing.assert_allclose(got.u, 0.0, atol=1e-6)
    assert got.law().durations().sum() == pytest.approx(1.0, abs=1e-6)
    assert got.status in tp.SUCCESS and got.iterations > 0 and got.seconds > 0.0 and got.setup_seconds > 0.0
    assert got.rows[0] >= 4 * n + 1 and got.rows[1] == 2 * (4 * n + 1) and got.rows[3] == n  # every cap row at least
    assert got.worst_row == pytest.approx(1.0, abs=1e-6)
    assert got.xi.size == n + 1 and got.bump.size == n and got.shape.size == n and got.program is not None
    np.testing.assert_allclose(got.shape, 0.0, atol=1e-14)  # x constant at the start: c = 0


def test_the_toy_pieces_rounds(monkeypatch):
    """Round by round: the first solve is given no rows, so only x_cap bounds it (x <= 4 at every gridpoint);
    each solve is IPOPT's (``SOLVER``), none asked; the solution's
    iterations and seconds are its solves' sums, and the program it hands back is this piece's (its rest map and
    cap)."""
    calls = spied_solves(monkeypatch)
    n = 6
    rest = RestMap(0.0, 1.0)
    xi = np.linspace(0.0, 1.0, n + 1)
    linear, cubic = toy_rows(n)
    cap = np.full(n + 1, 4.0)
    began = time.perf_counter()
    got = tp.solve_piece(rest, xi, [linear], [cubic], (np.full(n + 1, 0.25), None, None), np.array([], dtype=int), cap)
    wall = time.perf_counter() - began
    assert calls[0][1:3] == (0, 0)
    first = calls[0][3][: n + 1]  # where, inside the intervals, is left to the bumps' tiny cost: no rows bend u
    assert np.all(first <= 4.0 * (1.0 + 1e-9))  # below x_cap (without it, x ~ 4e5)
    assert [c[0] for c in calls] == ["ipopt"] * len(calls)
    assert got.iterations == sum(c[4] for c in calls)
    assert sum(c[7] for c in calls) <= got.seconds <= wall - got.setup_seconds  # every round's solve, no more
    np.testing.assert_allclose(got.x, calls[-1][3][: n + 1])  # the last round's point is the solution
    assert got.rest_map is rest and got.program.rest_map is rest and got.program.x_cap is cap


def test_a_hint_brings_its_rows_from_the_start():
    """The hint x = 1 (the optimum) puts the cap's rows, at their bound there, in the first solve: one round."""
    n = 6
    hint = z_of(np.ones(n + 1), np.zeros(n + 1), np.zeros(n))
    got = solve_toy(hint=(hint, 0.8))
    assert got.rows == (4 * n + 1, 2 * (4 * n + 1), 0, n)  # the cap's rows only: nothing else comes near
    np.testing.assert_allclose(got.x, 1.0, atol=1e-7)
    one_round = got.iterations
    assert one_round < solve_toy().iterations
    zero = solve_toy(select=(0.0, 0.0))  # every row from the start
    assert zero.rows == (2 * (4 * n + 1),) * 2 + (n, n)
    np.testing.assert_allclose(zero.x, 1.0, atol=1e-7)
    pair = solve_toy(hint=(hint, (0.8, 2.0)))
    assert pair.rows[2] == 0
    # a hint adds rows to the start's, it takes none away: every row from the start, a hint of fewer
    assert solve_toy(select=0.0, hint=(hint, (0.8, 2.0))).rows == (2 * (4 * n + 1),) * 2 + (n, n)
    # at fraction 0 a hint brings every row, as the start does: each reaches 0 of its bound, here at z = 0 where
    # every row's value is 0 (from x = 0.25 the start brings none)
    assert solve_toy(hint=(np.zeros(3 * n + 2), 0.0)).rows == (2 * (4 * n + 1),) * 2 + (n, n)


def test_fatrop_solves_the_same_program(monkeypatch):
    calls = spied_solves(monkeypatch)
    got = solve_toy(solver="fatrop")
    assert calls[0][0] == "fatrop"  # FATROP's solve, not IPOPT's (which it may fall back on)
    for before, call in zip(calls, calls[1:]):  # IPOPT only where FATROP, just before, did not succeed
        assert call[0] == "fatrop" or (before[0] == "fatrop" and before[6] not in tp.SUCCESS)
    np.testing.assert_allclose(got.x, 1.0, atol=1e-6)
    np.testing.assert_allclose(got.u, 0.0, atol=1e-5)
    assert got.status in tp.SUCCESS


def test_where_fatrop_stalls_ipopt_solves_the_same_round(monkeypatch):
    """FATROP cut to one iteration (the module's limit lowered) stops short in every round: IPOPT then solves
    that round, from the same start with the same rows, to the toy's optimum; the iterations count both."""
    monkeypatch.setattr(tp, "FATROP_ITERATIONS", 1)
    calls = spied_solves(monkeypatch)
    got = solve_toy(solver="fatrop")
    assert [c[0] for c in calls] == ["fatrop", "ipopt"] * (len(calls) // 2) and len(calls) >= 4
    for stalled, fallback in zip(calls[0::2], calls[1::2]):
        assert stalled[6] not in tp.SUCCESS and fallback[6] in tp.SUCCESS
        assert re.fullmatch(r"FATROP status -?\d+", stalled[6])  # FATROP's own return code, named
        assert all(np.array_equal(a, b) for a, b in zip(stalled[5], fallback[5]))
    assert got.iterations == sum(c[4] for c in calls)
    np.testing.assert_allclose(got.x, 1.0, atol=1e-7)


def test_a_broken_row_brings_its_limits_rows_within_a_reach_that_doubles(monkeypatch):
    """The rows a broken row brings in round k: those of its limit within GROW_REACH * 2^k intervals. The toy
    piece from the hint x = 1 (its first solve has the cap's rows only, and is the optimum: nothing else comes
    near its bound there), with the acceleration row at interval 0's start and the jerk's row of interval 0
    reported broken in the first three rounds: the rounds after them are given the acceleration and the jerk
    rows of intervals 0..2, 0..4, 0..8 (each limit's own) of the 12."""
    n = 12
    calls = spied_solves(monkeypatch)
    real = tp.PieceProgram.violation

    def broken_at_start(self, z):
        lin, cub = real(self, z)
        if len(calls) <= 3:
            lin, cub = lin.copy(), cub.copy()
            lin[next(k for k, name in enumerate(self.lin_names) if name == ("acceleration", None))] = 0.5
            cub[0] = 0.5  # and the jerk's row of interval 0
        return lin, cub

    monkeypatch.setattr(tp.PieceProgram, "violation", broken_at_start)
    got = solve_toy(n=n, hint=(z_of(np.ones(n + 1), np.zeros(n + 1), np.zeros(n)), 0.8))
    program = got.program
    acc = np.array([name == ("acceleration", None) for name in program.lin_names])
    assert program.lin_interval[acc][0] == 0 and len(calls) == 4
    assert not calls[0][5][0][acc].any() and calls[0][5][0][~acc].all() and not calls[0][5][1].any()
    for k, call in enumerate(calls[1:]):
        assert np.array_equal(call[5][0][acc], program.lin_interval[acc] <= tp.GROW_REACH * 2**k), k
        assert np.array_equal(call[5][1], program.cub_interval <= tp.GROW_REACH * 2**k), k
        assert call[5][0][~acc].all()
    np.testing.assert_allclose(got.x, 1.0, atol=1e-7)


def test_a_program_with_no_plan_is_a_solver_error(monkeypatch):
    """IPOPT stopped after one iteration (the module's limit lowered): no solution, the error says so."""
    monkeypatch.setattr(tp, "MAX_ITERATIONS", 1)
    with pytest.raises(SolverError) as error:
        solve_toy(select=0.0)
    assert str(error.value) == (
        "the third-order program on [0, 1] m found no plan (Maximum_Iterations_Exceeded after 1 iterations): check "
        "that the jerk and torque-rate limits are not far below what the other limits allow, or try another gridpoint "
        "count")


def test_a_selection_that_never_settles_ends_with_every_row_and_then_an_error(monkeypatch):
    """Rows reported broken in every round: after MAX_ROUNDS rounds the whole program, then the error."""
    calls = []
    real = tp.PieceProgram.solve

    def counted(self, *args, **kwargs):
        calls.append((args[1].sum(), args[2].sum()))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(tp.PieceProgram, "solve", counted)
    monkeypatch.setattr(tp.PieceProgram, "violation", lambda self, z: (np.full(self.lin_c.size, 0.5), np.zeros(self.cub_interval.size)))
    with pytest.raises(SolverError) as error:
        solve_toy(n=3)
    assert str(error.value) == ("the third-order program on [0, 1] m breaks its rows by 0.5 even with all of them: try "
                                "another gridpoint count")
    assert len(calls) == tp.MAX_ROUNDS + 1 and calls[-1] == (2 * (4 * 3 + 1), 3)  # every row, both kinds


def test_a_piece_of_one_kind_of_rows(monkeypatch):
    """The toy piece without its third-order row ends at its optimum (x = 1, time 1); without its linear rows
    (a block of none) only the jerk's row and x_cap bound it: x at the cap at every gridpoint and no slower
    than x = 4 throughout (time 1/2). Each, its rows reported broken in every round, ends with the error that
    names how far."""
    n = 6
    xi = np.linspace(0.0, 1.0, n + 1)
    linear, cubic = toy_rows(n)
    empty = np.zeros((n, 5, 0))
    no_linear = LinearRows(empty, empty, empty, np.zeros(0), np.zeros(0), [])

    def solve(lin, cub):
        return tp.solve_piece(RestMap(0.0, 1.0), xi, lin, cub, (np.full(n + 1, 0.25), None, None),
                              np.array([], dtype=int), np.full(n + 1, 4.0))

    bare = solve([linear], [])
    assert bare.rows[2:] == (0, 0) and bare.worst_row == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(bare.x, 1.0, atol=1e-7)
    jerk_only = solve([no_linear], [cubic])
    assert jerk_only.rows[:2] == (0, 0) and jerk_only.rows[3] == n and jerk_only.worst_row <= 1.0 + tp.ROW_TOLERANCE
    np.testing.assert_allclose(jerk_only.x, 4.0, rtol=1e-8)
    assert jerk_only.law().durations().sum() <= 0.5 * (1.0 + 1e-9)
    monkeypatch.setattr(tp, "MAX_ROUNDS", 1)
    monkeypatch.setattr(tp.PieceProgram, "violation", lambda self, z: (np.full(self.lin_c.size, 0.5),
                                                                        np.full(self.cub_interval.size, 0.5)))
    for lin, cub in (([linear], []), ([no_linear], [cubic])):
        with pytest.raises(SolverError, match=r"breaks its rows by 0\.5 even with all of them"):
            solve(lin, cub)


@pytest.fixture(scope="module")
def approach_piece():
    plan = plan_contour(dataclasses.replace(load_task(SIGMA / "case1.toml"), jerk_limit=np.array([5.0, 5.0])), 40)
    return plan.solver[0]


def test_ipopt_and_fatrop_agree_on_a_planner_piece(approach_piece):
    """The jerk-limited approach's program with all its rows, from 0.8 x its solution's x: both solvers end at
    the same point, which keeps every row."""
    program = approach_piece.program
    n = program.n
    z0 = z_of(0.8 * approach_piece.x, np.zeros(n + 1), np.zeros(n))
    every_lin = np.ones(program.lin_c.size, dtype=bool)
    every_cub = np.ones(program.cub_interval.size, dtype=bool)
    a, stats_a = program.solve(z0, every_lin, every_cub, "ipopt")
    b, stats_b = program.solve(z0, every_lin, every_cub, "fatrop")
    assert stats_a["return_status"] in tp.SUCCESS and stats_b["return_status"] == "Solve_Succeeded"
    np.testing.assert_allclose(a[: n + 1], approach_piece.x, rtol=1e-5)
    np.testing.assert_allclose(b[: 2 * n + 2], a[: 2 * n + 2], rtol=1e-5, atol=1e-6)
    for z in (a, b):
        lin_bad, cub_bad = program.violation(z)
        assert lin_bad.max() <= 1e-7 and cub_bad.max() <= 1e-7
        law = tp.local_law(program.xi, z, program.shape)
        np.testing.assert_allclose(law.x(np.arange(n), np.ones(n)), z[1 : n + 1], rtol=1e-8)  # x_i+1 = x(1)
    assert tp.local_law(program.xi, b, program.shape).durations().sum() == pytest.approx(
        approach_piece.law().durations().sum(), rel=1e-7)
