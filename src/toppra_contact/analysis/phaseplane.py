r"""The phase plane (s, sd) of a plan: maximum-velocity curve and switching points (Section 4.3).

The maximum-velocity curve bounds the admissible region: above it, no path
acceleration keeps every constraint (4.14). It is the upper end of toppra's
feasible set of :math:`x = \dot s^2` at each point, computed with the plan's own
constraints in the collocation form (each point on its own, no coupling to its
neighbour) on one path piece at a time: the first point of a piece is then a
right-hand limit and its last a left-hand limit, so at the breakpoints s1 and s2
the curve has two values, one per side, and its jumps and cusps (the paper's
Fig. 8) are kept, not smoothed over. Where no constraint limits the speed (a
straight free segment of SIGMA) the curve is infinite: there is no inadmissible
region there (Fig. 5).

Switching points are where the optimal control switches between the largest
and the smallest admissible path acceleration (Bobrow): each interval's
:math:`\ddot s` is classified against the admissible range at its start.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from .. import _toppra  # noqa: F401  (first: toppra without its matplotlib.pyplot)
import toppra
from toppra.constants import MAXX
from toppra.constraint import DiscretizationType, LinearConstraint

from ..planning.trajectory import ContourPlan

#: Samples of the maximum-velocity curve over the whole path (shared by length among the pieces).
DEFAULT_SAMPLES = 2000
#: Fewest samples on one piece.
MIN_PIECE_SAMPLES = 50


@dataclass
class MaxVelocityPiece:
    """The maximum-velocity curve on one path piece [s_start, s_end].

    Attributes:
        s: Path parameters, both ends included (first a right-, last a left-hand limit).
        sd_max: Largest admissible sd at each; inf where the speed is unconstrained,
            nan where no speed is admissible.
        contact: Whether the piece is in contact with a surface.
    """

    s: np.ndarray
    sd_max: np.ndarray
    contact: bool


def _collocation(constraints) -> list:
    out = []
    for con in constraints:
        con = copy.copy(con)
        con.set_discretization_type(DiscretizationType.Collocation)
        out.append(con)
    return out


def max_velocity_curve(plan: ContourPlan, samples: int = DEFAULT_SAMPLES) -> list[MaxVelocityPiece]:
    """The maximum-velocity curve, piece by piece, with toppra's feasible sets."""
    constraints = _collocation(plan.subproblems[0].constraints)
    cartesian = plan.joint_path.cartesian
    breaks = cartesian.breakpoints
    lengths = np.diff(breaks)
    pieces = []
    for k, (a, b) in enumerate(zip(breaks[:-1], breaks[1:])):
        count = max(MIN_PIECE_SAMPLES, int(round(samples * lengths[k] / lengths.sum())))
        s = np.linspace(a, b, count)
        instance = toppra.algorithm.TOPPRA(
            constraints, plan.joint_path.restrict(a, b), gridpoints=s, solver_wrapper="seidel"
        )
        x_max = instance.compute_feasible_sets()[:, 1]
        # toppra caps x at MAXX: at the cap no constraint limits the speed
        sd_max = np.where(x_max >= MAXX * (1.0 - 1e-9), np.inf, np.sqrt(np.maximum(x_max, 0.0)))
        pieces.append(MaxVelocityPiece(s, sd_max, cartesian.surfaces[k] is not None))
    return pieces


def acceleration_bounds(plan: ContourPlan) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest admissible sdd at the start of each interval, at the planned speed.

    From the collocation rows F (a u + b x + c) <= g and the u-bounds of every
    linear constraint of the plan, each sub-problem at its own gridpoints.
    """
    lows, highs = [], []
    for sub in plan.subproblems:
        x = sub.sd**2
        n = sub.gridpoints.size - 1
        u_lo, u_hi = np.full(n, -np.inf), np.full(n, np.inf)
        for con in _collocation(sub.constraints):
            if not isinstance(con, LinearConstraint):
                continue
            a, b, c, F, g, ubound, _ = con.compute_constraint_params(sub.instance.path, sub.gridpoints)
            if ubound is not None:
                u_lo = np.maximum(u_lo, ubound[:-1, 0])
                u_hi = np.minimum(u_hi, ubound[:-1, 1])
            if a is None:
                continue
            F = np.broadcast_to(F, (n + 1,) + np.shape(F)[-2:])
            g = np.broadcast_to(g, (n + 1, np.shape(g)[-1]))
            Fa = np.einsum("nkj,nj->nk", F, a)[:-1]
            rhs = (g - np.einsum("nkj,nj->nk", F, b * x[:, None] + c))[:-1]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = rhs / Fa
            u_hi = np.minimum(u_hi, np.where(Fa > 0, ratio, np.inf).min(axis=1))
            u_lo = np.maximum(u_lo, np.where(Fa < 0, ratio, -np.inf).max(axis=1))
        lows.append(u_lo)
        highs.append(u_hi)
    return np.concatenate(lows), np.concatenate(highs)


def switching_points(plan: ContourPlan) -> np.ndarray:
    """Indices of the gridpoints where sdd switches between its largest and smallest admissible value.

    An interval accelerates at the limit if its sdd lies in the upper half of the
    admissible range [u_lo, u_hi] at its start and decelerates if in the lower
    half (toppra's interpolation scheme also holds the limits at the interval's
    end, so sdd need not equal the bound at its start). Intervals on the
    maximum-velocity curve, where the range shrinks to a point, carry no label.
    Rest points, where the plan splits, are not switching points.
    """
    u_lo, u_hi = acceleration_bounds(plan)
    u = plan.sdd
    width = u_hi - u_lo
    with np.errstate(invalid="ignore"):
        position = (u - u_lo) / width
    label = np.where(position > 0.5, 1, -1)
    label[~np.isfinite(position) | (width <= 1e-9 * (1.0 + np.abs(u_hi) + np.abs(u_lo)))] = 0
    # a sub-problem boundary (a rest point) is not a switch
    first = np.cumsum([0] + [sub.gridpoints.size - 1 for sub in plan.subproblems])
    switches = []
    for lo, hi in zip(first[:-1], first[1:]):
        seg = label[lo:hi]
        labelled = np.flatnonzero(seg)
        changes = labelled[1:][np.diff(seg[labelled]) != 0]
        switches.extend(lo + changes)
    return np.asarray(switches, dtype=int)
