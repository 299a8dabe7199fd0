r"""Normalized torque rows on a grid, and the interpolation rows that bound T inside each interval.

The rows are of :math:`v = (T - T^{mid}) / T^{half}` with the box
:math:`|v| \le 1` (4.12): :math:`v = a u + b x + c` with :math:`u = \ddot s`,
:math:`x = \dot s^2` (4.10).

Between two gridpoints toppra's interpolation scheme holds u constant and x
linear, but T(s) is not linear in s: checked only at an interval's ends, a
torque can overshoot its limit inside by O(delta^2) (1e-5 of the limit at 50
gridpoints on the paper's arc, 5e-3 at 10). Each interval therefore also gets
its midpoint m: with e = T_m - (T_0 + T_1)/2 the bulge of the quadratic
through the three values, that quadratic stays in the box if T_0 + e and
T_1 + e do too (its extremum exceeds max(T_0, T_1) by at most max(e, 0), and
falls below min(T_0, T_1) by at most max(-e, 0)). These rows are linear in
(u, x).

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

import numpy as np


@dataclass
class Rows:
    """v = a u + b x + c at N samples, each of shape (N, nq)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def __call__(self, u: np.ndarray, x: np.ndarray) -> np.ndarray:
        """v for u, x of shape (N,)."""
        return self.a * u[:, None] + self.b * x[:, None] + self.c


#: Gridpoints of the polynomial that interpolates a midpoint: quintic, error 0.02 delta^6 max|v^(6)| at most.
STENCIL = 6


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
    piece = np.searchsorted(cuts, interval, side="right") - 1
    lo, hi = cuts[piece], cuts[piece + 1]
    size = np.minimum(k, hi - lo + 1)  # nodes available in the piece, at most k
    first = np.clip(interval - (k // 2 - 1), lo, hi - size + 1)
    used = np.arange(k) < size[:, None]
    nodes = np.where(used, first[:, None] + np.arange(k), first[:, None])
    s = gridpoints[nodes]
    to_mid = 0.5 * (gridpoints[:-1] + gridpoints[1:])[:, None] - s  # (N, k): m - s_l
    others = used[:, :, None] & used[:, None, :] & ~np.eye(k, dtype=bool)  # for used j, the used l != j
    apart = np.where(others, s[:, :, None] - s[:, None, :], 1.0)  # s_j - s_l
    weights = np.where(others, to_mid[:, None, :] / apart, 1.0).prod(axis=2)
    return nodes, np.where(used, weights, 0.0), nodes == hi[:, None]


@dataclass
class GridRows:
    """Normalized torque rows (|v| <= 1) of a grid s_0 < ... < s_N.

    Attributes:
        gridpoints: s_0 ... s_N.
        start: At s_i as the start of interval i (a right-hand limit), and at s_N
            as a left-hand limit; N + 1 samples.
        end: At s_i+1 as the end of interval i (a left-hand limit); N samples.
        mid: At (s_i + s_i+1) / 2, interpolated (:func:`midpoint_weights`); N samples.
    """

    gridpoints: np.ndarray
    start: Rows
    end: Rows
    mid: Rows

    @classmethod
    def from_ends(cls, gridpoints: np.ndarray, start: Rows, end: Rows, cuts: np.ndarray) -> "GridRows":
        """The rows with their midpoints interpolated within each piece (``cuts`` as in :func:`midpoint_weights`)."""
        nodes, weights, at_end = midpoint_weights(gridpoints, cuts)
        values = np.hstack([start.a, start.b, start.c])[nodes]  # (N, STENCIL, 3 nq)
        last = np.nonzero(at_end)  # a piece's last node: its left-hand value, from the end rows
        values[last] = np.hstack([end.a, end.b, end.c])[nodes[last] - 1]
        mid = np.einsum("nk,nkj->nj", weights, values)
        return cls(gridpoints, start, end, Rows(*np.split(mid, 3, axis=1)))

    def interpolation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """toppra's interpolation rows in (u_i, x_i), four blocks per interval, shape (N + 1, 4 nq).

        Blocks: T_0 at s_i; T_1 at s_i+1 with x_i+1 = x_i + 2 delta u; and T_0 + e,
        T_1 + e with the midpoint's T_m (x_m = x_i + delta u), e = T_m - (T_0 + T_1)/2.
        The last row (no interval) repeats T_0 at s_N.
        """
        delta = np.diff(self.gridpoints)[:, None]
        s, e, m = self.start, self.end, self.mid
        first = (s.a[:-1], s.b[:-1], s.c[:-1])
        second = (e.a + 2.0 * delta * e.b, e.b, e.c)
        middle = (m.a + delta * m.b, m.b, m.c)
        bulge_0 = tuple(mi + 0.5 * (fi - si) for mi, fi, si in zip(middle, first, second))
        bulge_1 = tuple(mi + 0.5 * (si - fi) for mi, fi, si in zip(middle, first, second))
        last = (s.a[-1:], s.b[-1:], s.c[-1:])
        return tuple(
            np.vstack([np.hstack(blocks), np.hstack([end] * 4)])
            for blocks, end in zip(zip(first, second, bulge_0, bulge_1), last)
        )

    def rest_margin(self) -> np.ndarray:
        """:func:`rest_margin` at the start samples, then at the end samples, then at the midpoints."""
        a = np.vstack([self.start.a, self.end.a, self.mid.a])
        c = np.vstack([self.start.c, self.end.c, self.mid.c])
        return rest_margin(a, c)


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
    margin = np.minimum(1.0, np.where(fixed, 1.0 - np.abs(c), 1.0).min(axis=1, initial=1.0))
    i, j = np.triu_indices(a.shape[1], 1)  # all pairs at once
    den = np.abs(a[:, i]) + np.abs(a[:, j])
    num = np.abs(c[:, i] * a[:, j] - c[:, j] * a[:, i])
    pair = np.where(den > 0.0, 1.0 - num / np.where(den > 0.0, den, 1.0), 1.0)
    margin = np.minimum(margin, pair.min(axis=1, initial=1.0))
    if sign:
        reach = np.where(fixed, 1.0, 1.0 - sign * c * np.sign(a))
        margin = np.minimum(margin, reach.min(axis=1, initial=1.0))
    return margin
