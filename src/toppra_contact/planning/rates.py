r"""Joint jerk and torque rate of a plan at its samples, from the path and s(t) (the third-order quantities).

With :math:`q = Q(s)` and (4.10) :math:`T = a(s) \ddot s + b(s) \dot s^2 + c(s)`,

.. math::

    \dddot q = Q''' \dot s^3 + 3 Q'' \dot s \ddot s + Q' \dddot s, \qquad
    \dot T = (a' \ddot s + b' \dot s^2 + c') \dot s + a \dddot s + 2 b \dot s \ddot s,

primes :math:`d/ds`, c holding gravity and the contact force :math:`-J^T(n - \mu t) f_n`
(its ramp's rate counts). Q''', a', b' and c' are the derivatives along the path of
quantities Pinocchio gives exactly at any s (the inverse kinematics' B̄, and RNEA's a, b,
c): here by the fourth-order finite-difference stencil on four more samples around each
one, inside its own grid interval (forward or backward at an interval's ends, where the
path may have a breakpoint). This is independent of the third-order planner's own rows,
which differentiate each interval's quartic through five nodes in another parameter
(:mod:`~toppra_contact.constraints.third_order`): the dense checks compare the two.
"""

from __future__ import annotations

import numpy as np

from ..constraints.terms import contact_terms
from .plan_types import Plan

#: Finite-difference step as a fraction of the sample's grid interval (in s): the stencil's
#: truncation error is (h^4 / 30) |f^(5)|, its rounding about 1e-13 |f| / h.
STEP_FRACTION = 0.02
#: Weights of f'(0) h from f(-2h), f(-h), f(h), f(2h) (central), and from f(0) ... f(4h) (one-sided).
CENTRAL = (np.array([-2.0, -1.0, 1.0, 2.0]), np.array([1.0, -8.0, 8.0, -1.0]) / 12.0)
FORWARD = (np.array([0.0, 1.0, 2.0, 3.0, 4.0]), np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / 12.0)


def _stencil(plan: Plan, interval: np.ndarray, s: np.ndarray, fraction: np.ndarray):
    """Per sample: stencil offsets (M, P), weights (M, P) for d/ds, and the side of each point."""
    grid = plan.gridpoints
    h = STEP_FRACTION * (grid[interval + 1] - grid[interval])
    near_start = (s - grid[interval]) < 2.5 * h
    near_end = (grid[interval + 1] - s) < 2.5 * h
    width = FORWARD[0].size
    offsets = np.zeros((s.size, width))
    weights = np.zeros((s.size, width))
    central = ~near_start & ~near_end
    offsets[central, :4] = CENTRAL[0] * h[central, None]
    weights[central, :4] = CENTRAL[1] / h[central, None]
    offsets[central, 4] = 0.0  # unused point, weight 0
    fwd = near_start
    offsets[fwd] = FORWARD[0] * h[fwd, None]
    weights[fwd] = FORWARD[1] / h[fwd, None]
    bwd = near_end & ~near_start
    offsets[bwd] = -FORWARD[0] * h[bwd, None]
    weights[bwd] = -FORWARD[1] / h[bwd, None]
    # a point at the interval's start is a right-hand limit there, at its end a left-hand one
    left = np.broadcast_to((fraction > 0.0)[:, None], offsets.shape).copy()
    left[fwd] = False
    return offsets, weights, left


def third_order_states(plan: Plan, interval: np.ndarray, fraction: np.ndarray, states: dict) -> dict:
    """``qddd`` (joint jerk) and ``tau_rate`` (torque rate) at the samples of ``states`` (those of plan.states).

    ``states`` must carry ``sddd``; with a gravity-compensated plan also ``tau_cmd_rate``,
    the rate of the command T - g(q).
    """
    joint = plan.joint_path
    s, sd, sdd, sddd = states["s"], states["sd"], states["sdd"], states["sddd"]
    offsets, weights, left = _stencil(plan, interval, s, fraction)
    points = s[:, None] + offsets
    nq = joint.dof
    Bbar = np.empty(points.shape + (nq,))
    a = np.empty(points.shape + (nq,))
    b = np.empty(points.shape + (nq,))
    c = np.empty(points.shape + (nq,))
    g = np.empty(points.shape + (nq,))
    flat, side = points.reshape(-1), left.reshape(-1)
    laws = plan.laws
    for name, mask in (("left", side), ("right", ~side)):
        if not mask.any():
            continue
        js = joint.evaluate(flat[mask], name)
        terms = contact_terms(joint, laws, js, name)
        for out, value in ((Bbar, js.Bbar), (a, terms.a), (b, terms.b), (c, terms.g - terms.w * terms.f_lo[:, None]), (g, terms.g)):
            out.reshape(-1, nq)[mask] = value
    d = lambda x: np.einsum("mp,mpj->mj", weights, x)  # noqa: E731
    Q3, da, db, dc, dg = d(Bbar), d(a), d(b), d(c), d(g)
    B, Bb = _at(joint, s, fraction)
    a0, b0 = _ab(joint, laws, s, fraction)
    v, acc, jerk = sd[:, None], sdd[:, None], sddd[:, None]
    qddd = Q3 * v**3 + 3.0 * Bb * v * acc + B * jerk
    rate = (da * acc + db * v**2 + dc) * v + a0 * jerk + 2.0 * b0 * v * acc
    out = {"qddd": qddd, "tau_rate": rate}
    if getattr(plan, "gravity_compensated", False):
        out["tau_cmd_rate"] = rate - dg * v
    return out


def _at(joint, s: np.ndarray, fraction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """B and Bbar at the samples themselves, one-sided as the samples are."""
    left = fraction > 0.0
    B, Bbar = np.empty((s.size, joint.dof)), np.empty((s.size, joint.dof))
    for name, mask in (("left", left), ("right", ~left)):
        if mask.any():
            js = joint.evaluate(s[mask], name)
            B[mask], Bbar[mask] = js.B, js.Bbar
    return B, Bbar


def _ab(joint, laws, s: np.ndarray, fraction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a = M B and b = M Bbar + C B at the samples (4.10)."""
    left = fraction > 0.0
    a, b = np.empty((s.size, joint.dof)), np.empty((s.size, joint.dof))
    for name, mask in (("left", left), ("right", ~left)):
        if mask.any():
            terms = contact_terms(joint, laws, joint.evaluate(s[mask], name), name)
            a[mask], b[mask] = terms.a, terms.b
    return a, b
