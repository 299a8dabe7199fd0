"""A force band's torque rows admit exactly the (u, x) that some force of the band holds, on both of toppra's schemes.

SIGMA (M = I, no gravity in the plane, q = p) on Case 1's contact arc: T = P' u + P'' x - n f with n the circle's
outward normal (p - c) / r, c = (0, 1.5), r = 0.5 (the task file), and limits -1 <= T_k <= 3 (asymmetric, so that
a larger force can help: with symmetric ones the least force is always the best on this convex arc). (u, x) is
feasible at s for the band [0.5, 2] N iff the force intervals {f : -1 <= T_k <= 3} of both joints meet inside
[0.5, 2]: worked out here per sample, not
from the package's rows. The rows of ContactTorqueConstraint.compute_constraint_params must say the same at every
sample a margin of 1e-7 away from the boundary, with Collocation (one block at s_i) and Interpolation (toppra's
two blocks: s_i at (u, x), s_i+1 at (u, x + 2 delta u)); some of the samples need a force above the band's lower
end, so rows of the lower end alone would not do.
"""

from __future__ import annotations

import numpy as np
import pytest
from toppra.constraint import DiscretizationType

from toppra_contact import ContactTorqueConstraint, JointPath, constant_force
from toppra_contact.constraints.forces import ContactLaw
from toppra_contact.planning.grid import make_gridpoints

CENTER, RADIUS, BAND, LOW, HIGH = np.array([0.0, 1.5]), 0.5, (0.5, 2.0), -1.0, 3.0


def _force_range(path: JointPath, s: float, u: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the forces f with LOW <= P' u + P'' x - n f <= HIGH on both joints: [lo, hi] (lo > hi: none)."""
    cartesian = path.cartesian
    p, d1, d2 = (cartesian.evaluate([s], k, "right")[0, :2] for k in (0, 1, 2))
    n = (p - CENTER) / RADIUS
    lo, hi = np.full(u.shape, -np.inf), np.full(u.shape, np.inf)
    for k in range(2):
        A = d1[k] * u + d2[k] * x  # T_k = A - n_k f, within [LOW, HIGH]
        a, b = (A - HIGH) / n[k], (A - LOW) / n[k]
        lo, hi = np.maximum(lo, np.minimum(a, b)), np.minimum(hi, np.maximum(a, b))
    return lo, hi


def _held(path, s, u, x, margin: float) -> np.ndarray:
    """Some f in the band holds (u, x) at s with T at least ``margin`` inside the limits (margin < 0: a looser test)."""
    lo, hi = _force_range(path, s, u, x)
    # the range above is for the limits themselves; a margin shrinks each joint's f-interval by margin / |n_k| at most
    shrink = abs(margin) / np.abs((path.cartesian.evaluate([s], 0, "right")[0, :2] - CENTER) / RADIUS).min()
    lo, hi = (lo + shrink, hi - shrink) if margin > 0 else (lo - shrink, hi + shrink)
    return np.maximum(lo, BAND[0]) <= np.minimum(hi, BAND[1])


@pytest.mark.parametrize("scheme", [DiscretizationType.Collocation, DiscretizationType.Interpolation])
def test_band_rows_hold_what_some_force_of_the_band_holds(case1_path: JointPath, scheme) -> None:
    grid = make_gridpoints(case1_path.cartesian.breakpoints, 41)
    law = ContactLaw(constant_force(BAND[0]), upper=constant_force(BAND[1]))
    constraint = ContactTorqueConstraint([[LOW, HIGH], [LOW, HIGH]], law, discretization_scheme=scheme)
    a, b, c, F, h, ubound, xbound = constraint.compute_constraint_params(case1_path, grid)
    assert ubound is None and xbound is None
    s1, s2 = case1_path.cartesian.breakpoints[1:3]
    stages = [i for i in range(grid.size - 1) if s1 < grid[i] and grid[i + 1] < s2][::2]  # inside the arc
    rng = np.random.default_rng(4)
    u, x = rng.uniform(-4.0, 4.0, 3000), rng.uniform(0.0, 4.0, 3000)
    above_lower_end = 0
    for i in stages:
        rows = F @ (np.outer(a[i], u) + np.outer(b[i], x) + c[i][:, None]) - h[:, None]  # (rows, samples)
        by_rows = rows.max(axis=0) <= 0.0
        sure, maybe = _held(case1_path, grid[i], u, x, 1e-7), _held(case1_path, grid[i], u, x, -1e-7)
        if scheme == DiscretizationType.Interpolation:  # the second block: s_i+1 at x + 2 delta u
            x_next = x + 2.0 * (grid[i + 1] - grid[i]) * u
            sure &= _held(case1_path, grid[i + 1], u, x_next, 1e-7)
            maybe &= _held(case1_path, grid[i + 1], u, x_next, -1e-7)
        clear = sure == maybe
        assert clear.mean() > 0.99
        np.testing.assert_array_equal(by_rows[clear], sure[clear], err_msg=f"stage {i}")
        lo, hi = _force_range(case1_path, grid[i], u, x)
        above_lower_end += int((sure & ~((lo <= BAND[0]) & (BAND[0] <= hi))).sum())
    assert len(stages) >= 5 and above_lower_end > 20
