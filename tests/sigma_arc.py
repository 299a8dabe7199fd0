"""An independent solution of a rest-to-rest motion along a circle on the SIGMA robot.

M = I and F = 0 (5.1), so along a circle of radius r travelled counter-clockwise at
angle theta, with n = (cos, sin) the outward normal and t = (-sin, cos) the tangent,
(2.1) with friction reads T = t (sdd + mu f) - n (sd^2 / r + f). The box |T_i| <= 1
bounds sdd given (s, sd). The time-optimal rest-to-rest motion accelerates at the
upper bound and brakes at the lower one with one switch (when, as here, the
maximum-velocity curve is not reached): integrate both with scipy and meet.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def rest_to_rest_arc_time(
    s1: float,
    s2: float,
    theta1: float,
    radius: float = 0.5,
    force: Callable[[float], float] = lambda s: 1.0,
    mu: float = 0.0,
) -> float:
    """Minimum time from rest at s1 to rest at s2 on the arc, |T_x|, |T_y| <= 1."""

    def bounds(s: float, v: float) -> tuple[float, float]:
        theta = theta1 + (s - s1) / radius
        n = np.array([np.cos(theta), np.sin(theta)])
        t = np.array([-n[1], n[0]])
        f = force(s)
        lo, hi = -np.inf, np.inf
        for t_i, n_i in zip(t, n):
            if abs(t_i) < 1e-15:
                continue
            # -1 <= t_i (u + mu f) - n_i (v^2 / r + f) <= 1
            ends = ((-1.0 + n_i * (v * v / radius + f)) / t_i, (1.0 + n_i * (v * v / radius + f)) / t_i)
            lo, hi = max(lo, min(ends) - mu * f), min(hi, max(ends) - mu * f)
        return lo, hi

    def reach(target: float):
        return lambda t, y: y[0] - target

    opts = dict(max_step=1e-3, rtol=1e-10, atol=1e-12, dense_output=True)
    fwd_stop, bwd_stop = reach(s2), reach(s1)
    fwd_stop.terminal = bwd_stop.terminal = True
    fwd = solve_ivp(lambda t, y: [y[1], bounds(y[0], y[1])[1]], [0, 20], [s1, 0.0], events=fwd_stop, **opts)
    bwd = solve_ivp(lambda t, y: [-y[1], -bounds(y[0], y[1])[0]], [0, 20], [s2, 0.0], events=bwd_stop, **opts)
    t_f = lambda s: brentq(lambda t: fwd.sol(t)[0] - s, 0, fwd.t[-1])  # noqa: E731
    t_b = lambda s: brentq(lambda t: bwd.sol(t)[0] - s, 0, bwd.t[-1])  # noqa: E731
    s_switch = brentq(lambda s: fwd.sol(t_f(s))[1] - bwd.sol(t_b(s))[1], s1 + 1e-6, s2 - 1e-6)
    return t_f(s_switch) + t_b(s_switch)
