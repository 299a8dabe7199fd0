r"""Continuation of Q(s) along the path: the nodes, the table of solved samples, the quintic guesses.

Q(s) is the solution branch reached from the start configuration: Newton's method
(:mod:`~toppra_contact.robot.ik`) is solved on nodes at most :data:`NODE_SPACING`
apart, each warm-started from the second-order prediction
:math:`Q + B\,\Delta s + \tfrac12 \bar B\,\Delta s^2` of the previous one, and
refined where that prediction fails. Any other s is warm-started from the quintic
that matches Q, B, B̄ at the solved samples on either side (error
:math:`O(h^6)`), its samples solved coarse to fine (:data:`LEVEL_STRIDES`), so
that between close samples Newton has nothing left to do.
"""

from __future__ import annotations

from math import comb
from typing import Callable

import numpy as np
import pinocchio as pin
from scipy.interpolate import PPoly

from ..exceptions import KinematicsError
from .ik import InverseKinematics

#: Continuation nodes are at most this far apart in s (m), and at least this close when refined.
NODE_SPACING = 0.05
MIN_NODE_SPACING = 1e-6
#: New samples are solved in levels, every 16th first, then every 4th, then the rest.
LEVEL_STRIDES = (16, 4, 1)
#: A continuation step whose Newton correction exceeds this (rad or m) is refined.
MAX_CORRECTION = 0.05

#: One solved sample, or a stack of them: q, B, Bbar and the contact point's linear Jacobian J.
Solved = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: The targets X, X', X'' of one s or of a stack: p, R (None without orientation), d1, d2.
Targets = tuple


class SampleTable:
    """Solved samples of one side, sorted by s, looked up in one pass: (q, B, Bbar, J), or (q, B) with ``tangents``."""

    def __init__(self, nv: int, tangents: bool = False) -> None:
        self.s = np.empty(0)
        if tangents:
            self.values = (np.empty((0, nv)), np.empty((0, nv)))
        else:
            self.values = (np.empty((0, nv)), np.empty((0, nv)), np.empty((0, nv)), np.empty((0, 3, nv)))

    def find(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of each s in the table, and whether it is there."""
        if not self.s.size:
            return np.zeros(s.shape, dtype=int), np.zeros(s.shape, dtype=bool)
        index = np.minimum(self.s.searchsorted(s), self.s.size - 1)
        return index, self.s[index] == s

    def add(self, s: np.ndarray, values: tuple[np.ndarray, ...]) -> None:
        """Insert samples at parameters s not in the table yet."""
        if not np.all(s[1:] >= s[:-1]):  # new samples come sorted (np.unique's): no permutation then
            order = np.argsort(s, kind="stable")
            s, values = s[order], tuple(x[order] for x in values)
        if not self.s.size:  # the first samples of a table (copies: both sides' tables get the same arrays)
            self.s, self.values = s.copy(), tuple(x.copy() for _, x in zip(self.values, values))
            return
        # a merge, not a sort of the whole table: np.insert copies the old rows in blocks, where
        # fancy indexing of the (N, 3, nv) Jacobians cost most of a fine simulation's schedule
        at = self.s.searchsorted(s, side="right")  # after equal s already there, as a stable sort puts them
        self.s = np.insert(self.s, at, s)
        self.values = tuple(np.insert(old, at, new, axis=0) for old, new in zip(self.values, values))

    def take(self, index: np.ndarray) -> tuple[np.ndarray, ...]:
        return tuple(x[index] for x in self.values)


def plan_nodes(breakpoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The planned continuation nodes, at most NODE_SPACING apart, and the side of each.

    Returns the nodes (breakpoints among them), then the interior breakpoints
    again, and whether each is a left-hand limit: the nodes are (the first, the
    start, a right-hand one), the repeated breakpoints are not (their right-hand
    limits, where the next piece starts).
    """
    planned = [np.linspace(a, b, max(1, int(np.ceil((b - a) / NODE_SPACING))) + 1)[:-1]
               for a, b in zip(breakpoints[:-1], breakpoints[1:])]
    planned = np.concatenate(planned + [breakpoints[-1:]])
    s = np.concatenate([planned, breakpoints[1:-1]])
    left = np.arange(s.size) < planned.size
    left[0] = False
    return s, left


def follow(
    ik: InverseKinematics, q_start: np.ndarray, planned: np.ndarray, targets: Targets, count: int,
    targets_left: Callable[[float], Targets],
) -> list[tuple[float, Solved, Solved]]:
    """Solve Q on nodes along the whole path by continuation from ``q_start``: (s, left, right limits).

    ``planned`` and ``targets`` are :func:`plan_nodes`'s s and their targets (one
    pass); the first ``count`` are the nodes, the rest the interior breakpoints'
    right-hand limits. Nodes are at most NODE_SPACING apart, closer where needed:
    a step whose Newton correction exceeds MAX_CORRECTION (the second-order
    prediction failed, as next to a singularity or a branch switch) or that fails
    is halved, down to MIN_NODE_SPACING, where the failure is reported at its s
    (``targets_left`` gives a refinement's targets). Only the Newton steps are
    sequential, one point at a time.
    """
    model = ik.model
    at = lambda k: tuple(None if x is None else x[k] for x in targets)  # noqa: E731 (one node's targets)
    right_of = {float(planned[j]): at(j) for j in range(count, planned.size)}
    s0 = float(planned[0])
    first = ik.point(s0, q_start, *at(0))
    nodes = [(s0, first, first)]  # s, (q, B, Bbar, J) as left and as right limits
    # a stack, the next node last: (s, its targets, or None for a refinement)
    pending = [(float(planned[k]), at(k)) for k in range(count - 1, 0, -1)]
    while pending:
        s, known = pending[-1]
        s_prev, _, (q_prev, B_prev, Bbar_prev, _) = nodes[-1]
        ds = s - s_prev
        guess = pin.integrate(model, q_prev, B_prev * ds + 0.5 * Bbar_prev * ds * ds)
        try:
            if known is None:
                known = targets_left(s)
            left = ik.point(s, guess, *known)
            failure = None
            correction = float(np.abs(pin.difference(model, guess, left[0])).max())
            if correction > MAX_CORRECTION:
                failure = KinematicsError(
                    f"at s = {s:.6g} m the joint path turns too fast to follow (a joint moves "
                    f"{correction:.3g} rad off its prediction within {ds:.3g} m): the robot "
                    "is at (or next to) a singular configuration; move the path away from it"
                )
        except KinematicsError as exc:
            failure = exc
        if failure is not None:
            if ds <= MIN_NODE_SPACING:
                raise failure
            pending.append((s_prev + 0.5 * ds, None))
            continue
        pending.pop()
        right = ik.point(s, left[0], *right_of[s]) if s in right_of else left
        nodes.append((s, left, right))
    return nodes


def levels(n: int) -> np.ndarray:
    """The level of each of n new samples, sorted by s: 0 for every LEVEL_STRIDES[0]-th, ... (coarse to fine)."""
    level = np.full(n, len(LEVEL_STRIDES) - 1)
    for k, stride in reversed(list(enumerate(LEVEL_STRIDES[:-1]))):
        level[::stride] = k
    return level


#: The quintic's Bernstein coefficients b_k to its power coefficients a_j (of t^j, t in [0, 1]):
#: :math:`a_j = \sum_{k \le j} \binom{5}{k} \binom{5-k}{j-k} (-1)^{j-k} b_k`.
BERNSTEIN_TO_POWER = np.array(
    [[comb(5, k) * comb(5 - k, j - k) * (-1) ** (j - k) if k <= j else 0 for k in range(6)] for j in range(6)], dtype=float
)


def quintic_guess(right: SampleTable, left: SampleTable) -> PPoly:
    """The piecewise quintic through the solved samples: Q, B, Bbar at both ends of each interval.

    ``right`` and ``left`` hold the same s (every sample is in both), with the
    one-sided values at breakpoints: an interval starts from right-hand limits
    and ends at left-hand ones. Its error is O(h^6) in their spacing h: about
    1e-6 rad between nodes 5 cm apart, below the IK tolerance between gridpoints
    1 mm apart, where Newton has nothing left to do.

    Built in Bernstein form (its control points are the Hermite data's, less q at the
    interval's start), then turned into the power form by :data:`BERNSTEIN_TO_POWER`:
    ``PPoly`` evaluates thousands of samples some twenty times faster than ``BPoly`` (the
    same quintic to rounding: 1.8e-15 rad on the UR5 wipe), and one product converts every
    interval at once, where ``PPoly.from_bernstein_basis`` loops over the degree in Python
    (0.45 ms for the 25 intervals of a coarse level).
    """
    q, B_0, Bbar_0, _ = (x[:-1] for x in right.values)  # interval starts: right-hand limits
    _, B_1, Bbar_1, _ = (x[1:] for x in left.values)  # interval ends: left-hand limits
    q_1 = right.values[0][1:]
    h = np.diff(right.s)[:, None]
    # Bernstein form: c1 - c0 = h B_0 / 5, c2 - 2 c1 + c0 = h^2 Bbar_0 / 20, likewise at the
    # other end. nq == nv (Robot), so Q lives in a vector space.
    d0, d1, dd0, dd1 = h * B_0 / 5.0, h * B_1 / 5.0, h**2 * Bbar_0 / 20.0, h**2 * Bbar_1 / 20.0
    # the control points less q (the first one), so that the power coefficients are formed from
    # small differences: q + a_1 t + ... rounds as little as the Bernstein form does
    step = q_1 - q
    bernstein = np.array([np.zeros_like(q), d0, 2.0 * d0 + dd0, step - 2.0 * d1 + dd1, step - d1, step])
    # t^j's coefficient in t = (s - s_i) / h, then (s - s_i)^j's, highest power first (PPoly's order)
    power = np.einsum("jk,k...->j...", BERNSTEIN_TO_POWER, bernstein) / h[None] ** np.arange(6)[:, None, None]
    power[0] = q
    return PPoly(power[::-1], right.s)
