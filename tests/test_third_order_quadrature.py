"""The third-order program's objective (planning/third_order_program.py, ``PieceProgram.solve``), against a
model of the same program written here from its definitions and solved by CasADi's IPOPT directly.

The program's variables are z = (x_0..x_N, u_0..u_N, m_0..m_N-1), tied by the law's end x(1) = x_i+1 of
interval i, with x_i + Delta_i u_i >= 0 and x between 1e-12 and ``x_cap`` at the gridpoints. Its cost is
the time (4.17), sum_i Delta_i int_0^1 x(theta)^(-1/2) dtheta, plus the bumps' cost

    BUMP_COST * (length / sqrt(x_ref)) * sum_i b_i^2 / N,   b_i = m_i / (x_ref (Delta_i / length)^2),

x_ref the start's median x at the gridpoints (1 for a start at rest): ``solve``'s docstring and the
module's. The model writes x, u and w = du/dxi at a fraction of each interval from the law
(``third_order_plan.model_coefficients``, tested against its definition in tests/test_third_order_law.py),
each row's Bernstein coefficients from the basis B_k(j / 4) inverted here, and the time by its own
Gauss-Legendre rule; it takes no scaling and nothing else from the program.

Two pieces, each chosen so that the objective decides the optimum (a piece with linear rows alone has a
pointwise-maximal x, which any decreasing objective reaches: the time's weights would not show):

- a pass along a line with a speed cap that varies along it, |u| <= 2 and a jerk limit on an uneven grid,
  free ends: the jerk rows bind on every interval and the optimum trades one interval's time against
  another's, so it moves with the time's weights (x, 0.16 to 0.43, by 1.5e-2 with weights 0.5 / w_k, or
  w_k / Delta_i for w_k Delta_i), but not with the bumps' cost (1e-9 of the time: the optimum moves 1e-9
  with it tripled or dropped). The model's time takes 12 nodes, the program's 6: on this smooth x the
  model's optimum is the same with either to 1e-15.
- the program with none of its rows selected (``solve_piece``'s first round from a start far below every
  bound): x_cap holds x at the gridpoints, and the bumps and u, free but for the bumps' cost, bulge x
  between them until the time they save balances that cost. Its optimum is the regularisation's: it moves
  with the cost's weight, its variables or x_ref (by 1e-4 to 1e12 relative), and with the time's scale
  beside it. The model's time is the program's rule (``TIME_NODES`` nodes), written here: x swings
  between the gridpoints (to 1.2 and 2.3 times x_cap), where 12 nodes move the optimum by 3e-6 and 6e-4.

Written for the survivors of ``PieceProgram.solve`` (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toppra_contact.constraints.third_order import NODES, CubicRows, LinearRows
from toppra_contact.planning import third_order_program as tp
from toppra_contact.planning.rest_map import RestMap
from toppra_contact.planning.third_order_plan import model_coefficients

#: c = C y: Bernstein coefficients of the quartic through y at theta = j / 4 (the basis at the nodes, inverted).
BERNSTEIN = np.linalg.inv(np.array([[math.comb(4, k) * t**k * (1.0 - t) ** (4 - k) for k in range(5)] for t in NODES]))


def law_maps(xi: np.ndarray, shape: np.ndarray, theta: float) -> list[np.ndarray]:
    """Dense maps z -> x, u and w at fraction theta of every interval, from the law's coefficients."""
    n = xi.size - 1
    i = np.arange(n)
    maps = []
    for coefficients in model_coefficients(np.full(n, theta), shape, np.diff(xi)):
        M = np.zeros((n, 3 * n + 2))
        for coefficient, column in zip(coefficients, (i, n + 1 + i, n + 2 + i, 2 * n + 2 + i)):
            M[i, column] = coefficient
        maps.append(M)
    return maps


def model_optimum(xi, shape, x_ref, x_cap, start, speed_cap=None, accel=None, jerk=None, nodes=tp.TIME_NODES):
    """The program written out: minimum of time + bumps' cost over z, from ``start`` (unscaled, IPOPT to 1e-12).

    Rows, each at its Bernstein coefficients: ``speed_cap`` g(xi), x / g <= 1 at the nodes; ``accel``,
    |u| <= accel; ``jerk``, |sqrt(x) w| <= jerk (all five coefficients of every interval). A linear row's
    last coefficient is the next interval's first but at the piece's end, so it is kept only there.
    """
    import casadi as ca

    n = xi.size - 1
    step, length = np.diff(xi), xi[-1] - xi[0]
    Z = ca.SX.sym("z", 3 * n + 2)
    at = [[ca.mtimes(ca.DM(M), Z) for M in law_maps(xi, shape, th)] for th in NODES]  # (x, u, w) at each node
    t, w = np.polynomial.legendre.leggauss(nodes)
    time = sum(ca.sum1(ca.DM(0.5 * wk * step) / ca.sqrt(ca.mtimes(ca.DM(law_maps(xi, shape, 0.5 * (tk + 1.0))[0]), Z)))
               for tk, wk in zip(t, w))
    bumps = Z[2 * n + 2 :] / ca.DM(x_ref * (step / length) ** 2)
    cost = time + tp.BUMP_COST * length / math.sqrt(x_ref) * ca.sumsqr(bumps) / n
    rows = [(Z[1 : n + 1] - ca.mtimes(ca.DM(law_maps(xi, shape, 1.0)[0]), Z), 0.0, 0.0),
            (Z[:n] + ca.DM(step) * Z[n + 1 : 2 * n + 1], 0.0, np.inf)]
    last = np.arange(n) == n - 1

    def linear(values, lower, upper):
        for j in range(5):
            beta = sum(BERNSTEIN[j, k] * values[k] for k in range(5))
            rows.append((beta[np.flatnonzero(last).tolist()] if j == 4 else beta, lower, upper))

    if speed_cap is not None:
        cap = speed_cap(xi[:-1, None] + NODES[None, :] * step[:, None])  # (N, 5)
        linear([at[k][0] / ca.DM(cap[:, k]) for k in range(5)], -np.inf, 1.0)
    if accel is not None:
        linear([at[k][1] / accel for k in range(5)], -1.0, 1.0)
    if jerk is not None:
        values = [ca.sqrt(at[k][0]) * at[k][2] / jerk for k in range(5)]
        rows += [(sum(BERNSTEIN[j, k] * values[k] for k in range(5)), -1.0, 1.0) for j in range(5)]
    g = ca.vertcat(*(r[0] for r in rows))
    lbg = np.concatenate([np.full(r[0].shape[0], r[1]) for r in rows])
    ubg = np.concatenate([np.full(r[0].shape[0], r[2]) for r in rows])
    lbx, ubx = np.full(3 * n + 2, -np.inf), np.full(3 * n + 2, np.inf)
    lbx[: n + 1], ubx[: n + 1] = 1e-12, x_cap
    solver = ca.nlpsol("model", "ipopt", {"x": Z, "f": cost, "g": g},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
                        "ipopt.constr_viol_tol": 1e-12})
    result = solver(x0=start, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    return np.asarray(result["x"]).ravel()


def speed_cap(xi):
    return 0.2 + 0.8 * np.sin(np.pi * xi) ** 2


def pass_rows(xi, jerk):
    """The pass's rows as the planner hands them: x / g(xi) <= 1, |u| / 2 <= 1, |sqrt(x) w| / jerk <= 1."""
    n = xi.size - 1
    at = xi[:-1, None] + NODES[None, :] * np.diff(xi)[:, None]
    zero, one = np.zeros((n, 5, 1)), np.ones((n, 5, 1))
    b = np.concatenate([(1.0 / speed_cap(at))[..., None], zero], axis=2)
    linear = LinearRows(np.concatenate([zero, 0.5 * one], axis=2), b, np.zeros((n, 5, 2)), np.array([-np.inf, -1.0]),
                        np.array([1.0, 1.0]), [("tool_speed", None), ("acceleration", None)])
    return linear, CubicRows(zero.copy(), zero.copy(), one / jerk, zero.copy(), [("jerk", 0)])


def test_a_jerk_limited_pass_under_a_varying_speed_cap_is_the_models_optimum():
    """Eight intervals growing by 1.5^(1/7) each, jerk 0.7: ``solve`` with every row ends at the model's
    optimum (12-node time), x and u at every gridpoint to 1e-6 (measured 1.3e-8, the same with 6 nodes; the
    time's weights 0.5 / w_k or w_k / Delta_i move them 1.5e-2); the jerk binds on every interval, the speed
    cap somewhere."""
    n, jerk = 8, 0.7
    xi = np.concatenate([[0.0], np.cumsum(np.geomspace(1.0, 1.5, n))])
    xi /= xi[-1]
    linear, cubic = pass_rows(xi, jerk)
    program = tp.PieceProgram(RestMap(0.0, 1.0), xi, [linear], [cubic], np.array([], dtype=int), np.zeros(n),
                              np.full(n + 1, 4.0))
    z0 = np.concatenate([np.full(n + 1, 0.25), np.zeros(n + 1), np.zeros(n)])
    z, stats = program.solve(z0, np.ones(program.lin_c.size, dtype=bool), np.ones(program.cub_interval.size, dtype=bool))
    assert stats["return_status"] in tp.SUCCESS
    other = np.concatenate([np.full(n + 1, 0.1), np.zeros(2 * n + 1)])  # the model from another start
    expected = model_optimum(xi, np.zeros(n), 0.25, 4.0, other, speed_cap, 2.0, jerk, nodes=12)
    np.testing.assert_allclose(z[: 2 * n + 2], expected[: 2 * n + 2], rtol=0.0, atol=1e-6)
    lin_use, cub_use = program.usage(z)
    per_interval = np.zeros(n)
    np.maximum.at(per_interval, program.cub_interval, cub_use)
    assert np.all(per_interval > 1.0 - 1e-6) and lin_use.max() == pytest.approx(1.0, abs=1e-6)
    assert np.all(lin_use <= 1.0 + 1e-7) and np.all(cub_use <= 1.0 + 1e-7)


@pytest.mark.parametrize("start, x_cap, solver", [
    ("flat", 4.0, "ipopt"),  # x = 0.25: x_ref 0.25, below 1
    ("ramp", 4.0, "ipopt"),  # x from 0.1 to 0.4 and u_0 = 1: x_ref 0.25 (the median of the 7 x's, not of 5, nor with u_0)
    ("rest", 16.0, "ipopt"),  # x = 0: x_ref 1
    ("flat", 1.0, "fatrop"),  # the staged program (FATROP stalls on this piece at x_cap / x_ref = 16, not at 4)
])
def test_a_piece_with_no_rows_ends_where_the_bumps_cost_balances_the_time(start, x_cap, solver):
    """Six even intervals of length 1/3, none of the rows selected: x at x_cap at every gridpoint, and u and
    the bumps (as large as 2.7 x_cap, 43 x_cap in FATROP's case) where the model's cost is least, to 1e-6 of the
    largest (measured 1e-9 with IPOPT, 2e-7 with FATROP; the bumps' cost tripled, inverted in its scale, on the
    wrong variables, or the time's weights changed, move them 1e-4 to 1e12 times the largest)."""
    n = 6
    xi = np.linspace(0.0, 2.0, n + 1)
    linear, cubic = pass_rows(xi, 1.0)
    program = tp.PieceProgram(RestMap(0.0, 2.0), xi, [linear], [cubic], np.array([], dtype=int), np.zeros(n),
                              np.full(n + 1, x_cap))
    x0, u0 = {"flat": (np.full(n + 1, 0.25), np.zeros(n + 1)),
              "ramp": (np.linspace(0.1, 0.4, n + 1), np.concatenate([[1.0], np.zeros(n)])),
              "rest": (np.zeros(n + 1), np.zeros(n + 1))}[start]
    z0 = np.concatenate([x0, u0, np.zeros(n)])
    z, stats = program.solve(z0, np.zeros(program.lin_c.size, dtype=bool), np.zeros(program.cub_interval.size, dtype=bool),
                             solver)
    assert stats["return_status"] in tp.SUCCESS
    x_ref = 1.0 if start == "rest" else 0.25
    # the model from another start (x half the cap, u = m = 0): the optimum is the model's, not the start's
    expected = model_optimum(xi, np.zeros(n), x_ref, x_cap, np.concatenate([np.full(n + 1, x_cap / 2), np.zeros(2 * n + 1)]))
    np.testing.assert_allclose(expected[: n + 1], x_cap, rtol=1e-9)
    assert np.abs(expected[2 * n + 2 :]).max() > x_cap  # the bumps are far from 0: their cost decides them
    np.testing.assert_allclose(z, expected, rtol=0.0, atol=1e-6 * np.abs(expected).max())
