r"""The third-order planner's program on one rest-to-rest piece.

Variables: at the gridpoints :math:`x_i = \dot\xi_i^2`, :math:`u_i = \ddot\xi_i`, and per interval
the bump :math:`m_i` of :mod:`.third_order_plan`'s law; the law's end point ties neighbours,
:math:`x_{i+1} = x(1)` of interval i. Staged as an optimal-control problem (for FATROP), each
interval i has the state :math:`(x_i, u_i)`, the controls :math:`(v_i, m_i)` with :math:`v_i = u_{i+1}`,
and as its dynamics :math:`x_{i+1} = x(1)`, :math:`u_{i+1} = v_i`. Each interval's rows
(:mod:`~toppra_contact.constraints.third_order`) read its own (x_i, u_i, u_i+1, m_i):

- linear in (x, u, m): torque, joint acceleration and speed caps at five nodes, by the Bernstein
  coefficients of the quartic through their values, and :math:`x_i + \Delta_i u_i \ge 0`;
- :math:`\dot\xi (A x + B u + C w + E)` for jerk and torque rate, also by Bernstein coefficients.

The cost is the time (4.17), :math:`\sum_i \Delta_i \int_0^1 x(\theta)^{-1/2} d\theta` by
Gauss-Legendre quadrature. IPOPT (through CasADi, with exact derivatives) solves it in those
variables; FATROP (Vanroye et al. 2023, an interior-point method that takes each step of such a
staged problem by a Riccati recursion) takes the same program, staged, with ``solver="fatrop"``
(:data:`SOLVER`).

Most rows never come near their limits, and the solver's work grows with the rows it is given:
:func:`solve_piece` starts with those that reach a fraction of their bound at the start point
(:data:`SELECT_FRACTION`; linear and third-order rows may have their own) or at a hint (a point
near the optimum that need not be feasible, such as TOPP-RA's plan), solves, checks every row,
and solves again with any that went beyond, until none does; after :data:`MAX_ROUNDS` rounds, with
all of them. Each round is a solve from the start, so the rounds, not the rows, are what costs:
a broken row brings its neighbours along (the same limit within :data:`GROW_REACH` · 2^round
intervals), since where a limit binds it binds over a stretch that one missing row would
otherwise uncover one interval a round.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from ..constraints.third_order import BERNSTEIN, NODES, CubicRows, LinearRows
from ..exceptions import DynamicsError, SolverError
from .rest_map import RestMap
from .third_order_plan import IntervalLaw, model_coefficients

#: Gauss-Legendre nodes for each interval's time in the program (x is smooth and bounded away from 0).
TIME_NODES = 6
#: The solver's tolerance, and how far beyond its bound a row may end (relative to each limit).
SOLVER_TOLERANCE = 1e-10
ROW_TOLERANCE = 1e-7
MAX_ITERATIONS = 3000
#: FATROP's iterations before the program goes to IPOPT instead (FATROP is fast on these programs but,
#: without IPOPT's restoration phase, can stall where the start point is far off).
FATROP_ITERATIONS = 200
#: A row joins the program once its value reaches this fraction of its bound at the start point.
SELECT_FRACTION = 0.3
#: A row that comes this near its bound at a solution joins the next solve (it may bind there).
NEAR_FRACTION = 1.0 - 1e-3
MAX_ROUNDS = 8
#: A row broken in round k brings the rows of the same limit (kind and joint) within GROW_REACH * 2^k intervals:
#: on SIGMA's jerk-limited lines the jerk's stretch near a rest grew by one or two intervals a round, to the limit
#: of MAX_ROUNDS, without it; with it, in three or four rounds.
GROW_REACH = 2
#: Variables of an interval: x_i, u_i, u_i+1, m_i.
LOCAL = 4
#: Weight of the bumps' cost, relative to the piece's time scale: it moves tf by about this fraction.
BUMP_COST = 1e-9
#: The solver of each program: "ipopt", or "fatrop" (IPOPT where FATROP stalls). IPOPT, because CasADi's set-up of
#: FATROP (its stage structure, from the program's rows) took longer than FATROP's solve: on the shipped Franka
#: task's fine grid 0.5 to 2.1 s a round against 0.24 to 0.8 s of solving, where IPOPT's set-up took 0.01 to
#: 0.06 s and its solve 0.7 to 1.3 s (the plan 3.07 s instead of 4.29 s, tf the same to 6e-9, when both took the
#: staged program in 3 and 4 rounds); with one solve a grid and IPOPT on z, the plan 0.64 s against 0.77 s
#: (docs/limits.md).
SOLVER = "ipopt"
#: MUMPS's workspace beyond its own estimate, in percent (IPOPT's default: 1000).
MUMPS_MEMORY_PERCENT = 100
#: The solvers' statuses of a solution.
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass
class PieceSolution:
    """One rest-to-rest piece solved: the grid in xi and the law's variables.

    Attributes:
        rest_map: s(xi) on the piece.
        xi: Gridpoints in xi, shape (N + 1,).
        x, u: At the gridpoints, shape (N + 1,); bump: per interval, shape (N,); shape: the law's c.
        iterations: The solver's iterations, all rounds; seconds: their wall time; setup_seconds: the
            program's assembly.
        rows: (linear rows given, linear rows in all, third-order rows given, in all).
        worst_row: The largest row value relative to its bound (1 where a limit binds).
    """

    rest_map: RestMap
    xi: np.ndarray
    x: np.ndarray
    u: np.ndarray
    bump: np.ndarray
    shape: np.ndarray
    iterations: int = 0
    seconds: float = 0.0
    setup_seconds: float = 0.0
    status: str = ""
    rows: tuple[int, int, int, int] = (0, 0, 0, 0)
    worst_row: float = 0.0
    program: "PieceProgram | None" = field(default=None, repr=False)

    def law(self, piece: int = 0) -> IntervalLaw:
        n = self.xi.size - 1
        return IntervalLaw(
            np.full(n, piece), self.xi[:-1], np.diff(self.xi), self.x[:-1], self.u[:-1], self.u[1:], self.bump, self.shape
        )


def local_law(xi: np.ndarray, z: np.ndarray, shape: np.ndarray) -> IntervalLaw:
    """The law of a piece's variables z = (x_0..x_N, u_0..u_N, m_0..m_N-1)."""
    n = xi.size - 1
    return IntervalLaw(np.zeros(n, int), xi[:-1], np.diff(xi), z[:n], z[n + 1 : 2 * n + 1], z[n + 2 : 2 * n + 2],
                       z[2 * n + 2 :], shape)


def _columns(n: int, interval: np.ndarray) -> tuple[np.ndarray, ...]:
    """The columns of (x_i, u_i, u_i+1, m_i) of each interval in z = (x, u, m)."""
    return interval, n + 1 + interval, n + 2 + interval, 2 * n + 2 + interval


def _forms(n: int, interval: np.ndarray, coefficients: tuple[np.ndarray, ...]) -> sparse.csr_matrix:
    """Rows r of z-forms: coefficients[k][r] on the k-th local variable of interval ``interval[r]``."""
    r = np.arange(interval.size)
    cols = _columns(n, interval)
    data = np.concatenate([np.broadcast_to(c, interval.shape) for c in coefficients])
    return sparse.csr_matrix((data, (np.tile(r, LOCAL), np.concatenate(cols))), shape=(interval.size, 3 * n + 2))


def _node_maps(step: np.ndarray, shape: np.ndarray, thetas: np.ndarray = NODES):
    """Sparse maps z -> x, u and w at each fraction theta of every interval (a list per quantity)."""
    n = step.size
    every = np.arange(n)
    X, U, W = [], [], []
    for th in thetas:
        x, u, w = model_coefficients(np.full(n, th), shape, step)
        X.append(_forms(n, every, x))
        U.append(_forms(n, every, u))
        W.append(_forms(n, every, w))
    return X, U, W


def _dm(matrix: sparse.spmatrix):
    """A scipy sparse matrix as a CasADi DM of the same sparsity."""
    import casadi as ca

    m = sparse.csc_matrix(matrix)
    m.sort_indices()
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data)


def _linear_rows(rows: LinearRows, step: np.ndarray, shape: np.ndarray, breaks: np.ndarray):
    r"""Every Bernstein row of a linear block: matrix (R, 3N + 2), constant, bounds, interval, column.

    Row (i, j, col) is :math:`\sum_k C_{jk} (a_k u(\theta_k) + b_k x(\theta_k) + c_k)` over the nodes
    of interval i. The coefficient j = 4 (the interval's end) is the next interval's j = 0 but at
    breakpoints (``breaks``: intervals whose end is one) and at the last interval. Rows whose
    coefficients all vanish (where s' = s'' = 0, at rest) are checked against their bounds and left out.
    """
    n, k, m = rows.a.shape
    theta = np.broadcast_to(NODES, (n, k))
    x, u, _ = model_coefficients(theta, shape[:, None], step[:, None])  # each 4 x (N, K)
    per_node = np.stack([rows.a * u[v][..., None] + rows.b * x[v][..., None] for v in range(LOCAL)])
    coef = np.einsum("jk,vnkm->vnjm", BERNSTEIN, per_node)
    const = np.einsum("jk,nkm->njm", BERNSTEIN, rows.c)
    keep = np.ones((n, k), dtype=bool)
    keep[:, -1] = False
    keep[breaks, -1] = True
    keep[-1, -1] = True
    keep = np.broadcast_to(keep[:, :, None], (n, k, m))
    live = keep & (np.abs(coef).sum(axis=0) > 0.0)
    dead = keep & ~live
    lower, upper = rows.lower[None, None, :], rows.upper[None, None, :]
    bad = dead & ((const > upper + ROW_TOLERANCE) | (const < lower - ROW_TOLERANCE))
    if bad.any():
        kind, joint = rows.names[int(np.argwhere(bad)[0][2])]
        raise DynamicsError(
            f"the {kind} limit{'' if joint is None else f' of joint {joint + 1}'} is broken at a rest point "
            "of the path, where no motion can help: raise the limit or change the path"
        )
    interval, _, col = np.nonzero(live)
    M = _forms(n, interval, tuple(coef[v][live] for v in range(LOCAL)))
    return (M, const[live], np.broadcast_to(lower, live.shape)[live], np.broadcast_to(upper, live.shape)[live],
            interval, col)


class PieceProgram:
    """The program of the module on one rest-to-rest piece, built once, solved with any selection of its rows."""

    def __init__(
        self, rest_map: RestMap, xi: np.ndarray, linear: list[LinearRows], cubic: list[CubicRows], breaks: np.ndarray,
        shape: np.ndarray, x_cap: np.ndarray | None = None,
    ) -> None:
        self.rest_map, self.xi, self.shape, self.x_cap = rest_map, xi, shape, x_cap
        n = self.n = xi.size - 1
        self.step = np.diff(xi)
        self.bump_scale = (self.step / (xi[-1] - xi[0])) ** 2  # m_i = bump_scale_i * b_i
        self.X, self.U, self.W = _node_maps(self.step, shape)
        parts = [_linear_rows(rows, self.step, shape, breaks) for rows in linear]
        self.lin_M = sparse.vstack([p[0] for p in parts]).tocsr()
        self.lin_c, self.lin_lo, self.lin_hi = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
        self.lin_interval = np.concatenate([p[4] for p in parts])
        self.lin_names = [rows.names[c] for rows, p in zip(linear, parts) for c in p[5]]
        # each row's limit (block and column), numbered: the rows of one limit are grown together (solve_piece)
        first = np.cumsum([0] + [rows.a.shape[2] for rows in linear])
        self.lin_group = np.concatenate([first[b] + p[5] for b, p in enumerate(parts)])
        # third-order rows: one entry per (block, interval, column), with its five nodes' coefficients
        self.cub = [(np.repeat(np.arange(n), r.A.shape[2]), np.tile(np.arange(r.A.shape[2]), n), r) for r in cubic]
        self.cub_names = [r.names[c] for _, cols, r in self.cub for c in cols]
        self.cub_interval = np.concatenate([i for i, _, _ in self.cub]) if self.cub else np.empty(0, int)
        first = np.cumsum([0] + [r.A.shape[2] for _, _, r in self.cub])
        self.cub_group = np.concatenate([first[b] + cols for b, (_, cols, _) in enumerate(self.cub)]) if self.cub else np.empty(0, int)
        every = np.arange(n)
        self.ends = _node_maps(self.step, shape, np.array([1.0]))[0][0]  # x(1) of each interval
        self.Q = _node_maps(self.step, shape, 0.5 * (np.polynomial.legendre.leggauss(TIME_NODES)[0] + 1.0))[0]
        self.P = _forms(n, every, (np.ones(n), self.step, np.zeros(n), np.zeros(n)))  # x_i + delta u_i >= 0

    # --- values at a point (numpy) ---------------------------------------
    def linear_values(self, z: np.ndarray) -> np.ndarray:
        return self.lin_M @ z + self.lin_c

    def cubic_values(self, z: np.ndarray) -> np.ndarray:
        """The Bernstein coefficients of every third-order row, shape (rows, 5)."""
        if not self.cub:
            return np.zeros((0, NODES.size))
        xk, uk, wk = (np.stack([A @ z for A in maps], axis=1) for maps in (self.X, self.U, self.W))  # (N, K)
        out = []
        for i, c, r in self.cub:
            x, u, w = xk[i], uk[i], wk[i]
            y = np.sqrt(np.maximum(x, 0.0)) * (r.A[i, :, c] * x + r.B[i, :, c] * u + r.C[i, :, c] * w + r.E[i, :, c])
            out.append(y @ BERNSTEIN.T)
        return np.vstack(out)

    def violation(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How far each linear row and each third-order row (its worst coefficient) goes beyond its bounds."""
        v = self.linear_values(z)
        lin = np.maximum(v - self.lin_hi, self.lin_lo - v)
        cub = np.abs(self.cubic_values(z)).max(axis=1, initial=0.0) - 1.0 if self.cub else np.zeros(0)
        return lin, cub

    def usage(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each row's value relative to its bound (1 at the bound): |v| for boxes, v for caps."""
        v = self.linear_values(z)
        lin = np.where(np.isfinite(self.lin_lo), np.abs(v), v)
        cub = np.abs(self.cubic_values(z)).max(axis=1, initial=0.0) if self.cub else np.zeros(0)
        return lin, cub

    # --- the program ------------------------------------------------------
    def _staged(self, A: sparse.spmatrix, interval: np.ndarray) -> sparse.csr_matrix:
        """A map of z whose row r reads interval ``interval[r]``'s variables only, as a map of the stage
        vector (x_0, u_0, v_0, b_0, x_1, ...): interval i's (x_i, u_i, u_i+1, m_i) are its stage's, with
        the bump as b_i = m_i / (delta_i / length)^2 (m is of the order of u's bend over the interval,
        delta^2 u'': scaled so, every variable is of the order of x)."""
        n = self.n
        A = sparse.coo_matrix(A)
        i = interval[A.row]
        is_m = A.col >= 2 * n + 2
        col = np.select([A.col == i, A.col == n + 1 + i, A.col == n + 2 + i], [4 * i, 4 * i + 1, 4 * i + 2], 4 * i + 3)
        data = np.where(is_m, A.data * self.bump_scale[i], A.data)
        return sparse.csr_matrix((data, (A.row, col)), shape=(A.shape[0], 4 * n + 2))

    def _cubic_bernstein(self, picked: np.ndarray, form) -> list:
        r"""The third-order rows picked, as CasADi expressions of z: at each node t of the interval,
        :math:`\sqrt{x_t} (A x_t + B u_t + C w_t + E)` (relative to its limit), then the Bernstein
        coefficients of the cubic through those values, each of which must lie in [-1, 1]."""
        import casadi as ca

        blocks = np.repeat(np.arange(len(self.cub)), [len(i) for i, _, _ in self.cub])
        offsets = np.concatenate([[0], np.cumsum([len(i) for i, _, _ in self.cub])])
        ivals = self.cub_interval[picked]
        values = []
        for t in range(NODES.size):
            coef = {}
            for name in "ABCE":
                parts = []
                for b, (i, cols, r) in enumerate(self.cub):
                    mine = picked[blocks[picked] == b] - offsets[b]
                    parts.append(getattr(r, name)[i[mine], t, cols[mine]])
                coef[name] = ca.DM(np.concatenate(parts))
            xk, uk, wk = (form(sparse.csr_matrix(maps[t])[ivals], ivals) for maps in (self.X, self.U, self.W))
            values.append(ca.sqrt(xk) * (coef["A"] * xk + coef["B"] * uk + coef["C"] * wk + coef["E"]))
        return [sum(BERNSTEIN[j, t] * values[t] for t in range(NODES.size) if BERNSTEIN[j, t] != 0.0)
                for j in range(NODES.size)]

    def _start(self, z0: np.ndarray, x_ref: float, scale: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """The solver's start and variable bounds: z0 scaled (``scale``), or as the stage vector (None);
        x > 0, and below ``x_cap`` where given."""
        n = self.n
        if scale is None:
            start = np.empty(4 * n + 2)
            start[0::4], start[1::4] = z0[: n + 1], z0[n + 1 : 2 * n + 2]
            start[2::4], start[3::4] = z0[n + 2 : 2 * n + 2], z0[2 * n + 2 :] / self.bump_scale
            start /= x_ref
            xs = slice(0, None, 4)
        else:
            start, xs = z0 / scale, slice(0, n + 1)
        lbx, ubx = np.full(start.size, -np.inf), np.full(start.size, np.inf)
        lbx[xs] = 1e-12
        if self.x_cap is not None:  # never binding: keeps a program with few rows bounded
            ubx[xs] = self.x_cap / x_ref
        return start, lbx, ubx

    def solve(self, z0: np.ndarray, lin_rows: np.ndarray, cub_rows: np.ndarray, solver: str = SOLVER) -> tuple[np.ndarray, dict]:
        """The program on the rows selected (boolean masks), from z0; returns z and the solver's statistics.

        IPOPT takes z itself (3N + 2 variables and the N equalities x_i+1 = x(1) of interval i); FATROP the
        stage vector (4N + 2 variables, 2N equalities: :meth:`_staged`). Either is scaled: x and u by
        x_ref (the start's median x), the bump as b_i = m_i / (x_ref (delta_i / length)^2). Most of IPOPT's
        work is its sparse factorization, which grows with the variables and equalities: on the shipped
        Franka task's fine grid the staged program's solve took 0.50 s, this one 0.42 s (32 iterations each).
        """
        import casadi as ca

        n = self.n
        x_ref = float(np.median(z0[: n + 1]))
        if not (np.isfinite(x_ref) and x_ref > 0.0):
            x_ref = 1.0
        staged = solver == "fatrop"
        every = np.arange(n)
        if staged:
            Z = ca.MX.sym("z", 4 * n + 2)

            def form(A: sparse.spmatrix, interval: np.ndarray):
                return ca.mtimes(_dm(self._staged(A, interval) * x_ref), Z)
        else:
            scale = np.concatenate([np.full(2 * n + 2, x_ref), x_ref * self.bump_scale])
            Z = ca.MX.sym("z", 3 * n + 2)

            def form(A: sparse.spmatrix, interval: np.ndarray):
                return ca.mtimes(_dm(sparse.csr_matrix(A) @ sparse.diags(scale)), Z)

        rows: list[tuple] = []  # (expression, lower, upper, stage of each row)

        def add(expr, lower, upper, interval):
            rows.append((expr, np.asarray(lower, float), np.asarray(upper, float), interval))

        add(form(self.P, every), np.zeros(n), np.full(n, np.inf), every)
        if lin_rows.any():
            interval = self.lin_interval[lin_rows]
            c = self.lin_c[lin_rows]
            add(form(self.lin_M[lin_rows], interval), self.lin_lo[lin_rows] - c, self.lin_hi[lin_rows] - c, interval)
        picked = np.flatnonzero(cub_rows)
        if picked.size:
            ivals = self.cub_interval[picked]
            for beta in self._cubic_bernstein(picked, form):
                add(beta, np.full(picked.size, -1.0), np.ones(picked.size), ivals)
        if staged:
            # the dynamics, first in each stage: (x_i+1, u_i+1) = (x(1) of interval i, v_i)
            nxt = sparse.csr_matrix((np.ones(2 * n), (np.arange(2 * n), np.concatenate([4 * every + 4, 4 * every + 5]))),
                                    shape=(2 * n, 4 * n + 2))
            carry = sparse.csr_matrix((np.ones(n), (every, 4 * every + 2)), shape=(n, 4 * n + 2))
            gap = ca.mtimes(_dm(nxt - sparse.vstack([self._staged(self.ends, every), carry]).tocsr()), Z)
            gaps = 2 * n
        else:
            # x_i+1 = x(1) of interval i (u is one variable per gridpoint: continuous by construction)
            shift = sparse.csr_matrix((np.ones(n), (every, every + 1)), shape=(n, 3 * n + 2))
            gap, gaps = form(shift - self.ends, every), n
        expr = ca.vertcat(gap, *(r[0] for r in rows))
        lower = np.concatenate([np.zeros(gaps)] + [r[1] for r in rows])
        upper = np.concatenate([np.zeros(gaps)] + [r[2] for r in rows])
        if staged:
            stage = np.concatenate([every, every] + [r[3] for r in rows])
            path = np.concatenate([np.zeros(gaps, dtype=int), np.ones(lower.size - gaps, dtype=int)])
            which = np.concatenate([np.zeros(n), np.ones(n), np.zeros(lower.size - gaps)])  # the x gap, then u's
            order = np.lexsort((which, path, stage))
            expr, lower, upper = expr[order.tolist()], lower[order], upper[order]
        weights = 0.5 * np.polynomial.legendre.leggauss(TIME_NODES)[1]
        T = 0
        for Xq, wt in zip(self.Q, weights):
            T += ca.sum1(ca.DM(wt * self.step) / ca.sqrt(form(Xq, every)))
        # the bumps are free where no row bends u: a tiny cost on them keeps the program's Hessian regular
        bumps = Z[3::4] if staged else Z[2 * n + 2 :]
        cost = T + BUMP_COST * float(self.step.sum() / np.sqrt(x_ref)) * ca.sumsqr(bumps) / n
        options = _solver_options(n, stage if staged else None)
        nlp = ca.nlpsol("third_order", solver, {"x": Z, "f": cost, "g": expr}, options)
        start, lbx, ubx = self._start(z0, x_ref, None if staged else scale)
        result = nlp(x0=start, lbx=lbx, ubx=ubx, lbg=lower, ubg=upper)
        stats = nlp.stats()
        if not staged:
            return np.asarray(result["x"]).ravel() * scale, stats
        zs = np.asarray(result["x"]).ravel() * x_ref
        stats["return_status"] = "Solve_Succeeded" if stats.get("success") else f"FATROP status {stats.get('return_status')}"
        return np.concatenate([zs[0::4], zs[1::4], zs[3::4] * self.bump_scale]), stats


def _solver_options(n: int, stage: np.ndarray | None) -> dict:
    """CasADi's options for IPOPT, or for FATROP given each row's ``stage`` (its stage structure)."""
    if stage is not None:
        ng = np.bincount(stage, minlength=n + 1) - np.concatenate([np.full(n, 2), [0]])
        return {
            "structure_detection": "manual", "N": n, "nx": [2] * (n + 1), "nu": [2] * n + [0],
            "ng": ng.tolist(), "expand": False, "print_time": False, "show_eval_warnings": False,
            "fatrop.print_level": 0, "fatrop.tol": SOLVER_TOLERANCE, "fatrop.max_iter": FATROP_ITERATIONS,
        }
    return {
        "print_time": False, "show_eval_warnings": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
        "ipopt.tol": SOLVER_TOLERANCE, "ipopt.constr_viol_tol": SOLVER_TOLERANCE,
        "ipopt.max_iter": MAX_ITERATIONS, "ipopt.mu_strategy": "adaptive",
        # MUMPS's workspace: IPOPT's default asks for 1000 % above MUMPS's estimate (58 MB on the Franka
        # task's fine grid, 17 MB used), which the factorization maps and faults in anew each iteration;
        # 100 % took 12 % less time there. IPOPT raises it itself where MUMPS runs short.
        "ipopt.mumps_mem_percent": MUMPS_MEMORY_PERCENT,
    }


def _pair(fraction: float | tuple[float, float]) -> tuple[float, float]:
    """A selection fraction as (linear rows', third-order rows')."""
    return (fraction, fraction) if np.isscalar(fraction) else (float(fraction[0]), float(fraction[1]))


def _grow(rows: np.ndarray, interval: np.ndarray, group: np.ndarray, n: int, reach: int) -> np.ndarray:
    """The rows of the same group (limit) as a marked row within ``reach`` of its interval, the marked ones included."""
    if not rows.any():
        return rows
    hit = np.zeros((int(group.max()) + 1, n), dtype=bool)
    hit[group[rows], interval[rows]] = True
    count = np.cumsum(np.pad(hit, ((0, 0), (reach + 1, reach))), axis=1)  # window sums over 2 reach + 1 intervals
    return (count[:, 2 * reach + 1 :] - count[:, : -(2 * reach + 1)] > 0)[group, interval]


#: What CasADi writes on sys.stderr when a Ctrl-C stops IPOPT's or FATROP's callbacks (3.6 to 3.8, in pieces):
#: ``CasADi - <date> WARNING("KeyboardInterruptException") [.../ipopt_nlp.cpp:95]``.
CASADI_INTERRUPT = 'WARNING("KeyboardInterruptException")'


class _WithoutCasadiInterrupt:
    """sys.stderr during a solve: every line passed on as it ends, but CasADi's own warning on a Ctrl-C that
    was noticed, which would stand beside the command line's one line ``interrupted: ...`` (status 130).

    CasADi has no option for it (``print_time``, ``ipopt.print_level``, ``ipopt.sb`` are IPOPT's and its
    timing's; the warning is its interface's, written through Python's sys.stderr): only that line, and only
    after a Ctrl-C, is left out; any other warning of the solve is written, at its line's end.
    """

    def __init__(self, stream, noticed: list[int]) -> None:
        self.stream, self.noticed, self.held = stream, noticed, ""

    def write(self, text: str) -> int:
        self.held += text
        *lines, self.held = self.held.split("\n")
        for line in lines:
            if not (self.noticed and CASADI_INTERRUPT in line):
                self.stream.write(line + "\n")
        return len(text)

    def release(self) -> None:
        """What is held of an unfinished line, written (no line of CasADi's is left unfinished)."""
        if self.held and not (self.noticed and CASADI_INTERRUPT in self.held):
            self.stream.write(self.held)
        self.held = ""

    def __getattr__(self, name: str):
        return getattr(self.stream, name)  # flush, isatty, fileno, encoding: the stream's own


@contextmanager
def _interrupts_noticed() -> Iterator[list[int]]:
    """A list that gets an entry if a Ctrl-C comes during the block, which still interrupts as Python's would.

    CasADi checks for signals in its iterations and stops the solver on a KeyboardInterrupt, but catches
    it: the solve returns a failed status (NonIpopt_Exception_Thrown), which read as limits that cannot be
    kept, and prints a warning of its own, which is left out (:class:`_WithoutCasadiInterrupt`). Only
    Python's own handler, in the main thread, is wrapped (a batch worker ignores SIGINT).
    """
    noticed: list[int] = []
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield noticed
        return

    def note(signum: int, frame: object) -> None:
        noticed.append(signum)
        signal.default_int_handler(signum, frame)  # raises KeyboardInterrupt, as before

    signal.signal(signal.SIGINT, note)
    stderr = sys.stderr
    quiet = sys.stderr = _WithoutCasadiInterrupt(stderr, noticed)
    try:
        yield noticed
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        quiet.release()
        sys.stderr = stderr


def solve_piece(
    rest_map: RestMap,
    xi: np.ndarray,
    linear: list[LinearRows],
    cubic: list[CubicRows],
    start: tuple[np.ndarray, np.ndarray | None, np.ndarray | None],
    breaks: np.ndarray,
    x_cap: np.ndarray | None = None,
    select: float | tuple[float, float] = SELECT_FRACTION,
    solver: str | None = None,
    hint: tuple[np.ndarray, float | tuple[float, float]] | None = None,
) -> PieceSolution:
    """The program on one piece from ``start`` = (x, u or None, m or None), its rows added as they near their bounds.

    The law's shape c follows the start point's time fractions (:meth:`IntervalLaw.time_shape`).
    ``select``: the first solve's rows are those that reach this fraction of their bound at the start
    (a pair: linear rows, third-order rows); ``hint`` = (z, fraction or pair): also those that reach
    it at z, a point in the program's variables (x, u, m) that the start need not be.
    """
    n = xi.size - 1
    solver = SOLVER if solver is None else solver
    x0, u0, m0 = start
    z = np.concatenate([x0, np.zeros(n + 1) if u0 is None else u0, np.zeros(n) if m0 is None else m0])
    shape = local_law(xi, z, np.zeros(n)).time_shape()
    began = time.perf_counter()
    program = PieceProgram(rest_map, xi, linear, cubic, breaks, shape, x_cap)
    setup = time.perf_counter() - began
    lin_select, cub_select = _pair(select)
    lin_use, cub_use = program.usage(z)
    lin_rows, cub_rows = lin_use >= lin_select, cub_use >= cub_select
    if hint is not None:
        lin_hint, cub_hint = _pair(hint[1])
        lin_at, cub_at = program.usage(hint[0])
        lin_rows |= lin_at >= lin_hint
        cub_rows |= cub_at >= cub_hint
    iterations, seconds, status = 0, 0.0, ""
    z_start = z  # every round starts here: a solution that broke rows it was not given is no start
    for round_ in range(MAX_ROUNDS + 1):
        if round_ == MAX_ROUNDS:  # the selection did not settle: the whole program, slower but always right
            lin_rows[:], cub_rows[:] = True, True
        started = time.perf_counter()
        with _interrupts_noticed() as noticed:
            z_new, stats = program.solve(z_start, lin_rows, cub_rows, solver)
            if stats["return_status"] not in SUCCESS and solver == "fatrop" and not noticed:
                iterations += stats["iter_count"]
                z_new, stats = program.solve(z_start, lin_rows, cub_rows, "ipopt")
        if noticed:  # CasADi caught the Ctrl-C and returned a failed solve: it is the Ctrl-C, not the limits
            raise KeyboardInterrupt
        seconds += time.perf_counter() - started
        iterations += stats["iter_count"]
        status = stats["return_status"]
        if status not in SUCCESS:
            raise SolverError(
                f"the third-order program on [{rest_map.s_a:.6g}, {rest_map.s_b:.6g}] m found no plan ({status} after "
                f"{stats['iter_count']} iterations): check that the jerk and torque-rate limits are not far below "
                "what the other limits allow, or try another gridpoint count"
            )
        z = z_new
        lin_bad, cub_bad = program.violation(z)
        lin_use, cub_use = program.usage(z)
        broken = (lin_bad > ROW_TOLERANCE).any() or (cub_bad > ROW_TOLERANCE).any()
        reach = GROW_REACH * 2**round_
        lin_rows |= _grow(lin_bad > ROW_TOLERANCE, program.lin_interval, program.lin_group, n, reach) | (lin_use >= NEAR_FRACTION)
        cub_rows |= _grow(cub_bad > ROW_TOLERANCE, program.cub_interval, program.cub_group, n, reach) | (cub_use >= NEAR_FRACTION)
        if not broken:
            break
    else:
        raise SolverError(
            f"the third-order program on [{rest_map.s_a:.6g}, {rest_map.s_b:.6g}] m breaks its rows by "
            f"{max(float(lin_bad.max(initial=0.0)), float(cub_bad.max(initial=0.0))):.3g} even with all of them: "
            "try another gridpoint count"
        )
    worst = max(float(lin_use.max(initial=0.0)), float(cub_use.max(initial=0.0)))
    return PieceSolution(
        rest_map, xi, z[: n + 1], z[n + 1 : 2 * n + 2], z[2 * n + 2 :], shape, iterations, seconds, setup, status,
        (int(lin_rows.sum()), int(lin_rows.size), int(cub_rows.sum()), int(cub_rows.size)), worst, program,
    )
