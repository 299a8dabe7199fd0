r"""Dense CAM strokes: a least-squares quintic spline in place of the interpolant, within a stated tolerance.

CAM exports a stroke at a fixed spacing, often 0.05 mm: a 10 m stroke has 200 000 points,
a hundred times what the planner's grid resolves. Interpolating every point costs time and
memory in their number and, worse, follows the export's rounding: points 10 µm apart rounded
to 1 nm bend the interpolant by 1e-9 / (1e-5)² = 10 1/m, a curvature the torques then
follow. A stroke of more than :data:`RESAMPLE_ABOVE` points is therefore fitted in the least-
squares sense instead (scipy's ``make_lsq_spline``, degree 5 like the interpolant, so C⁴):
knots evenly in the chord-length parameter :math:`\sigma`, at most :data:`KNOT_SPACING`
apart, doubled until every given point lies within :data:`RESAMPLE_TOLERANCE` of the fit
(its distance to the curve, to first order: :func:`distances`). The normals (a mesh's CAM normals, or the surface's) get the same knots.
The fit averages the rounding over the points of each knot interval instead of following it,
and costs time and memory linear in the number of points.

A stroke whose points scatter about every such fit by more than the tolerance, with as many
knots as its points allow (:data:`MIN_POINTS_PER_INTERVAL` to an interval), is an error: its
points do not lie on a smooth curve to the tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline

from ..exceptions import GeometryError

#: Strokes of more points than this are fitted in the least-squares sense (the shipped CAM curves have
#: 41 and 58 points, interpolated as they are).
RESAMPLE_ABOVE = 400
#: Largest distance (m) of a given point from the fitted curve: 1 µm, the last digit of a CAM export in
#: mm with three decimals, and far below a polishing or sanding tool's own compliance.
RESAMPLE_TOLERANCE = 1e-6
#: Knots at most this far apart (m of chord): a spline interval of 5 mm keeps a circle of 20 mm radius to
#: about 1e-10 m (the quintic's error is of order (h/r)^6 r / 46080) and averages the rounding over its points.
KNOT_SPACING = 5e-3
#: At least this many points to each knot interval: fewer and the least-squares fit follows the rounding.
MIN_POINTS_PER_INTERVAL = 4
#: The degree of the fit (as the interpolant's: C⁴, so that the torque rows have no kinks between points).
DEGREE = 5


@dataclass(frozen=True)
class Resampling:
    """How a dense stroke was fitted: its points, the fit's knot intervals, and how close it stays.

    Attributes:
        points: The points given.
        intervals: The least-squares spline's knot intervals.
        max_deviation: Largest distance (m) of a given point from the fitted curve (before it is put
            onto the surface, which moves it by less than the points' own distance from it).
        tolerance: The largest distance allowed, :data:`RESAMPLE_TOLERANCE`.
    """

    points: int
    intervals: int
    max_deviation: float
    tolerance: float = RESAMPLE_TOLERANCE

    def summary(self) -> dict[str, float | int]:
        return {"points": self.points, "intervals": self.intervals, "max_deviation": self.max_deviation,
                "tolerance": self.tolerance}


def needs_resampling(points: np.ndarray) -> bool:
    """Whether a stroke has more points than :data:`RESAMPLE_ABOVE` and enough for the coarsest fit."""
    n = len(points)
    return n > RESAMPLE_ABOVE and n >= MIN_POINTS_PER_INTERVAL * _start_intervals(points)


def _start_intervals(points: np.ndarray) -> int:
    chord = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    return max(8, math.ceil(chord / KNOT_SPACING))


def least_squares_stroke(points: np.ndarray, normals: np.ndarray) -> tuple[BSpline, BSpline, np.ndarray, Resampling]:
    """The least-squares quintic fits q(σ) of ``points`` and d(σ) of ``normals`` (each (N, 3)).

    Returns q, d, the knots' σ (the interval ends, from 0 to the chord length) and the
    :class:`Resampling`. Both are fitted in one solve (the same knots and design matrix). A
    :class:`GeometryError` if no fit with :data:`MIN_POINTS_PER_INTERVAL` points to an
    interval keeps every point within the tolerance.
    """
    points = np.asarray(points, dtype=float)
    both = np.hstack([points, np.asarray(normals, dtype=float)])
    sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    intervals = _start_intervals(points)
    while True:
        breaks = np.linspace(0.0, sigma[-1], intervals + 1)
        knots = np.concatenate([np.zeros(DEGREE), breaks, np.full(DEGREE, sigma[-1])])
        fit = make_lsq_spline(sigma, both, knots, k=DEGREE)
        q = BSpline(knots, fit.c[:, :3], DEGREE)
        deviation = float(np.max(distances(q, sigma, points)))
        if deviation <= RESAMPLE_TOLERANCE:
            break
        if len(points) < MIN_POINTS_PER_INTERVAL * 2 * intervals:
            raise GeometryError(
                f"they scatter by up to {deviation:.3g} m about every smooth (C4) curve "
                f"through them with knots {sigma[-1] / intervals:.3g} m apart, more than the {RESAMPLE_TOLERANCE:g} m "
                "a dense stroke is fitted to: export the CAM points with more decimals, or smooth them"
            )
        intervals *= 2
    d = BSpline(knots, fit.c[:, 3:], DEGREE)
    return q, d, breaks, Resampling(len(points), intervals, deviation)


def distances(q: BSpline, sigma: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each point's distance from the curve q, to first order: the part of x - q(σ) across the tangent q'(σ).

    σ is the point's own parameter, where the least-squares residual x - q(σ) is small, so that
    the foot of x on the curve is within that residual of q(σ) and the part along the tangent
    is second order in it.
    """
    rel = points - q(sigma)
    tangent = q(sigma, 1)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return np.linalg.norm(rel - np.sum(rel * tangent, axis=1, keepdims=True) * tangent, axis=1)
