r"""Normalized torque rows on a grid, and the interpolation rows that bound T inside each interval.

The rows are of :math:`v = (T - T^{mid}) / T^{half}` with the box
:math:`|v| \le 1` (4.12): :math:`v = a u + b x + c` with :math:`u = \ddot s`,
:math:`x = \dot s^2` (4.10).

Between two gridpoints toppra's interpolation scheme holds u constant and x
linear, but T(s) is not linear in s: checked only at an interval's ends, a
torque can overshoot its limit inside by O(delta^2) (1e-5 of the limit at 50
gridpoints on the paper's arc, 5e-3 at 10). Each interval therefore also gets
its midpoint m, and the quadratic q through T_0, T_m, T_1 is kept in the box:
in Bernstein form :math:`q(t) = T_0 (1-t)^2 + 2 P t (1-t) + T_1 t^2` with the
control point :math:`P = 2 T_m - (T_0 + T_1)/2`, q lies in the convex hull of
T_0, P, T_1 (Bernstein weights are non-negative and sum to 1), so T_0, T_1
and P in the box keep all of q there. P is linear in (u, x): one block of rows
more than toppra's two.

The midpoint's coefficients are not evaluated (that would cost one more
inverse kinematics sample and three RNEA passes per interval): they are
interpolated, by the quintic through six gridpoints of the same path piece
(:func:`midpoint_weights`), from the rows the gridpoints have anyway. a(s),
b(s), c(s) are smooth on each piece, so the estimate is off by
:math:`0.02 \delta^6 \max |v^{(6)}|` at most, far below the quadratic model's
own cubic remainder, O(delta^3).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import sparse


@dataclass
class Rows:
    """v = a u + b x + c at N samples, each of shape (N, nq)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


#: Gridpoints of the polynomial that interpolates a midpoint: quintic, error 0.02 delta^6 max|v^(6)| at most.
STENCIL = 6
_ALTERNATING = (-1.0) ** np.arange(STENCIL)
#: (j, l) with l < j, and the diagonal of a (STENCIL, STENCIL) array.
_BEFORE = np.tril(np.ones((STENCIL, STENCIL), dtype=bool), -1)
_DIAGONAL = (np.arange(STENCIL), np.arange(STENCIL))
#: Below this many intervals the midpoints are one batched dense product of the gathered
#: stencil rows; above, a sparse product (scipy.sparse's set-up, some 60 us, then costs
#: less than the gathered copy).
DENSE_STENCIL_BELOW = 300


def midpoint_weights(gridpoints: np.ndarray, cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lagrange weights of the polynomial that estimates each interval's midpoint value.

    For interval i the nodes are the STENCIL gridpoints centred on it, i - 2, ...,
    i + 3, shifted to stay within its path piece (``cuts``: indices of the
    gridpoints where pieces meet, the grid's ends included); a piece of fewer
    gridpoints gets the polynomial through all of them.

    Returns:
        nodes: Shape (N, STENCIL), gridpoint indices (unused ones repeat a used node, weight 0).
        weights: Shape (N, STENCIL), the weights at the midpoints.
        at_end: Shape (N, STENCIL), whether a node is the end of its piece (take its left-hand value).
    """
    k = STENCIL
    n = gridpoints.size - 1
    interval = np.arange(n)
    piece = cuts.searchsorted(interval, side="right") - 1
    lo, hi = cuts[piece], cuts[piece + 1]
    size = np.minimum(k, hi - lo + 1)  # nodes available in the piece, at most k
    first = np.minimum(np.maximum(interval - (k // 2 - 1), lo), hi - size + 1)
    used = np.arange(k) < size[:, None]
    nodes = np.where(used, first[:, None] + np.arange(k), first[:, None])
    s = np.ascontiguousarray(gridpoints[nodes].T)  # (k, N), rows contiguous for the products below
    to_mid = 0.5 * (gridpoints[:-1] + gridpoints[1:]) - s  # m - s_l
    # w_j = prod_{l != j} (m - s_l) / (s_j - s_l): the numerator is prod_l (m - s_l) / (m - s_j),
    # the denominator from the differences d_jl = s_j - s_l, over all intervals at once: node j's
    # product is prod_{l < j} d_lj (= prod (-(s_j - s_l)), hence the sign (-1)^j) times
    # prod_{l > j} d_jl, each factor in the order of l, the unused places of each row 1
    d = s[:, None] - s[None, :]  # (k, k, N): d[j, l] = s_j - s_l
    factors = np.where(_BEFORE[:, :, None], d.transpose(1, 0, 2), 1.0)  # d_lj for l < j
    factors[_DIAGONAL] = np.where(_BEFORE.T[:, :, None], d, 1.0).prod(axis=1)  # prod_{l > j} d_jl
    apart = factors.prod(axis=1)
    apart *= _ALTERNATING[:, None]
    short = np.flatnonzero(size < k)
    if not short.size:
        weights = (to_mid.prod(axis=0) / (to_mid * apart)).T
    else:  # pieces of fewer than k gridpoints: only their used nodes (their repeated ones divide by 0 here)
        with np.errstate(divide="ignore", invalid="ignore"):
            weights = (to_mid.prod(axis=0) / (to_mid * apart)).T
        u, ss, tm = used[short], s.T[short], to_mid.T[short]
        others = u[:, :, None] & u[:, None, :] & ~np.eye(k, dtype=bool)  # for used j, the used l != j
        apart = np.where(others, ss[:, :, None] - ss[:, None, :], 1.0)  # s_j - s_l
        weights[short] = np.where(others, tm[:, None, :] / apart, 1.0).prod(axis=2)
    return nodes, np.where(used, weights, 0.0), nodes == hi[:, None]


@dataclass
class GridRows:
    """Normalized torque rows (|v| <= 1) of a grid s_0 < ... < s_N.

    Each table holds a row [a | b | c] per sample, shape (samples, 3 nq).

    Attributes:
        gridpoints: s_0 ... s_N.
        starts: At s_i as the start of interval i (a right-hand limit), and at s_N
            as a left-hand limit; N + 1 rows.
        ends: At s_i+1 as the end of interval i (a left-hand limit); N rows.
        mids: At (s_i + s_i+1) / 2, interpolated (:func:`midpoint_weights`); N rows.
        inner: The intervals whose end is an interior breakpoint of the path: there
            ``ends`` differs from the next ``starts``.
    """

    gridpoints: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    mids: np.ndarray
    inner: np.ndarray

    @property
    def start(self) -> Rows:
        """``starts`` as a, b, c (views)."""
        return _split(self.starts)

    @property
    def end(self) -> Rows:
        """``ends`` as a, b, c (views)."""
        return _split(self.ends)

    @property
    def mid(self) -> Rows:
        """``mids`` as a, b, c (views)."""
        return _split(self.mids)

    @classmethod
    def from_samples(
        cls, gridpoints: np.ndarray, samples: Rows, inner: np.ndarray, kinks: np.ndarray = np.empty(0, int)
    ) -> "GridRows":
        """The rows from those at the N + 1 gridpoints, then the left-hand ones at the breakpoints ``inner``.

        ``samples``: at s_0 ... s_N as interval starts (s_N as a left-hand limit),
        then at the ends of the intervals ``inner``. The ends of the intervals are
        the next starts but at the breakpoints; the midpoints are interpolated
        within each smooth piece (:func:`midpoint_weights`): between the
        breakpoints and the gridpoints ``kinks`` (indices), where the rows are
        continuous but not smooth (a force table's knots).
        """
        n = gridpoints.size - 1
        table = np.hstack([samples.a, samples.b, samples.c])  # rows: the starts, then the left-hand ones
        cuts = np.concatenate([[0], inner + 1, [n]])  # sorted: inner + 1 is in 1 ... n - 1
        if kinks.size:
            cuts = np.union1d(cuts, kinks)
        nodes, weights, at_end = midpoint_weights(gridpoints, cuts)
        # a node that ends its piece at a breakpoint takes the left-hand value there (rows n + 1 ...);
        # at a kink the value is the same from both sides, and at s_N the start row is the left-hand one
        if inner.size:
            left_row = np.arange(n + 1)  # the row of each gridpoint's left-hand value
            left_row[inner + 1] = np.arange(n + 1, n + 1 + inner.size)
            columns = np.where(at_end, left_row[nodes], nodes)
        else:
            columns = nodes
        if n < DENSE_STENCIL_BELOW:
            mid = np.matmul(weights[:, None, :], table[columns])[:, 0]
        else:
            stencil = sparse.csr_matrix(
                (weights.ravel(), columns.ravel(), np.arange(0, weights.size + 1, weights.shape[1])),
                shape=(n, table.shape[0]),
            )
            mid = stencil @ table
        ends = table[1 : n + 1].copy()
        ends[inner] = table[n + 1 :]
        return cls(gridpoints, table[: n + 1], ends, mid, inner)

    def interpolation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """toppra's interpolation rows in (u_i, x_i), three blocks per interval, shape (N + 1, 3 nq).

        Blocks: T_0 at s_i; T_1 at s_i+1 with x_i+1 = x_i + 2 delta u; and the
        Bernstein control point P = 2 T_m - (T_0 + T_1)/2 of the quadratic through
        them and the midpoint's T_m (x_m = x_i + delta u). The last row (no
        interval) repeats T_0 at s_N.
        """
        twice = 2.0 * (self.gridpoints[1:] - self.gridpoints[:-1])[:, None]  # 2 delta
        n, nq = twice.shape[0], self.starts.shape[1] // 3
        # (quantity a b c, sample, block T_0 T_1 P, joint): each quantity's rows contiguous
        start, end, mid = (x.reshape(-1, 3, nq).transpose(1, 0, 2) for x in (self.starts, self.ends, self.mids))
        out = np.empty((3, n + 1, 3, nq))
        out[:, :n, 0] = start[:, :n]
        out[:, :n, 1] = end
        out[0, :n, 1] += twice * end[1]
        np.multiply(mid, 2.0, out=out[:, :n, 2])
        out[0, :n, 2] += twice * mid[1]  # 2 T_m with x_m = x_i + delta u
        out[:, :n, 2] -= 0.5 * (out[:, :n, 0] + out[:, :n, 1])  # P
        out[:, n] = start[:, n, None]
        return tuple(x.reshape(n + 1, 3 * nq) for x in out)

    def rest_margin(self) -> np.ndarray:
        """:func:`rest_margin` at the start samples, then at the end samples, then at the midpoints."""
        n, inner = self.start.a.shape[0], self.inner
        # one call for all; an interval's end is the next start but at breakpoints
        a = np.vstack([self.start.a, self.end.a[inner], self.mid.a])
        c = np.vstack([self.start.c, self.end.c[inner], self.mid.c])
        margin = rest_margin(a, c)
        end = margin[1:n].copy()
        end[inner] = margin[n : n + inner.size]
        return np.concatenate([margin[:n], end, margin[n + inner.size :]])


def _split(table: np.ndarray) -> Rows:
    nq = table.shape[1] // 3
    return Rows(table[:, :nq], table[:, nq : 2 * nq], table[:, 2 * nq :])


def rest_margin(a: np.ndarray, c: np.ndarray, sign: int = 0) -> np.ndarray:
    r"""How far inside the box the torques can be at rest: :math:`\max_u \min_i (1 - |a_i u + c_i|)`.

    For normalized rows (|v| <= 1) at x = 0, per sample (shape (N, nq) each);
    ``sign`` = -1 or +1 restricts u to u <= 0 or u >= 0 (the deceleration that
    ends at a rest point, the acceleration that leaves one). 1 is the centre
    of the box; 0 means a single u (or only u = 0) keeps the torques in it, so
    no speed (or no stop, no start) is possible; below 0 the limits cannot
    hold the tool at all. Each joint's set of admissible u at level t is an
    interval, and intervals on a line share a point iff every two of them do
    (Helly in 1-D), the half-line of the sign included: so the margin is the
    least over joints with a_i = 0 of 1 - |c_i|, over pairs of
    1 - |c_i a_j - c_j a_i| / (|a_i| + |a_j|) (where their intervals, centres
    -c/a and radii (1 - t)/|a|, just touch), and with a sign over joints of
    1 - sign c_i sgn(a_i) (where an interval's end reaches u = 0).
    """
    fixed = a == 0.0
    margin = np.where(fixed, 1.0 - np.abs(c), 1.0).min(axis=1, initial=1.0)
    i, j = _pairs(a.shape[1])  # all pairs at once
    size = np.abs(a)
    den = size[:, i] + size[:, j]
    num = np.abs(c[:, i] * a[:, j] - c[:, j] * a[:, i])
    pair = 1.0 - np.divide(num, den, out=np.zeros_like(num), where=den > 0.0)
    margin = np.minimum(margin, pair.min(axis=1, initial=1.0))
    if sign:
        reach = np.where(fixed, 1.0, 1.0 - sign * c * np.sign(a))
        margin = np.minimum(margin, reach.min(axis=1, initial=1.0))
    return margin


@lru_cache(maxsize=None)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j), i < j, of all pairs of n joints."""
    return np.triu_indices(n, 1)
