r"""The minimum-time plan under jerk and torque-rate limits: a nonlinear program on each rest-to-rest piece.

TOPP-RA (the second-order planner, :mod:`.planner`) is exact for limits on (4.14)
:math:`h(s, \dot s) \le \ddot s \le \gamma(s, \dot s)`: its optimum is bang-bang in
:math:`\ddot s`, so joint accelerations and torques jump at every switch. A jerk or
torque-rate limit bounds :math:`\dddot s` too, which couples neighbouring grid
intervals: the controllable sets of reachability analysis become two-dimensional (in
:math:`\dot s` and :math:`\ddot s`) and TOPP-RA's stage-wise pass no longer applies. Here,
as in Debrouwere et al. (2013) and Lipp and Boyd (2014), the problem is a nonlinear program
on the grid, solved by IPOPT (through CasADi, with exact derivatives):

- on each rest-to-rest piece (Theorem 4.1 still splits the path there) the path is
  reparameterized by :math:`\xi` (:mod:`.rest_map`), so that rest to third order
  (:math:`\dot s = \ddot s = 0`) holds at both ends for any finite :math:`\dot\xi`;
- the variables are :math:`x_i = \dot\xi_i^2` and :math:`u_i = \ddot\xi_i` at the gridpoints,
  u linear in :math:`\xi` on each interval, so :math:`x_{i+1} = x_i + \Delta_i (u_i + u_{i+1})`;
- the time :math:`\sum_i \Delta_i \int_0^1 x(\theta)^{-1/2} d\theta` (4.17), a convex function
  of (x, u), by Gauss-Legendre quadrature;
- every limit is kept at five nodes per interval through the Bernstein coefficients of the
  quartic through its values (:mod:`~toppra_contact.constraints.third_order`): linear in (x, u)
  for the torques (4.13), accelerations and speeds, and :math:`\dot\xi (A x + B u + C w + E)`
  for jerk and torque rate.

TOPP-RA's plan with the same lower-order limits comes first: it checks that the task
is feasible at all (with its clear errors), and its speeds start IPOPT. Its tf is a lower
bound of this plan's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from ..constraints.third_order import BERNSTEIN, NODES, CubicRows, LinearRows, NodeGrid, limit_rows
from ..exceptions import DynamicsError, SolverError
from ..robot.impact import Transition
from ..robot.kinematics import JointPath
from .rest_map import RestMap

#: Gauss-Legendre nodes for each interval's time in the program (x is quadratic there and bounded
#: away from 0, so 6 nodes give the integral to rounding on the shipped tasks), and for the plan's times.
TIME_NODES = 6
PLAN_TIME_NODES = 12
#: IPOPT's tolerances: the plan keeps its rows to ROW_TOLERANCE (relative to each limit).
IPOPT_TOLERANCE = 1e-10
ROW_TOLERANCE = 1e-7
MAX_ITERATIONS = 3000


@dataclass
class PieceSolution:
    """One rest-to-rest piece solved: the grid in xi, x = xi'^2 and u = xi'' at its gridpoints.

    Attributes:
        rest_map: s(xi) on the piece.
        xi: Gridpoints in xi, shape (N + 1,).
        x, u: Shape (N + 1,).
        iterations: IPOPT's iterations; seconds: its wall time (the program's set-up apart).
        worst_row: The largest row value on the rows' Bernstein coefficients (1 at a binding limit).
    """

    rest_map: RestMap
    xi: np.ndarray
    x: np.ndarray
    u: np.ndarray
    iterations: int = 0
    seconds: float = 0.0
    setup_seconds: float = 0.0
    status: str = ""
    worst_row: float = 0.0
    binding: list = field(default_factory=list)


def _node_maps(step: np.ndarray, shape: np.ndarray, thetas: np.ndarray = NODES):
    """Sparse maps z = (x_0..x_N, u_0..u_N) -> x, u and w at each fraction theta of every interval."""
    from .third_order_plan import model_coefficients

    n = step.size
    i = np.arange(n)
    cols = (i, n + 1 + i, n + 2 + i)  # x_i, u_i, u_i+1
    X, U, W = [], [], []
    for th in thetas:
        (xa, xb), (ua, ub), (wa, wb) = model_coefficients(np.full(n, th), shape, step)
        X.append(_rows3(n, cols, np.ones(n), xa, xb))
        U.append(_rows3(n, cols, np.zeros(n), ua, ub))
        W.append(_rows3(n, cols, np.zeros(n), wa, wb))
    return X, U, W


def _rows3(n: int, cols: tuple[np.ndarray, ...], cx: np.ndarray, cu0: np.ndarray, cu1: np.ndarray) -> sparse.csr_matrix:
    data = np.concatenate([cx, cu0, cu1])
    rows = np.tile(np.arange(n), 3)
    return sparse.csr_matrix((data, (rows, np.concatenate(cols))), shape=(n, 2 * (n + 1)))


def _dm(matrix: sparse.spmatrix):
    """A scipy sparse matrix as a CasADi DM with the same sparsity."""
    import casadi as ca

    m = sparse.csc_matrix(matrix)
    m.sort_indices()
    sp = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(sp, m.data)


def _node_coefficients(step: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """x, u at every node as forms in (x_i, u_i, u_i+1): shape (2, 3, N, K) (quantity, variable, interval, node)."""
    from .third_order_plan import model_coefficients

    theta = np.broadcast_to(NODES, (step.size, NODES.size))
    (xa, xb), (ua, ub), _ = model_coefficients(theta, shape[:, None], step[:, None])
    one, zero = np.ones_like(xa), np.zeros_like(xa)
    return np.array([[one, xa, xb], [zero, ua, ub]])


def _linear_rows(rows: LinearRows, coefficients: np.ndarray, breaks: np.ndarray):
    r"""Every Bernstein row of a linear block: matrix (R, 2(N+1)), constant (R,), bounds (R,), interval and column.

    Row (i, j, col) is :math:`\sum_k C_{jk} (a_k u(\theta_k) + b_k x(\theta_k) + c_k)` over the nodes
    of interval i. The coefficient j = 4 (the interval's end) is the next interval's j = 0 but at
    breakpoints (``breaks``: intervals whose end is one) and at the last interval. Rows whose
    coefficients all vanish (where s' = s'' = 0, at rest) are checked against their bounds and left out.
    """
    n, k, m = rows.a.shape
    X, U = coefficients  # (3, N, K) each: on x_i, u_i, u_i+1
    # per (variable, interval, node, column), then the Bernstein sums over the nodes: (variable, N, j, m)
    per_node = rows.a[None] * U[..., None] + rows.b[None] * X[..., None]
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
    interval, j, col = np.nonzero(live)
    r = np.arange(interval.size)
    data = np.concatenate([coef[v][live] for v in range(3)])
    columns = np.concatenate([interval, n + 1 + interval, n + 2 + interval])
    M = sparse.csr_matrix((data, (np.tile(r, 3), columns)), shape=(interval.size, 2 * (n + 1)))
    return (M, const[live], np.broadcast_to(lower, live.shape)[live], np.broadcast_to(upper, live.shape)[live],
            interval, col)


class PieceProgram:
    """The program of the module on one rest-to-rest piece, built once, solved with any selection of its rows.

    Most rows never come near their limits; IPOPT's cost grows with the rows it is
    given, so :meth:`solve` takes a selection, and :func:`solve_piece` adds rows until
    every one holds.
    """

    def __init__(
        self, rest_map: RestMap, xi: np.ndarray, linear: list[LinearRows], cubic: list[CubicRows], breaks: np.ndarray,
        shape: np.ndarray,
    ) -> None:
        self.rest_map, self.xi, self.shape = rest_map, xi, shape
        self.x_cap: np.ndarray | None = None
        n = self.n = xi.size - 1
        self.step = np.diff(xi)
        self.X, self.U, self.W = _node_maps(self.step, shape)
        coefficients = _node_coefficients(self.step, shape)
        parts = [_linear_rows(rows, coefficients, breaks) for rows in linear]
        self.lin_M = sparse.vstack([p[0] for p in parts]).tocsr()
        self.lin_c, self.lin_lo, self.lin_hi = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
        self.lin_interval = np.concatenate([p[4] for p in parts])
        self.lin_names = [(rows.names[c]) for rows, p in zip(linear, parts) for c in p[5]]
        # third-order rows: one entry per (block, interval, column), its five nodes' coefficients
        self.cub = [(np.repeat(np.arange(n), r.A.shape[2]), np.tile(np.arange(r.A.shape[2]), n), r) for r in cubic]
        self.cub_names = [r.names[c] for _, cols, r in self.cub for c in cols]
        self.cub_interval = np.concatenate([i for i, _, _ in self.cub]) if self.cub else np.empty(0, int)
        i = np.arange(n)
        # x_i+1 = x(1) of interval i
        ends = _node_maps(self.step, shape, np.array([1.0]))[0][0]
        self.E = (ends - sparse.csr_matrix((np.ones(n), (i, i + 1)), shape=(n, 2 * (n + 1)))).tocsr()
        self.Q = _node_maps(self.step, shape, 0.5 * (np.polynomial.legendre.leggauss(TIME_NODES)[0] + 1.0))[0]
        self.P = _rows3(n, (i, n + 1 + i, n + 2 + i), np.ones(n), self.step, np.zeros(n))

    # --- values at a point (numpy) ---------------------------------------
    def linear_values(self, z: np.ndarray) -> np.ndarray:
        return self.lin_M @ z + self.lin_c

    def cubic_values(self, z: np.ndarray) -> np.ndarray:
        """The Bernstein coefficients of every third-order row, shape (rows, 5)."""
        if not self.cub:
            return np.zeros((0, NODES.size))
        xk = np.stack([Xk @ z for Xk in self.X], axis=1)  # (N, K)
        uk = np.stack([Uk @ z for Uk in self.U], axis=1)
        wk = np.stack([Wk @ z for Wk in self.W], axis=1)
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
        """A map of z = (x_0..x_N, u_0..u_N) whose row r reads interval ``interval[r]`` only, as a map of the
        stage vector (x_0, u_0, v_0, x_1, ...): (x_i, u_i, u_i+1) of interval i are its stage's (x_i, u_i, v_i)."""
        n = self.n
        A = sparse.coo_matrix(A)
        i = interval[A.row]
        col = np.where(A.col == i, 3 * i, np.where(A.col == n + 1 + i, 3 * i + 1, 3 * i + 2))
        return sparse.csr_matrix((A.data, (A.row, col)), shape=(A.shape[0], 3 * n + 2))

    def solve(self, z0: np.ndarray, lin_rows: np.ndarray, cub_rows: np.ndarray, solver: str = "fatrop") -> tuple[np.ndarray, dict]:
        """The program on the rows selected (boolean masks), from z0 = (x, u); returns z and the solver's statistics.

        The variables are staged as an optimal-control problem: interval i's state (x_i, u_i) and
        control v_i = u_i+1, with the model's end point as its dynamics, so that FATROP (a
        structure-exploiting interior-point method, Vanroye et al. 2023) solves it in time linear
        in the grid; IPOPT takes the same program (``solver="ipopt"``).
        """
        import casadi as ca

        n = self.n
        x_ref = float(np.median(z0[: n + 1]))
        if not (np.isfinite(x_ref) and x_ref > 0.0):
            x_ref = 1.0
        every = np.arange(n)
        Z = ca.MX.sym("z", 3 * n + 2)  # scaled: x / x_ref, u / x_ref
        rows: list[tuple] = []  # (expression, lower, upper, interval of each row)

        def add(expr, lower, upper, interval):
            rows.append((expr, np.asarray(lower, float), np.asarray(upper, float), interval))

        P = self._staged(self.P, every) * x_ref
        add(ca.mtimes(_dm(P), Z), np.zeros(n), np.full(n, np.inf), every)
        if lin_rows.any():
            interval = self.lin_interval[lin_rows]
            M = self._staged(self.lin_M[lin_rows], interval) * x_ref
            c = self.lin_c[lin_rows]
            add(ca.mtimes(_dm(M), Z), self.lin_lo[lin_rows] - c, self.lin_hi[lin_rows] - c, interval)
        picked = np.flatnonzero(cub_rows)
        if picked.size:
            blocks = np.repeat(np.arange(len(self.cub)), [len(i) for i, _, _ in self.cub])
            offsets = np.concatenate([[0], np.cumsum([len(i) for i, _, _ in self.cub])])
            ivals = self.cub_interval[picked]
            select = lambda A: self._staged(sparse.csr_matrix(A)[ivals], ivals) * x_ref  # noqa: E731
            coef = {name: [] for name in "ABCE"}
            for t in range(NODES.size):
                for name in "ABCE":
                    parts = []
                    for b, (i, cols, r) in enumerate(self.cub):
                        mine = picked[blocks[picked] == b] - offsets[b]
                        parts.append(getattr(r, name)[i[mine], t, cols[mine]])
                    coef[name].append(np.concatenate(parts))
            values = []
            for t in range(NODES.size):
                xk = ca.mtimes(_dm(select(self.X[t])), Z)
                uk = ca.mtimes(_dm(select(self.U[t])), Z)
                wk = ca.mtimes(_dm(select(self.W[t])), Z)
                lin = ca.DM(coef["A"][t]) * xk + ca.DM(coef["B"][t]) * uk + ca.DM(coef["C"][t]) * wk + ca.DM(coef["E"][t])
                values.append(ca.sqrt(xk) * lin)
            for j in range(NODES.size):
                beta = sum(BERNSTEIN[j, t] * values[t] for t in range(NODES.size) if BERNSTEIN[j, t] != 0.0)
                add(beta, np.full(picked.size, -1.0), np.ones(picked.size), ivals)
        # the dynamics: (x_i+1, u_i+1) = (x(1) of interval i, v_i)
        ends = self._staged(_node_maps(self.step, self.shape, np.array([1.0]))[0][0], every)
        nxt = sparse.csr_matrix((np.ones(2 * n), (np.arange(2 * n), np.concatenate([3 * every + 3, 3 * every + 4]))),
                                shape=(2 * n, 3 * n + 2))
        carry = sparse.csr_matrix((np.ones(n), (every, 3 * every + 2)), shape=(n, 3 * n + 2))
        gap = ca.mtimes(_dm(nxt - sparse.vstack([ends, carry]).tocsr()), Z)  # x rows of all intervals, then u rows
        # stage order for FATROP: per interval its two gap rows, then its path rows
        expr = ca.vertcat(gap, *(r[0] for r in rows))
        lower = np.concatenate([np.zeros(2 * n)] + [r[1] for r in rows])
        upper = np.concatenate([np.zeros(2 * n)] + [r[2] for r in rows])
        stage = np.concatenate([every, every] + [r[3] for r in rows])
        first = np.concatenate([np.zeros(2 * n, dtype=int), np.ones(lower.size - 2 * n, dtype=int)])
        sub = np.concatenate([np.zeros(n), np.ones(n), np.zeros(lower.size - 2 * n)])  # x gap before u gap
        order = np.lexsort((sub, first, stage))
        expr, lower, upper = expr[order.tolist()], lower[order], upper[order]
        weights = 0.5 * np.polynomial.legendre.leggauss(TIME_NODES)[1]
        T = 0
        for Xq, wt in zip(self.Q, weights):
            T += ca.sum1(ca.DM(wt * self.step) / ca.sqrt(ca.mtimes(_dm(self._staged(Xq, every) * x_ref), Z)))
        if solver == "fatrop":
            ng = np.bincount(stage, minlength=n + 1) - np.concatenate([np.full(n, 2), [0]])
            options = {
                "structure_detection": "manual", "N": n, "nx": [2] * (n + 1), "nu": [1] * n + [0],
                "ng": ng.tolist(), "expand": False, "print_time": False,
                "fatrop.print_level": 0, "fatrop.tol": IPOPT_TOLERANCE,
                "fatrop.max_iter": MAX_ITERATIONS,
            }
        else:
            options = {
                "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "ipopt.tol": IPOPT_TOLERANCE, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": MAX_ITERATIONS,
                "ipopt.mu_strategy": "adaptive",
            }
        t_build = time.process_time()
        nlp = ca.nlpsol("third_order", solver, {"x": Z, "f": T, "g": expr}, options)
        t_build = time.process_time() - t_build
        z0s = np.empty(3 * n + 2)
        z0s[0::3], z0s[1::3], z0s[2::3] = z0[: n + 1], z0[n + 1 :], z0[n + 2 :]
        lbx = np.full(3 * n + 2, -np.inf)
        lbx[0::3] = 1e-12
        ubx = np.full(3 * n + 2, np.inf)
        if self.x_cap is not None:  # never binding: keeps a program with few rows bounded
            ubx[0::3] = self.x_cap / x_ref
        t_run = time.process_time()
        result = nlp(x0=z0s / x_ref, lbx=lbx, ubx=ubx, lbg=lower, ubg=upper)
        t_run = time.process_time() - t_run
        stats = nlp.stats()
        stats["cpu_build"], stats["cpu_run"] = t_build, t_run
        zs = np.asarray(result["x"]).ravel() * x_ref
        if solver == "fatrop":
            stats["return_status"] = "Solve_Succeeded" if stats.get("success") else str(stats.get("return_status"))
        return np.concatenate([zs[0::3], zs[1::3]]), stats


#: A row joins the program once its value reaches this fraction of its bound at the start point or any
#: later solution; after a solve every row is checked, and the program is solved again with those that
#: went beyond (ROW_TOLERANCE), until none does.
SELECT_FRACTION = 0.5
MAX_ROUNDS = 8


#: The model's shape c (:func:`~.third_order_plan.shape_terms`) is set from the previous solution and
#: the program solved again until c moves less than this.
SHAPE_TOLERANCE = 1e-3
SHAPE_ROUNDS = 1


def _law(xi: np.ndarray, z: np.ndarray, shape: np.ndarray):
    from .third_order_plan import IntervalLaw

    n = xi.size - 1
    return IntervalLaw(np.zeros(n, int), xi[:-1], np.diff(xi), z[:n], z[n + 1 : 2 * n + 1], z[n + 2 :], shape)


def solve_piece(
    rest_map: RestMap,
    xi: np.ndarray,
    linear: list[LinearRows],
    cubic: list[CubicRows],
    x_guess: np.ndarray,
    breaks: np.ndarray,
    u_guess: np.ndarray | None = None,
    select: float = SELECT_FRACTION,
    shape: np.ndarray | None = None,
    x_cap: np.ndarray | None = None,
    solver: str = "fatrop",
) -> PieceSolution:
    """The program on one piece, from (x_guess, u_guess), its rows added as they come near their bounds.

    The shape c of each interval's model follows its time fraction: set from the start
    point, then from each solution, until it settles.
    """
    n = xi.size - 1
    z = np.concatenate([x_guess, np.zeros(n + 1) if u_guess is None else u_guess])
    if shape is None:
        shape = _law(xi, z, np.zeros(n)).time_shape()
    lin_rows = cub_rows = None
    iterations, seconds, setup, status = 0, 0.0, 0.0, ""
    for round_ in range(SHAPE_ROUNDS):
        began = time.perf_counter()
        program = PieceProgram(rest_map, xi, linear, cubic, breaks, shape)
        program.x_cap = x_cap
        setup += time.perf_counter() - began
        if lin_rows is None:
            lin_use, cub_use = program.usage(z)
            lin_rows, cub_rows = lin_use >= select, cub_use >= select
        for _ in range(MAX_ROUNDS):
            started = time.perf_counter()
            z_new, stats = program.solve(z, lin_rows, cub_rows, solver)
            seconds += time.perf_counter() - started
            iterations += stats["iter_count"]
            status = stats["return_status"]
            if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
                raise SolverError(
                    f"the third-order program on [{rest_map.s_a:.6g}, {rest_map.s_b:.6g}] m found no plan ({status} after "
                    f"{stats['iter_count']} IPOPT iterations): check that the jerk and torque-rate limits are not far "
                    "below what the other limits allow, or try another gridpoint count"
                )
            z = z_new
            lin_bad, cub_bad = program.violation(z)
            lin_use, cub_use = program.usage(z)
            broken = (lin_bad > ROW_TOLERANCE).any() or (cub_bad > ROW_TOLERANCE).any()
            lin_rows |= (lin_bad > ROW_TOLERANCE) | (lin_use >= 1.0 - 1e-3)
            cub_rows |= (cub_bad > ROW_TOLERANCE) | (cub_use >= 1.0 - 1e-3)
            if not broken:
                break
        else:
            raise SolverError(
                f"the third-order program on [{rest_map.s_a:.6g}, {rest_map.s_b:.6g}] m kept breaking rows it was not given"
            )
        if round_ + 1 == SHAPE_ROUNDS:
            break  # the solution's own shape: the plan's law is the one solved
        new_shape = _law(xi, z, shape).time_shape()
        if np.max(np.abs(new_shape - shape), initial=0.0) <= SHAPE_TOLERANCE:
            break
        shape = new_shape
    worst = max(float(lin_use.max(initial=0.0)), float(cub_use.max(initial=0.0)))
    sol = PieceSolution(rest_map, xi, z[: n + 1], z[n + 1 :], iterations, seconds, setup, status, worst)
    sol.shape = shape
    sol.rows = (int(lin_rows.sum()), int(lin_rows.size), int(cub_rows.sum()), int(cub_rows.size))
    sol.program = program
    return sol


#: Gridpoints of a third-order plan when none are asked for (all pieces together).
DEFAULT_GRIDPOINTS = 1000
#: Even gridpoints of the TOPP-RA plan that comes first (feasibility, the start point, an upper bound of
#: x): it need not be converged.
INNER_GRIDPOINTS = 500
#: A jump |Bbar(s+) - Bbar(s-)| above this (relative to |Bbar|, or 1) makes a breakpoint a rest point
#: under third-order limits: q'' = B sdd + Bbar sd^2 would jump there, an infinite jerk unless sd = 0.
CURVATURE_TOLERANCE = 1e-8


def curvature_jumps(joint: JointPath, s: np.ndarray) -> list[float]:
    """The breakpoints among ``s`` where Q'' jumps."""
    out = []
    for b in s:
        left, right = joint.evaluate([b], "left").Bbar[0], joint.evaluate([b], "right").Bbar[0]
        if np.linalg.norm(right - left) > CURVATURE_TOLERANCE * max(1.0, float(np.linalg.norm(left))):
            out.append(float(b))
    return out


#: Gridpoints of the first, coarse solve (all rows), whose times place the fine grid and start it.
COARSE_GRIDPOINTS = 200
#: Shares of the fine grid's density: uniform in xi, and uniform in the coarse plan's time.
UNIFORM_SHARE = 0.3
TIME_SHARE = 0.7


def _marks(maps: list[RestMap], breaks_s: np.ndarray) -> np.ndarray:
    """Where every grid must have a gridpoint, in xi: the pieces' ends, breakpoints and kinks, ramp joints."""
    marks = []
    for m in maps:
        inside = breaks_s[(breaks_s > m.s_a) & (breaks_s < m.s_b)]
        marks.append(np.concatenate([[m.s_a], m.inverse(inside), m.joints, [m.s_b]]))
    return np.unique(np.concatenate(marks))


def _snap(s: np.ndarray, breaks_s: np.ndarray) -> np.ndarray:
    """s(xi) at the gridpoints with every breakpoint exactly itself (the inverse map is exact to rounding only)."""
    s = s.copy()
    for b in breaks_s:
        k = int(np.argmin(np.abs(s - b)))
        if abs(s[k] - b) <= 1e-9 * max(1.0, abs(b)):
            s[k] = b
    return s


def _split(maps: list[RestMap], grid: np.ndarray) -> list[np.ndarray]:
    return [grid[(grid >= m.s_a) & (grid <= m.s_b)] for m in maps]


def _guess(second, m: RestMap, xi: np.ndarray) -> np.ndarray:
    """x = xi'^2 from TOPP-RA's speeds, capped near the ends (where s'(xi) vanishes)."""
    s, d1, _, _ = m.derivatives(xi)
    sd = np.interp(s, second.gridpoints, second.sd)
    s_cap, d1_cap, _, _ = m.derivatives(m.joints)
    cap = float(np.max((np.interp(s_cap, second.gridpoints, second.sd) / d1_cap) ** 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(d1 > 0.0, (sd / d1) ** 2, cap)
    return np.clip(x, 1e-2 * cap, cap) * 0.25


#: The program's x is bounded by this multiple of TOPP-RA's controllable set (a plan that keeps the
#: third-order limits keeps the second-order ones, so it can always stop by its piece's end).
CAP_MARGIN = 2.0


def _cap(second, m: RestMap, xi: np.ndarray) -> np.ndarray:
    """An upper bound of x = xi'^2 at the gridpoints: CAP_MARGIN times TOPP-RA's controllable set, in xi."""
    bound = np.concatenate([second.subproblems[0].controllable[:, 1]] + [sub.controllable[1:, 1] for sub in second.subproblems[1:]])
    s, d1, _, _ = m.derivatives(xi)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = CAP_MARGIN * np.interp(s, second.gridpoints, bound) / d1**2
    return np.where(np.isfinite(cap) & (d1 > 0.0), np.maximum(cap, 1e-9), np.inf)


def _solve_grid(second, maps, grids, marks, breaks_s, constraints, jerk, torque_rate, gravity_compensated, starts=None, select=SELECT_FRACTION):
    """Every piece solved on its grid (``starts``: (x, u) per piece to begin from; else TOPP-RA's speeds)."""
    joint = second.joint_path
    out = []
    for k, (m, xi) in enumerate(zip(maps, grids)):
        th = xi[:-1, None] + NODES[None, :] * np.diff(xi)[:, None]
        nodes = NodeGrid(xi, *m.derivatives(th))
        s_grid = _snap(m.derivatives(xi)[0], breaks_s)
        nodes.s[:, 0], nodes.s[:, -1] = s_grid[:-1], s_grid[1:]  # the ends exactly the gridpoints
        linear, cubic = limit_rows(constraints, joint.restrict(m.s_a, m.s_b), nodes, jerk, torque_rate, gravity_compensated)
        breaks = np.flatnonzero(np.isin(xi[1:-1], marks))
        x0, u0 = (_guess(second, m, xi), None) if starts is None else starts[k]
        out.append(solve_piece(m, xi, linear, cubic, x0, breaks, u0, select, x_cap=_cap(second, m, xi)))
    return out


#: The static torque may jump by this fraction of a joint's torque-rate limit times 1 s (rounding) where
#: a torque-rate limit holds: beyond it, the command would step.
STEP_TOLERANCE = 1e-9


def check_continuous_command(second, torque_rate: np.ndarray, gravity_compensated: bool) -> None:
    """With a torque-rate limit the command must be continuous: refuse a force that steps on or off.

    At every breakpoint (and at the path's ends, where the command before the first sample is
    g(q)), the torque that holds the tool at rest there, :math:`c = g - J^T (n - \mu t) f`, must be
    the same from both sides; a normal force that starts or stops without a ramp makes it jump.
    """
    from ..constraints.forces import law_values

    joint = second.joint_path
    cartesian = joint.cartesian
    constraint = second.subproblems[0].constraints[0]
    scale = np.asarray(torque_rate, dtype=float)
    for k, (s_in, s_out) in enumerate(cartesian.contact_intervals):
        for s, side, what in ((s_in, "right", "starts"), (s_out, "left", "stops")):
            f = float(law_values(cartesian, second.laws, np.array([s]), side)[0][0])
            if f > STEP_TOLERANCE * float(scale.min()):
                label = "[contact]" if len(cartesian.contact_intervals) == 1 else f"contact piece {k + 1}"
                raise DynamicsError(
                    f"{label}: the normal force {what} at {f:.6g} N at s = {s:.6g} m, so the commanded torque would "
                    "step there, and [limits] torque_rate asks for a continuous command: give the contact a force "
                    "ramp ([contact] ramp = a length in m, over which the force rises from 0 and falls back to 0)"
                )
    for b in cartesian.breakpoints[1:-1]:
        terms = [constraint.terms(joint, joint.evaluate([b], side), side) for side in ("left", "right")]
        c = [t.g[0] * (0.0 if gravity_compensated else 1.0) - t.w[0] * t.f_lo[0] for t in terms]
        if np.any(np.abs(c[1] - c[0]) > STEP_TOLERANCE * scale):
            raise DynamicsError(
                f"at s = {b:.6g} m the torque that holds the tool steps by {np.abs(c[1] - c[0]).max():.3g} N m "
                "(the contact force or its friction changes direction there), and [limits] torque_rate asks for a "
                "continuous command: ramp the force to 0 there, or round the corner"
            )


def _durations(piece: PieceSolution) -> np.ndarray:
    """Each interval's time in a solved piece (Gauss-Legendre on the quadratic x)."""
    from .third_order_plan import IntervalLaw

    return _law(piece.xi, np.concatenate([piece.x, piece.u]), piece.shape).durations()


def plan_third_order(
    second,
    jerk: np.ndarray | None,
    torque_rate: np.ndarray | None,
    gravity_compensated: bool = False,
    gridpoints: int | None = None,
):
    """The minimum-time plan of ``second``'s path and limits, also keeping the jerk and torque-rate limits.

    ``second``: TOPP-RA's plan (:func:`~toppra_contact.planning.planner.plan_path`) with the same
    lower-order limits. Rest points are those of ``second`` and, with these limits, every breakpoint
    where Q'' jumps.
    """
    from .third_order_plan import IntervalLaw, ThirdOrderPlan

    started = time.perf_counter()
    if torque_rate is not None:
        check_continuous_command(second, torque_rate, gravity_compensated)
    joint = second.joint_path
    cartesian = joint.cartesian
    constraints = second.subproblems[0].constraints
    breakpoints = cartesian.breakpoints
    rests = sorted({tr.s for tr in second.transitions if tr.rest} | set(curvature_jumps(joint, breakpoints[1:-1])))
    cuts = [float(second.gridpoints[0])] + rests + [float(second.gridpoints[-1])]
    maps = [RestMap(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    from ..constraints.forces import law_kinks

    breaks_s = np.union1d(breakpoints, law_kinks(second.laws))
    marks = _marks(maps, breaks_s)
    count = DEFAULT_GRIDPOINTS if gridpoints is None else gridpoints
    from .planner import make_gridpoints  # the second-order planner's rule (imported at call time: no cycle)

    coarse = min(count, max(COARSE_GRIDPOINTS, 3 * marks.size))
    grids = _split(maps, make_gridpoints(marks, coarse))
    pieces = _solve_grid(second, maps, grids, marks, breaks_s, constraints, jerk, torque_rate, gravity_compensated, select=-np.inf)
    if coarse < count:
        # the fine grid: evenly in a blend of xi and the coarse plan's time, started from the coarse plan
        xi_all = np.concatenate([grids[0]] + [g[1:] for g in grids[1:]])
        dt = np.concatenate([_durations(p) for p in pieces])
        density = UNIFORM_SHARE / (xi_all[-1] - xi_all[0]) + TIME_SHARE * (dt / np.diff(xi_all)) / dt.sum()
        fine = _split(maps, make_gridpoints(marks, count, (xi_all, density)))
        starts = [(np.interp(f, p.xi, p.x), np.interp(f, p.xi, p.u)) for f, p in zip(fine, pieces)]
        pieces = _solve_grid(second, maps, fine, marks, breaks_s, constraints, jerk, torque_rate, gravity_compensated, starts)
        grids = fine
    laws = [
        IntervalLaw(np.full(xi.size - 1, k), xi[:-1], np.diff(xi), p.x[:-1], p.u[:-1], p.u[1:], p.shape)
        for k, (xi, p) in enumerate(zip(grids, pieces))
    ]
    law = IntervalLaw(
        *(np.concatenate([getattr(l, f) for l in laws]) for f in ("piece", "xi", "step", "x0", "u0", "u1", "shape")), maps=maps
    )
    s_all = [maps[0].derivatives(grids[0])[0]] + [m.derivatives(g)[0][1:] for m, g in zip(maps[1:], grids[1:])]
    sd_all = [maps[0].derivatives(grids[0])[1] * np.sqrt(pieces[0].x)] + [
        m.derivatives(g)[1][1:] * np.sqrt(p.x[1:]) for m, g, p in zip(maps[1:], grids[1:], pieces[1:])
    ]
    grid = _snap(np.concatenate(s_all), breaks_s)
    grid[0], grid[-1] = second.gridpoints[0], second.gridpoints[-1]
    # the plan stops where Q'' jumps too: those entries and exits are rest points now
    transitions = [Transition(tr.s, tr.tangent, tr.rest or tr.s in rests, tr.impulse) for tr in second.transitions]
    plan = ThirdOrderPlan(
        joint, second.laws, second.torque_limit, grid, np.concatenate(sd_all), transitions, second.subproblems,
        gravity_compensated=gravity_compensated, jerk_limit=jerk, torque_rate_limit=torque_rate,
    )
    plan.law = law
    plan._t_grid = np.concatenate([[0.0], np.cumsum(law.durations())])
    plan.second_order = second
    plan.solver = pieces
    plan.solve_seconds = sum(p.seconds + p.setup_seconds for p in pieces)
    plan.timings = {**second.timings, "third_order": time.perf_counter() - started}
    return plan
