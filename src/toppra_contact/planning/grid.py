"""Gridpoints on a path: ``count`` of them, every breakpoint among them, spread evenly or by a density.

TOPP-RA's stages are these gridpoints (Section 4.2's discretisation); the second-order planner
(:mod:`.planner`) and the third-order one (:mod:`.third_order`) both place theirs here, the density
from :func:`~toppra_contact.planning.placement.gridpoint_density`.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import SolverError

#: Every piece of the path gets at least this many grid intervals.
MIN_INTERVALS_PER_PIECE = 2


def make_gridpoints(
    breakpoints: np.ndarray, count: int, density: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """``count`` gridpoints, every breakpoint among them, spread evenly by arc length or by a density.

    ``density`` is (s, rho): rho[k] > 0 on [s[k], s[k+1]], over the whole path
    (:func:`~toppra_contact.planning.placement.gridpoint_density`); the gridpoints are then
    evenly spaced in its integral F(s). Each piece gets a number of intervals
    proportional to its length (or its share of F), and at least two: a piece
    between two rest points with a single interval would have to be crossed at
    zero speed (x = 0 at both ends of its only interval). The largest-remainder
    rule makes the total exact.
    """
    pieces = len(breakpoints) - 1
    least = MIN_INTERVALS_PER_PIECE * pieces + 1
    if count < least:
        raise SolverError(
            f"gridpoints = {count} is too few for a path of {pieces} pieces: use at least {least} "
            f"({MIN_INTERVALS_PER_PIECE} intervals per piece)"
        )
    if density is None:
        weights = np.diff(breakpoints)
    else:
        s_density, rho = density
        F = np.concatenate([[0.0], np.cumsum(rho * np.diff(s_density))])
        F_breaks = np.interp(breakpoints, s_density, F)
        weights = np.diff(F_breaks)
    share = (count - least) * weights / weights.sum()
    intervals = MIN_INTERVALS_PER_PIECE + np.floor(share).astype(int)
    remainder = count - 1 - intervals.sum()
    intervals[np.argsort(-(share - np.floor(share)))[:remainder]] += 1
    grid = []
    for k, (a, b, m) in enumerate(zip(breakpoints[:-1], breakpoints[1:], intervals)):
        if density is None:
            grid.append(np.linspace(a, b, m + 1)[:-1])
        else:
            piece = np.interp(np.linspace(F_breaks[k], F_breaks[k + 1], m + 1)[:-1], F, s_density)
            piece[0] = a  # exactly the breakpoint
            grid.append(piece)
    return np.concatenate(grid + [breakpoints[-1:]])
