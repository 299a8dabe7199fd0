"""The discretized time-optimal problem as one linear program (HiGHS), for independent checks.

Variables per rest-to-rest piece with gridpoints s_0..s_M: x_0..x_M (sd^2) and
u_0..u_M (the last row's u is free, as in toppra). Constraints: the torque
rows F (a_i u_i + b_i x_i + c_i) <= h, x_i+1 = x_i + 2 delta_i u_i, x >= 0,
x_0 = x_M = 0. Objective: maximise sum(x), which on the paper's tasks gives
TOPP-RA's time-optimal profile (test_lp_reference.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog


def solve_lp(blocks) -> np.ndarray | None:
    """x at every gridpoint of the consecutive pieces ``blocks`` = [(gridpoints, (a, b, c, F, h, ...)), ...].

    None if the LP is infeasible.
    """
    offsets, n_vars = [], 0
    for grid, _ in blocks:
        offsets.append(n_vars)
        n_vars += 2 * grid.size
    rows_ub, rhs_ub, rows_eq, objective = [], [], [], np.zeros(n_vars)
    bounds: list[tuple[float | None, float | None]] = [(0.0, None)] * n_vars
    for (grid, params), off in zip(blocks, offsets):
        a, b, c, F, h = params[:5]
        m = grid.size
        x, u = off + np.arange(m), off + m + np.arange(m)
        Fa, Fb, Fc = a @ F.T, b @ F.T, c @ F.T  # (m, rows)
        k = F.shape[0]
        r = np.arange(m * k)
        i = np.repeat(np.arange(m), k)
        rows_ub.append(
            sp.coo_matrix(
                (np.concatenate([Fa.ravel(), Fb.ravel()]), (np.concatenate([r, r]), np.concatenate([u[i], x[i]]))),
                shape=(m * k, n_vars),
            )
        )
        rhs_ub.append(np.tile(h, m) - Fc.ravel())
        d = np.diff(grid)
        j = np.arange(m - 1)
        rows_eq.append(
            sp.coo_matrix(
                (np.concatenate([np.ones(m - 1), -np.ones(m - 1), -2.0 * d]),
                 (np.concatenate([j, j, j]), np.concatenate([x[1:], x[:-1], u[:-1]]))),
                shape=(m - 1, n_vars),
            )
        )
        objective[x] = -1.0
        bounds[off] = bounds[off + m - 1] = (0.0, 0.0)  # rest at both ends of each piece
        for q in u:
            bounds[q] = (None, None)
    res = linprog(
        objective,
        A_ub=sp.vstack(rows_ub).tocsr(),
        b_ub=np.concatenate(rhs_ub),
        A_eq=sp.vstack(rows_eq).tocsr(),
        b_eq=np.zeros(sum(grid.size - 1 for grid, _ in blocks)),
        bounds=bounds,
        method="highs",
    )
    if res.status == 2:
        return None
    assert res.status == 0, res.message
    xs = [np.clip(res.x[off : off + grid.size], 0.0, None) for (grid, _), off in zip(blocks, offsets)]
    return np.concatenate([xs[0]] + [x[1:] for x in xs[1:]])


def duration(grid: np.ndarray, x: np.ndarray) -> float:
    """Traversal time of the profile x = sd^2 on the grid: sum of 2 delta / (sd_i + sd_i+1)."""
    sd = np.sqrt(x)
    return float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:])))
