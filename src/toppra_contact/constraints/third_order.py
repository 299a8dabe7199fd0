r"""Rows of the third-order planner: every limit at the nodes of each grid interval, in a parameter xi.

The third-order planner (:mod:`~toppra_contact.planning.third_order`) works on a
reparameterized path :math:`s = s(\xi)` (:mod:`~toppra_contact.planning.rest_map`), with
:math:`x = \dot\xi^2` and :math:`u = \ddot\xi` continuous and u linear in :math:`\xi` on each
grid interval (so x is quadratic and :math:`w = u' = \dddot\xi / \dot\xi` constant there). On
interval i, at the nodes :math:`\theta_k = k / 4` (:data:`NODES`), each limit is a row:

- second order, linear in (x, u): the torque (4.10) with :math:`a = M B`, :math:`b = M \bar B + C(Q, B) B`,
  :math:`c = g - w f` in s becomes :math:`T = \tilde a u + \tilde b x + c` with
  :math:`\tilde a = a s'`, :math:`\tilde b = a s'' + b s'^2`; joint accelerations alike (a = B, b = B̄);
  speed caps :math:`r^2 \dot s^2 = (r s')^2 x \le 1`;
- third order, :math:`y = \dot\xi\,(A x + B u + C w + E)`:

  - joint jerk :math:`\dddot q = \dot\xi (\tilde Q''' x + 3 \tilde Q'' u + \tilde Q' w)`, with
    :math:`\tilde Q' = B s'`, :math:`\tilde Q'' = \bar B s'^2 + B s''` and :math:`\tilde Q''' = d\tilde Q''/d\xi`;
  - torque rate :math:`\dot T = \dot\xi (\tilde b' x + (\tilde a' + 2 \tilde b) u + \tilde a w + c')`
    (primes: :math:`d/d\xi`), where c holds the contact force, so the rate of a force ramp counts;
    with ``gravity_compensated`` the rate of the command :math:`T - g(q)`.

Every node value is exact (inverse kinematics and RNEA at the node); the derivatives
:math:`d/d\xi` are those of the quartic through an interval's five node values, whose error is
fourth order in the step (the nodes of one interval never straddle a breakpoint, a force-table
knot or a ramp joint of s(xi): all are gridpoints). The planner keeps the quartic through each
row's five values within its bounds by its Bernstein coefficients (:func:`bernstein_from_values`),
as the second-order rows do (:mod:`.rows`, :mod:`.process`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import DynamicsError
from ..robot.kinematics import JointPath, JointSamples
from .contact_torque import ContactTorqueConstraint
from .limits import JointAccelerationConstraint
from .process import SpeedCapConstraint, bernstein_from_values

#: Node fractions of each grid interval (in xi): five, so that a row's quartic through them is exact
#: for the second-order rows' degree (u linear, x quadratic, coefficients smooth).
NODES = np.linspace(0.0, 1.0, 5)
#: c = C y: Bernstein coefficients of the quartic through the five node values.
BERNSTEIN = bernstein_from_values(NODES.size - 1)


def _derivative_matrix(nodes: np.ndarray) -> np.ndarray:
    """D with (D y)_k = p'(theta_k), p the polynomial through (theta_j, y_j)."""
    n = nodes.size
    V = np.vander(nodes, n, increasing=True)
    dV = np.zeros_like(V)
    dV[:, 1:] = V[:, :-1] * np.arange(1, n)
    return dV @ np.linalg.inv(V)


#: d/dtheta of the quartic through the node values, at the nodes.
DERIVATIVE = _derivative_matrix(NODES)


@dataclass
class NodeGrid:
    """The nodes of a grid in xi: xi_i + theta_k (xi_i+1 - xi_i) and s(xi) there, shape (N, K) each.

    Attributes:
        xi: Gridpoints in xi, shape (N + 1,).
        s, d1, d2, d3: s(xi), s', s'', s''' at the nodes.
    """

    xi: np.ndarray
    s: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    d3: np.ndarray

    @property
    def step(self) -> np.ndarray:
        """The intervals' lengths in xi, shape (N, 1)."""
        return np.diff(self.xi)[:, None]

    def d_dxi(self, values: np.ndarray) -> np.ndarray:
        """d/dxi at the nodes of node values (N, K, ...), by each interval's quartic."""
        return np.einsum("kj,nj...->nk...", DERIVATIVE, values) / self.step.reshape((-1, 1) + (1,) * (values.ndim - 2))


def node_samples(path: JointPath, nodes: NodeGrid) -> JointSamples:
    """Q, B, Bbar (and the contact Jacobian) at every node, shape (N * K, ...): the start of each
    interval as a right-hand limit, its end as a left-hand one (one-sided at breakpoints)."""
    n, k = nodes.s.shape
    s = nodes.s.reshape(-1)
    left = np.zeros((n, k), dtype=bool)
    left[:, -1] = True
    left = left.reshape(-1)
    out: dict[str, np.ndarray] = {}
    for side, mask in (("right", ~left), ("left", left)):
        js = path.evaluate(s[mask], side)
        for name in ("q", "B", "Bbar", "J"):
            value = getattr(js, name)
            if name not in out:
                out[name] = np.empty((s.size,) + value.shape[1:])
            out[name][mask] = value
    return JointSamples(s, out["q"], out["B"], out["Bbar"], out["J"])


def node_sides(nodes: NodeGrid) -> np.ndarray:
    """True where a node is a left-hand limit (each interval's end), shape (N * K,)."""
    left = np.zeros(nodes.s.shape, dtype=bool)
    left[:, -1] = True
    return left.reshape(-1)


@dataclass
class LinearRows:
    r"""Rows :math:`v = a u + b x + c` at the nodes, each of shape (N, K, m), with bounds lower <= v <= upper.

    Normalized: a box has bounds -1 and 1 (:func:`torque_rows`), a cap -inf and 1 (:func:`speed_rows`);
    the program reads a row's use of its limit as |v| or v (``PieceProgram.usage``).
    ``names``: (kind, joint index or None) of each of the m columns.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: list[tuple[str, int | None]]


@dataclass
class CubicRows:
    r"""Rows :math:`y = \dot\xi (A x + B u + C w + E)` at the nodes, each (N, K, m), normalized: :math:`|y| \le 1`."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    names: list[tuple[str, int | None]]


def torque_rows(
    constraint: ContactTorqueConstraint, path: JointPath, nodes: NodeGrid, samples: JointSamples, kind: str,
    gravity_compensated: bool = False,
) -> tuple[LinearRows, np.ndarray]:
    r"""The box rows of a torque (or joint acceleration) constraint at the nodes, in xi.

    Returns the rows and :math:`(\tilde a, \tilde b, \tilde c)` of the physical quantity
    (shape (3, N, K, nq)), for the rate rows. A force band (a force the planner chooses)
    has no rows here: the third-order planner asks for a requested force.
    """
    terms = constraint.terms(path, samples, node_sides(nodes))  # True: a left-hand limit
    if np.any(terms.f_hi > terms.f_lo):
        raise DynamicsError(
            "a normal force band (the planner choosing the force) cannot be planned with [limits] jerk or "
            "torque_rate: the force's own rate would be a variable; give the force as a number or a table"
        )
    shape = nodes.s.shape + (-1,)
    a, b = terms.a.reshape(shape), terms.b.reshape(shape)
    g = np.zeros_like(terms.g) if gravity_compensated and kind == "torque" else terms.g
    c = (g - terms.w * terms.f_lo[:, None]).reshape(shape)
    d1, d2 = nodes.d1[..., None], nodes.d2[..., None]
    a_xi, b_xi = a * d1, a * d2 + b * d1**2
    center, half = constraint.torque_center, constraint.torque_half
    rows = LinearRows(
        a_xi / half, b_xi / half, (c - center) / half,
        np.full(a.shape[-1], -1.0), np.ones(a.shape[-1]), [(kind, j) for j in range(a.shape[-1])],
    )
    return rows, np.stack([a_xi, b_xi, c])


def speed_rows(cap: SpeedCapConstraint, path: JointPath, nodes: NodeGrid, kind: str) -> LinearRows:
    r""":math:`(r s')^2 x \le 1` at the nodes for a speed cap (joint speeds, tool speed, touch-down)."""
    n, k = nodes.s.shape
    s = nodes.s.reshape(-1)
    left = node_sides(nodes)
    gains, on = None, np.empty(s.size, dtype=bool)
    for side, mask in (("right", ~left), ("left", left)):
        r = cap.gains(path, s[mask], side)
        if gains is None:
            gains = np.empty((s.size, r.shape[1]))
        gains[mask] = r
        on[mask] = cap.active(path.cartesian, s[mask], side)
    gains = gains.reshape(n, k, -1)
    # as the second-order rows: where the cap applies at any node of an interval, all its nodes hold it
    on = on.reshape(n, k).any(axis=1)[:, None, None]
    h = np.where(on, (gains * nodes.d1[..., None]) ** 2, 0.0)
    m = h.shape[-1]
    names = [(kind, j if m > 1 else None) for j in range(m)]
    return LinearRows(np.zeros_like(h), h, np.zeros_like(h), np.full(m, -np.inf), np.ones(m), names)


def jerk_rows(nodes: NodeGrid, samples: JointSamples, limit: np.ndarray) -> CubicRows:
    r"""Joint jerk :math:`\dddot q = \dot\xi(\tilde Q''' x + 3\tilde Q'' u + \tilde Q' w)`, divided by the limit."""
    shape = nodes.s.shape + (-1,)
    B, Bbar = samples.B.reshape(shape), samples.Bbar.reshape(shape)
    d1, d2 = nodes.d1[..., None], nodes.d2[..., None]
    Q1 = B * d1
    Q2 = Bbar * d1**2 + B * d2
    Q3 = nodes.d_dxi(Q2)
    limit = np.asarray(limit, dtype=float)
    return CubicRows(Q3 / limit, 3.0 * Q2 / limit, Q1 / limit, np.zeros_like(Q1), [("jerk", j) for j in range(limit.size)])


def torque_rate_rows(nodes: NodeGrid, physical: np.ndarray, limit: np.ndarray) -> CubicRows:
    r"""Torque rate :math:`\dot T = \dot\xi(\tilde b' x + (\tilde a' + 2\tilde b) u + \tilde a w + c')`, divided by the limit.

    ``physical``: :math:`(\tilde a, \tilde b, \tilde c)` of :func:`torque_rows` (the command's c
    where gravity is compensated).
    """
    a, b, c = physical
    da, db, dc = (nodes.d_dxi(x) for x in (a, b, c))
    limit = np.asarray(limit, dtype=float)
    return CubicRows(db / limit, (da + 2.0 * b) / limit, a / limit, dc / limit, [("torque_rate", j) for j in range(limit.size)])


def limit_rows(
    constraints: list, path: JointPath, nodes: NodeGrid, jerk: np.ndarray | None, torque_rate: np.ndarray | None,
    gravity_compensated: bool = False,
) -> tuple[list[LinearRows], list[CubicRows]]:
    """Every row at the nodes: the second-order constraints (torque first), then jerk and torque rate.

    ``constraints``: the planner's toppra constraints in physical units (a
    :class:`ContactTorqueConstraint` first, then joint accelerations and speed caps).
    """
    samples = node_samples(path, nodes)
    linear: list[LinearRows] = []
    physical = None
    for c in constraints:
        if isinstance(c, JointAccelerationConstraint):
            linear.append(torque_rows(c, path, nodes, samples, "acceleration")[0])
        elif isinstance(c, ContactTorqueConstraint):
            rows, physical = torque_rows(c, path, nodes, samples, "torque", gravity_compensated)
            linear.append(rows)
        elif isinstance(c, SpeedCapConstraint):
            linear.append(speed_rows(c, path, nodes, _speed_kind(c)))
        else:
            raise DynamicsError(f"the third-order planner has no rows for a {type(c).__name__}")
    cubic: list[CubicRows] = []
    if jerk is not None:
        cubic.append(jerk_rows(nodes, samples, jerk))
    if torque_rate is not None:
        if physical is None:
            raise DynamicsError("a torque-rate limit needs the torque constraint")
        cubic.append(torque_rate_rows(nodes, physical, torque_rate))
    return linear, cubic


def _speed_kind(cap: SpeedCapConstraint) -> str:
    name = type(cap).__name__
    return {"JointSpeedConstraint": "velocity", "ToolSpeedConstraint": "tool_speed", "TouchdownConstraint": "touchdown"}.get(
        name, name
    )
