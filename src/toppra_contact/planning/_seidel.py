r"""The compiled kernels of :mod:`.passes`: Seidel's LPs and TOPP-RA's passes, line for line as toppra's.

toppra's seidel solver (``toppra/solverwrapper/cy_seidel_solverwrapper.pyx``) and its passes
(``toppra/algorithm/reachabilitybased/reachability_algorithm.py``, ``time_optimal_algorithm.py``)
written again in numba's subset of Python, every floating-point operation in toppra's order so
that the results agree to the last bit. Imported by :func:`.passes.load_kernels` on first use: numba's
import costs about 0.3 s, which a process that never solves should not pay.

Each kernel is a plain function (``_lp2d_py``) compiled by a call (``lp2d = njit(cache=True)(_lp2d_py)``)
rather than by a decorator, under the name its callers use: mutmut skips decorated functions, and
with ``NUMBA_DISABLE_JIT=1`` numba's ``njit`` returns the function itself, so that ``make mutants-seidel``
mutates the kernels and runs them as Python (docs/development.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _toppra  # noqa: F401  (first: toppra without its matplotlib.pyplot)
from toppra.constants import MAX_TRIES, SMALL as START_TOLERANCE, TINY as FORWARD_MARGIN

LP_TINY = 1e-10
LP_SMALL = 1e-8
LP_INFINITY = 1e10
U_WEIGHT = 1e-9
OK, UNCONTROLLABLE, START_UNCONTROLLABLE, FORWARD_FAILED = 0, 1, 2, 3


def _lp1d_py(v0, nrows, a, b, low, high):
    """max v0 x s.t. a[k] x + b[k] <= 0 (k < nrows), low <= x <= high: (feasible, x, active row).

    toppra's ``cy_solve_lp1d``: rows with |a| <= 1e-10 are ignored; the active row is -1 (low)
    or -2 (high) when a bound binds; a direction below 1e-10 (or negative) minimises.
    """
    cur_min, active_min = low, -1
    cur_max, active_max = high, -2
    for i in range(nrows):
        if a[i] > LP_TINY:
            x = -b[i] / a[i]
            if x < cur_max:
                cur_max, active_max = x, i
        elif a[i] < -LP_TINY:
            x = -b[i] / a[i]
            if x > cur_min:
                cur_min, active_min = x, i
    if cur_min > cur_max:
        return False, np.nan, 0
    if abs(v0) < LP_TINY or v0 < 0:
        return True, cur_min, active_min
    return True, cur_max, active_max


lp1d = njit(cache=True)(_lp1d_py)


def _lp2d_py(v0, v1, a, b, c, low0, low1, high0, high1, warm, index_map, a_1d, b_1d):
    """max v0 u + v1 x s.t. a u + b x + c <= 0, low <= (u, x) <= high: (feasible, u, x, active0, active1).

    toppra's ``cy_solve_lp2d``, Seidel's incremental algorithm: start at the box corner the
    objective points to, take the rows in turn (the two of ``warm``, the previous optimum's
    active rows, first) and, at each row the current optimum violates by 1e-10 or more, solve
    the one-dimensional LP on that row's line against the rows before it and the box. Bounds are
    numbered -1, -2, -3, -4 (low u, high u, low x, high x). ``index_map``, ``a_1d``, ``b_1d``
    are work arrays of m, m + 4, m + 4 entries.
    """
    nrows = a.shape[0]
    cur0, cur1 = 0.0, 0.0
    if low0 > high0 or low1 > high1:
        return False, np.nan, np.nan, 0, 0
    if v0 > LP_TINY:
        cur0, act0 = high0, -2
    else:
        cur0, act0 = low0, -1
    if v1 > LP_TINY:
        cur1, act1 = high1, -4
    else:
        cur1, act1 = low1, -3
    w0, w1 = warm[0], warm[1]
    if w0 >= 0 and w0 < nrows and w1 >= 0 and w1 < nrows and w0 != w1:
        index_map[0], index_map[1] = w1, w0
        row = 2
        for i in range(nrows):
            if i != w0 and i != w1:
                index_map[row] = i
                row += 1
    else:
        for i in range(nrows):
            index_map[i] = i
    for k in range(nrows):
        i = index_map[k]
        if a[i] * cur0 + b[i] * cur1 + c[i] < LP_TINY:
            continue
        act0 = i
        norm = a[i] ** 2 + b[i] ** 2
        zero0 = -a[i] * c[i] / norm  # the origin projected onto the row's line
        zero1 = -b[i] * c[i] / norm
        tan0, tan1 = -b[i], a[i]  # along the line
        v_1d = tan0 * v0 + tan1 * v1
        rows_1d = 4 + k
        for j in range(rows_1d):
            if j == k:
                aj, bj, cj = -1.0, 0.0, low0
            elif j == k + 1:
                aj, bj, cj = 1.0, 0.0, -high0
            elif j == k + 2:
                aj, bj, cj = 0.0, -1.0, low1
            elif j == k + 3:
                aj, bj, cj = 0.0, 1.0, -high1
            else:
                r = index_map[j]
                aj, bj, cj = a[r], b[r], c[r]
            denom = tan0 * aj + tan1 * bj
            if denom > LP_TINY:
                limit = -(cj + zero1 * bj + zero0 * aj) / denom
                a_1d[j], b_1d[j] = 1.0, -limit
            elif denom < -LP_TINY:
                limit = -(cj + zero1 * bj + zero0 * aj) / denom
                a_1d[j], b_1d[j] = -1.0, limit
            else:  # parallel to the row: infeasible if it lies beyond it
                if cj + zero1 * bj + zero0 * aj > LP_SMALL:
                    return False, np.nan, np.nan, 0, 0
                a_1d[j], b_1d[j] = 0.0, -1.0
        feasible, t, active = lp1d(v_1d, rows_1d, a_1d, b_1d, -LP_INFINITY, LP_INFINITY)
        if not feasible:
            return False, np.nan, np.nan, 0, 0
        cur0 = zero0 + t * tan0
        cur1 = zero1 + t * tan1
        # toppra compares the (signed) active row with an unsigned k: a bound of the 1-D problem fails
        if 0 <= active < k:
            act1 = index_map[active]
        elif active == k:
            act1 = -1
        elif active == k + 1:
            act1 = -2
        elif active == k + 2:
            act1 = -3
        elif active == k + 3:
            act1 = -4
        else:
            return False, np.nan, np.nan, 0, 0
    return True, cur0, cur1, act0, act1


lp2d = njit(cache=True)(_lp2d_py)


def _set_next_py(a, b, c, i, delta, x_next_min, x_next_max):
    """Stage i's first two rows: x_next_min <= x + 2 delta u <= x_next_max (seidelWrapper's rows 0 and 1)."""
    a[i, 0] = -2 * delta
    b[i, 0] = -1.0
    c[i, 0] = x_next_min
    a[i, 1] = 2 * delta
    b[i, 1] = 1.0
    c[i, 1] = -x_next_max


_set_next = njit(cache=True)(_set_next_py)


def _backward_py(a, b, c, low, high, deltas, x_end_low, x_end_high):
    """toppra's ``compute_controllable_sets``: K (N+1, 2), NaN from the first empty set on, and whether all are found."""
    n = deltas.size
    m = a.shape[1]
    K = np.zeros((n + 1, 2))
    K[n, 0], K[n, 1] = x_end_low, x_end_high
    up = np.zeros(2, dtype=np.int64)  # warm starts: toppra's active_c_up (minimising x) and active_c_down
    down = np.zeros(2, dtype=np.int64)
    index_map = np.zeros(m, dtype=np.int64)
    a_1d, b_1d = np.zeros(m + 4), np.zeros(m + 4)
    for i in range(n - 1, -1, -1):
        _set_next(a, b, c, i, deltas[i], K[i + 1, 0], K[i + 1, 1])
        # x_upper: g = (1e-9, -1), v = -g; toppra's "lower" solver (g[1] < 0)
        ok, _, x_upper, act0, act1 = lp2d(
            -U_WEIGHT, 1.0, a[i], b[i], c[i], low[i, 0], low[i, 1], high[i, 0], high[i, 1], down, index_map, a_1d, b_1d
        )
        if ok:
            down[0], down[1] = act0, act1
        # x_lower: g = (-1e-9, 1); the "upper" solver
        ok, _, x_lower, act0, act1 = lp2d(
            U_WEIGHT, -1.0, a[i], b[i], c[i], low[i, 0], low[i, 1], high[i, 0], high[i, 1], up, index_map, a_1d, b_1d
        )
        if ok:
            up[0], up[1] = act0, act1
        K[i, 0], K[i, 1] = x_lower, x_upper
        if K[i, 0] < 0:
            K[i, 0] = 0.0
        if np.isnan(K[i, 0]) or np.isnan(K[i, 1]):
            return K, False
    return K, True


backward = njit(cache=True)(_backward_py)


def _forward_py(a, b, c, low, high, deltas, K, x_start):
    """toppra's forward pass (``TOPPRA._forward_step`` in ``compute_parameterization``): x (N+1,), u (N,), ok."""
    n = deltas.size
    m = a.shape[1]
    xs = np.zeros(n + 1)
    us = np.zeros(n)
    xs[0] = x_start
    bx_c = np.zeros(m)
    tries = 0
    i = 0
    while i < n:
        x = xs[i]
        _set_next(a, b, c, i, deltas[i], K[i + 1, 0], K[i + 1, 1])
        # x fixed: toppra's solve_lp1d branch, max 2 delta u over a u + (b x + c) <= 0, u in its bounds
        for k in range(m):
            bx_c[k] = b[i, k] * x + c[i, k]
        ok, u, _ = lp1d(2 * deltas[i], m, a[i], bx_c, low[i, 0], high[i, 0])
        if not ok:
            if tries < MAX_TRIES:
                lowered, shrunk = x - FORWARD_MARGIN, 0.999 * x
                xs[i] = shrunk if shrunk > lowered else lowered  # Python's max(lowered, shrunk)
                tries += 1
            else:
                for j in range(i + 1, n + 1):
                    xs[j] = np.nan
                return xs, us, False
        else:
            tries = 0
            us[i] = u
            x_next = xs[i] + 2 * deltas[i] * us[i]
            lowered, shrunk = x_next - FORWARD_MARGIN, 0.9999 * x_next
            x_next = shrunk if shrunk > lowered else lowered
            clamped = x_next if x_next > K[i + 1, 0] else K[i + 1, 0]  # max(K[i+1, 0], x_next)
            xs[i + 1] = clamped if clamped < K[i + 1, 1] else K[i + 1, 1]  # min(K[i+1, 1], .)
            i += 1
    return xs, us, True


forward = njit(cache=True)(_forward_py)


def _parameterize_py(a, b, c, low, high, deltas, x_start, x_end):
    """toppra's ``compute_parameterization(sd_start, sd_end)`` on the stage rows: K, x, u and an outcome code."""
    n = deltas.size
    K, controllable = backward(a, b, c, low, high, deltas, x_end, x_end)
    nan_x = np.full(n + 1, np.nan)
    nan_u = np.full(n, np.nan)
    if not controllable:
        return K, nan_x, nan_u, UNCONTROLLABLE
    if x_start + START_TOLERANCE < K[0, 0] or K[0, 1] + START_TOLERANCE < x_start:
        return K, nan_x, nan_u, START_UNCONTROLLABLE
    xs, us, ok = forward(a, b, c, low, high, deltas, K, x_start)
    return K, xs, us, OK if ok else FORWARD_FAILED


parameterize = njit(cache=True)(_parameterize_py)
