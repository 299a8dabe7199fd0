r"""Where gridpoints pay: a density for the grid, from a first, coarse plan.

TOPP-RA's interpolation scheme holds :math:`u = \ddot s` constant on each grid
interval and asks the constraints at both of its ends, so along an arc where
the optimal :math:`u(s)` varies it loses about :math:`|u'| \Delta^2` of
:math:`x = \dot s^2` per interval: the error of tf is first order in the grid
step. A deficit made at s is carried along its arc: forwards on an arc of
largest acceleration (the forward pass, from its start to where it meets the
controllable set's bound), backwards on an arc that follows that bound (the
backward pass, from where it leaves the bound). Over the arc it costs the time
:math:`\delta t = \int \delta x / (2 x^{3/2})\, ds`. So interval i of a coarse
plan has the error weight

.. math::

    w_i = |u'_i| \, A_i, \qquad A_i = \sum_{j \in \mathrm{arc}(i)} \frac{\Delta_j}{2 \bar x_j^{3/2}}

(the sum downstream of i on forward arcs, upstream on bound arcs), and the
spacing that minimises :math:`\sum_i w_i \Delta_i^2` for a given count is
:math:`\Delta \propto w^{-1/2}`. The density blends three shares, each
normalised to one over the path: uniform (every piece keeps some points), time
(:math:`dt/ds = 1/\dot s`: slow parts, near rest points) and
:math:`\sqrt{w}`. :func:`~toppra_contact.planning.grid.make_gridpoints` then spaces
the gridpoints evenly in the integral of the density, breakpoints kept.

Measured on the shipped tasks at 2000 gridpoints, against 20000 even ones: the
relative error of tf is 1.6e-4 on SIGMA Case 2, where even spacing gives 6.1e-4,
and at most 3e-5 on Case 1 and the two arms.
"""

from __future__ import annotations

import numpy as np

from .trajectory import ContourPlan

#: Shares of the density: uniform in s, uniform in time, and the error weight sqrt(w).
UNIFORM_SHARE = 0.2
TIME_SHARE = 0.2
ERROR_SHARE = 0.6
#: An interval ending this close below the controllable set's upper bound follows it: toppra's
#: forward pass lowers each x by min(1e-8, 1e-4 x) below what its LP gives.
BOUND_TOLERANCE = (2e-4, 2e-8)  # relative, absolute


def gridpoint_density(plan: ContourPlan) -> tuple[np.ndarray, np.ndarray]:
    """A density on the plan's grid: (gridpoints, value on each interval), positive everywhere."""
    s, sd, u = plan.gridpoints, plan.sd, plan.sdd
    ds, dt = np.diff(s), np.diff(plan.t_grid)
    x = sd**2
    # upper bound of the controllable set at the end of each interval, sub-problem by sub-problem
    bound = np.concatenate([sub.controllable[1:, 1] for sub in plan.subproblems])
    # time sensitivity of each interval to its x, and which pass made it
    x_mid = np.maximum(0.5 * (x[:-1] + x[1:]), np.finfo(float).tiny)
    sensitivity = ds / (2.0 * x_mid**1.5)
    relative, absolute = BOUND_TOLERANCE
    on_bound = x[1:] >= bound * (1.0 - relative) - absolute
    # |u'| from the smaller one-sided change: a switch of u is a jump, not a slope
    change = np.abs(np.diff(u))
    if change.size:
        change = np.concatenate([change[:1], np.minimum(change[1:], change[:-1]), change[-1:]])
    else:
        change = np.zeros_like(u)
    slope = change / ds
    influence = np.empty_like(sensitivity)
    starts = np.flatnonzero(np.diff(on_bound.astype(int))) + 1
    for arc in np.split(np.arange(u.size), starts):
        carried = sensitivity[arc]
        influence[arc] = np.cumsum(carried) if on_bound[arc[0]] else np.cumsum(carried[::-1])[::-1]
    error = np.sqrt(slope * influence)
    length = s[-1] - s[0]
    density = UNIFORM_SHARE / length + TIME_SHARE * (dt / ds) / plan.tf
    total = float(np.sum(error * ds))
    if total > 0.0 and np.isfinite(total):
        density = density + ERROR_SHARE * error / total
    else:  # nothing varies (or a degenerate plan): uniform and time only
        density = density / (UNIFORM_SHARE + TIME_SHARE)
    return s.copy(), density
