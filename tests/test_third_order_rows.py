"""constraints/third_order.py: the third-order planner's rows at the nodes, against the module's formulas.

In xi, with s' = d1 and s'' = d2 at each node: torque rows a~ = a s', b~ = a s'' + b s'^2, c = g - w f,
normalized by the limits' centre and half-width; speed caps (r s')^2 x <= 1; jerk
xi_dot (Q~''' x + 3 Q~'' u + Q~' w) with Q~' = B s', Q~'' = Bbar s'^2 + B s''; torque rate
xi_dot (b~' x + (a~' + 2 b~) u + a~ w + c'). Each interval's last node is a left-hand limit. SIGMA
(M = I, J = [I; 0]) stood on its side (gravity -9.81 along y: g = (0, 9.81) N) gives a = B, b = Bbar,
w = n on Case 1's circle; d1 and d2 are set by hand (the rows take them as given).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import ContactTorqueConstraint, JointPath, load_task
from toppra_contact.constraints.forces import ForceBand, ForceTable
from toppra_contact.constraints.limits import JointAccelerationConstraint, JointSpeedConstraint
from toppra_contact.constraints.process import SpeedCapConstraint
from toppra_contact.constraints.third_order import (
    BERNSTEIN,
    NODES,
    CubicRows,
    LinearRows,
    NodeGrid,
    _speed_kind,
    jerk_rows,
    limit_rows,
    node_samples,
    node_sides,
    speed_rows,
    torque_rate_rows,
    torque_rows,
)
from toppra_contact.exceptions import DynamicsError
from toppra_contact.geometry.path import ContactCurve, multi_contour_path
from toppra_contact.robot.kinematics import JointSamples

from .conftest import SIGMA

G = 9.81


@pytest.fixture(scope="module")
def on_its_side() -> tuple[JointPath, object]:
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    robot.model.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))  # before any RNEA (the pool copies it)
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    path = JointPath(robot, multi_contour_path(task.start, curves, task.end, task.approach), robot.q_reference)
    return path, task.surface


def _nodes(path: JointPath) -> NodeGrid:
    """Two intervals: one on the approach line ending at the entry s1 (a kink), one on the arc; s' and s'' by hand."""
    _, s1, s2, _ = path.cartesian.breakpoints
    s = np.stack([s1 - 0.02 + 0.02 * NODES, s1 + 0.1 * (s2 - s1) * NODES])
    d1 = np.array([[1.0, 1.5, 2.0, 2.5, 3.0], [0.5, 0.5, 1.0, 1.0, 2.0]])
    d2 = np.array([[0.0, 1.0, -1.0, 2.0, 0.5], [3.0, 0.0, 0.25, -2.0, 1.0]])
    return NodeGrid(np.array([0.0, 2.0, 2.5]), s, d1, d2, np.zeros_like(s))


def test_the_nodes_steps_and_derivatives_are_each_intervals_quartics() -> None:
    """step: the intervals' lengths in xi, (N, 1); d_dxi: p'(xi) at the nodes of the quartic through the values."""
    xi = np.array([0.0, 2.0, 2.5])
    at = xi[:-1, None] + NODES * np.diff(xi)[:, None]
    nodes = NodeGrid(xi, at, at, at, at)
    assert nodes.step.shape == (2, 1) and nodes.step[:, 0].tolist() == [2.0, 0.5]
    p = lambda x: 1.0 - 2.0 * x + 0.5 * x**3 - 0.25 * x**4  # noqa: E731
    dp = lambda x: -2.0 + 1.5 * x**2 - x**3  # noqa: E731
    np.testing.assert_allclose(nodes.d_dxi(p(at)), dp(at), atol=1e-11)
    stacked = np.stack([p(at), 3.0 * at**2], axis=-1)  # (N, K, 2): per column
    np.testing.assert_allclose(nodes.d_dxi(stacked), np.stack([dp(at), 6.0 * at], axis=-1), atol=1e-11)
    np.testing.assert_allclose(NODES, [0.0, 0.25, 0.5, 0.75, 1.0])
    # the Bernstein coefficients of the quartic through the node values: of a constant, that constant
    np.testing.assert_allclose(BERNSTEIN @ np.full(5, 2.0), 2.0, atol=1e-12)


def test_each_intervals_last_node_is_a_left_hand_limit(on_its_side) -> None:
    path, _ = on_its_side
    nodes = _nodes(path)
    sides = node_sides(nodes)
    assert sides.tolist() == [False, False, False, False, True] * 2
    samples = node_samples(path, nodes)
    s = nodes.s.reshape(-1)
    np.testing.assert_array_equal(samples.s, s)
    right, left = path.evaluate(s, "right"), path.evaluate(s, "left")
    for name in ("q", "B", "Bbar", "J"):
        want = np.where(sides.reshape((-1,) + (1,) * (getattr(right, name).ndim - 1)), getattr(left, name), getattr(right, name))
        np.testing.assert_array_equal(getattr(samples, name), want)
    # the first interval ends at the entry, where B jumps (the line meets the circle at an angle)
    assert np.linalg.norm(samples.B[4] - right.B[4]) > 0.1


def _torque_case(path, surface, gravity_compensated: bool, kind: str = "torque"):
    nodes = _nodes(path)
    samples = node_samples(path, nodes)
    limit = np.array([[-1.0, 3.0], [-2.0, 2.0]])
    _, s1, s2, _ = path.cartesian.breakpoints
    table = ForceTable(np.array([0.0, 1.0]), np.array([1.0, 2.0]))
    constraint = ContactTorqueConstraint(limit, table)
    rows, physical = torque_rows(constraint, path, nodes, samples, kind, gravity_compensated)
    # by hand: a = B, b = Bbar, g = (0, G) (not where gravity is compensated), w = n on the arc with f
    sides = node_sides(nodes)
    s = nodes.s.reshape(-1)
    p = np.where(sides[:, None], path.cartesian.evaluate(s, 0, "left"), path.cartesian.evaluate(s, 0, "right"))
    contact = np.where(sides, path.cartesian.in_contact(s, "left"), path.cartesian.in_contact(s, "right"))
    n = ((p - surface.center) / surface.radius)[:, :2]
    f = np.where(contact, table((s - s1) / (s2 - s1)), 0.0)
    g = np.zeros(2) if gravity_compensated and kind == "torque" else np.array([0.0, G])
    c = (g - n * f[:, None]).reshape(2, 5, 2)
    a, b = samples.B.reshape(2, 5, 2), samples.Bbar.reshape(2, 5, 2)
    d1, d2 = nodes.d1[..., None], nodes.d2[..., None]
    return rows, physical, (a * d1, a * d2 + b * d1**2, c), np.array([1.0, 0.0]), np.array([2.0, 2.0])


@pytest.mark.parametrize("compensated", [False, True])
def test_torque_rows_in_xi_are_the_normalized_torques(on_its_side, compensated: bool) -> None:
    path, surface = on_its_side
    rows, physical, (a_xi, b_xi, c), centre, half = _torque_case(path, surface, compensated)
    assert isinstance(rows, LinearRows) and rows.a.shape == (2, 5, 2)
    np.testing.assert_allclose(rows.a, a_xi / half, atol=1e-9)
    np.testing.assert_allclose(rows.b, b_xi / half, atol=1e-7)
    np.testing.assert_allclose(rows.c, (c - centre) / half, atol=1e-9)
    assert rows.lower.tolist() == [-1.0, -1.0] and rows.upper.tolist() == [1.0, 1.0]
    assert rows.names == [("torque", 0), ("torque", 1)]
    assert physical.shape == (3, 2, 5, 2)
    np.testing.assert_allclose(physical[0], a_xi, atol=1e-9)
    np.testing.assert_allclose(physical[1], b_xi, atol=1e-7)
    np.testing.assert_allclose(physical[2], c, atol=1e-9)
    assert np.abs(c[1]).max() > 0.5  # the force on the arc is in c


def test_gravity_compensation_is_the_torques_only(on_its_side) -> None:
    """kind "acceleration" keeps its g even with gravity_compensated (it is the joint accelerations' box)."""
    path, surface = on_its_side
    rows, _, (_, _, c), centre, half = _torque_case(path, surface, True, kind="acceleration")
    np.testing.assert_allclose(rows.c, (c - centre) / half, atol=1e-9)
    assert rows.names == [("acceleration", 0), ("acceleration", 1)]


def test_a_force_band_has_no_third_order_rows(on_its_side) -> None:
    path, _ = on_its_side
    nodes = _nodes(path)
    band = ContactTorqueConstraint(np.array([1.0, 1.0]), ForceBand(ForceTable.constant(0.5), ForceTable.constant(1.0)))
    with pytest.raises(DynamicsError, match=r"^a normal force band \(the planner choosing the force\) cannot be planned with "
                       r"\[limits\] jerk or torque_rate: the force's own rate would be a variable; give the force"):
        torque_rows(band, path, nodes, node_samples(path, nodes), "torque")
    same = ContactTorqueConstraint(np.array([1.0, 1.0]), ForceBand(ForceTable.constant(0.5), ForceTable.constant(0.5)))
    rows, _ = torque_rows(same, path, nodes, node_samples(path, nodes), "torque")  # min = max: a requested force
    assert rows.c.shape == (2, 5, 2)


class Cap(SpeedCapConstraint):
    """Two gains, r = (s, 2) from the right and (s, 3) from the left; active only for s < LIMIT."""

    limit = 0.0

    def gains(self, path, s, side):
        return np.stack([np.asarray(s, dtype=float), np.full(np.size(s), 2.0 if side == "right" else 3.0)], axis=1)

    def active(self, cartesian, s, side):
        return np.asarray(s) < self.limit


class OneCap(Cap):
    def gains(self, path, s, side):
        return super().gains(path, s, side)[:, 1:]


def test_speed_rows_are_the_squared_gains_in_xi_on_every_node_of_an_interval_where_the_cap_applies(on_its_side) -> None:
    path, _ = on_its_side
    nodes = _nodes(path)
    cap = Cap()
    cap.limit = nodes.s[0, 2] + 1e-12  # applies at the first interval's first three nodes only
    rows = speed_rows(cap, path, nodes, "mine")
    sides = node_sides(nodes).reshape(2, 5)
    r = np.stack([nodes.s, np.where(sides, 3.0, 2.0)], axis=-1)
    want = (r * nodes.d1[..., None]) ** 2
    want[1] = 0.0  # the second interval: the cap applies at none of its nodes
    np.testing.assert_allclose(rows.b, want, rtol=1e-15)
    assert not rows.a.any() and not rows.c.any() and rows.a.shape == rows.c.shape == (2, 5, 2)
    assert rows.lower.tolist() == [-np.inf, -np.inf] and rows.upper.tolist() == [1.0, 1.0]
    assert rows.names == [("mine", 0), ("mine", 1)]
    one = OneCap()
    one.limit = np.inf
    single = speed_rows(one, path, nodes, "single")
    assert single.names == [("single", None)] and single.b.shape == (2, 5, 1)
    np.testing.assert_allclose(single.b[..., 0], (np.where(sides, 3.0, 2.0) * nodes.d1) ** 2, rtol=1e-15)


def test_jerk_rows_are_the_joint_jerks_over_the_limit() -> None:
    """B and Bbar quartic in theta, s' and s'' constant per interval: Q~'' is a quartic, Q~''' its exact derivative."""
    xi = np.array([0.0, 0.5, 1.5])
    step = np.diff(xi)[:, None]
    theta = np.broadcast_to(NODES, (2, 5))
    at = xi[:-1, None] + theta * step
    d1 = np.array([[2.0] * 5, [0.5] * 5])
    d2 = np.array([[1.0] * 5, [-3.0] * 5])
    nodes = NodeGrid(xi, at, d1, d2, np.zeros_like(at))
    B = np.stack([at**2, 1.0 - at], axis=-1)
    Bbar = np.stack([at**4, 2.0 * at**3], axis=-1)
    samples = JointSamples(at.reshape(-1), np.zeros((10, 2)), B.reshape(10, 2), Bbar.reshape(10, 2))
    limit = [2.0, 4.0]
    rows = jerk_rows(nodes, samples, limit)
    assert isinstance(rows, CubicRows) and rows.names == [("jerk", 0), ("jerk", 1)]
    D1, D2 = d1[..., None], d2[..., None]
    Q1 = B * D1
    Q2 = Bbar * D1**2 + B * D2
    dB = np.stack([2.0 * at, -np.ones_like(at)], axis=-1)
    dBbar = np.stack([4.0 * at**3, 6.0 * at**2], axis=-1)
    Q3 = dBbar * D1**2 + dB * D2  # d/dxi, s' and s'' constant
    lim = np.array(limit)
    np.testing.assert_allclose(rows.A, Q3 / lim, atol=1e-10)
    np.testing.assert_allclose(rows.B, 3.0 * Q2 / lim, atol=1e-12)
    np.testing.assert_allclose(rows.C, Q1 / lim, atol=1e-12)
    np.testing.assert_array_equal(rows.E, 0.0)
    assert rows.E.shape == (2, 5, 2)


def test_torque_rate_rows_are_the_torques_rate_over_the_limit() -> None:
    xi = np.array([1.0, 1.25, 3.25])
    at = xi[:-1, None] + np.broadcast_to(NODES, (2, 5)) * np.diff(xi)[:, None]
    nodes = NodeGrid(xi, at, np.ones_like(at), np.zeros_like(at), np.zeros_like(at))
    a = np.stack([at**3, 2.0 * at], axis=-1)
    b = np.stack([1.0 + at**2, at**4], axis=-1)
    c = np.stack([np.sin(0 * at) + at, -0.5 * at**2], axis=-1)
    da = np.stack([3.0 * at**2, np.full_like(at, 2.0)], axis=-1)
    db = np.stack([2.0 * at, 4.0 * at**3], axis=-1)
    dc = np.stack([np.ones_like(at), -at], axis=-1)
    limit = [0.5, 8.0]
    rows = torque_rate_rows(nodes, np.stack([a, b, c]), limit)
    lim = np.array(limit)
    assert rows.names == [("torque_rate", 0), ("torque_rate", 1)]
    np.testing.assert_allclose(rows.A, db / lim, atol=1e-9)
    np.testing.assert_allclose(rows.B, (da + 2.0 * b) / lim, atol=1e-9)
    np.testing.assert_allclose(rows.C, a / lim, atol=1e-12)
    np.testing.assert_allclose(rows.E, dc / lim, atol=1e-9)


def test_limit_rows_take_the_constraints_in_order_then_jerk_then_torque_rate(on_its_side) -> None:
    path, surface = on_its_side
    nodes = _nodes(path)
    torque = ContactTorqueConstraint(np.array([[-1.0, 3.0], [-2.0, 2.0]]), ForceTable(np.array([0.0, 1.0]), np.array([1.0, 2.0])))
    accel = JointAccelerationConstraint([4.0, 8.0])
    speed = JointSpeedConstraint([1.0, 2.0])
    linear, cubic = limit_rows([accel, torque, speed], path, nodes, np.array([5.0, 6.0]), np.array([7.0, 9.0]), True)
    assert [r.names[0][0] for r in linear] == ["acceleration", "torque", "velocity"]
    assert [r.names[0][0] for r in cubic] == ["jerk", "torque_rate"]
    samples = node_samples(path, nodes)
    want_torque, physical = torque_rows(torque, path, nodes, samples, "torque", True)
    np.testing.assert_array_equal(linear[1].c, want_torque.c)
    assert not np.abs(want_torque.c - _torque_case(path, surface, False)[0].c).max() < 1.0  # compensated: g gone
    np.testing.assert_array_equal(linear[0].b, torque_rows(accel, path, nodes, samples, "acceleration")[0].b)
    np.testing.assert_array_equal(linear[2].b, speed_rows(speed, path, nodes, "velocity").b)
    np.testing.assert_array_equal(cubic[0].A, jerk_rows(nodes, samples, np.array([5.0, 6.0])).A)
    np.testing.assert_array_equal(cubic[1].E, torque_rate_rows(nodes, physical, np.array([7.0, 9.0])).E)
    linear, cubic = limit_rows([torque], path, nodes, None, None)
    assert len(linear) == 1 and cubic == []
    np.testing.assert_array_equal(linear[0].c, torque_rows(torque, path, nodes, samples, "torque", False)[0].c)
    linear, cubic = limit_rows([torque], path, nodes, None, np.array([7.0, 9.0]))
    assert [r.names[0][0] for r in cubic] == ["torque_rate"]


def test_limit_rows_refuse_what_they_cannot_write(on_its_side) -> None:
    path, _ = on_its_side
    nodes = _nodes(path)
    with pytest.raises(DynamicsError, match=r"^a torque-rate limit needs the torque constraint$"):
        limit_rows([JointAccelerationConstraint([1.0, 1.0])], path, nodes, None, np.array([1.0, 1.0]))

    class Other:
        pass

    with pytest.raises(DynamicsError, match=r"^the third-order planner has no rows for a Other$"):
        limit_rows([Other()], path, nodes, None, None)


def test_a_speed_cap_of_another_class_is_named_by_its_class() -> None:
    assert _speed_kind(Cap()) == "Cap"


def test_torque_rows_hold_the_torque_itself_by_default(on_its_side) -> None:
    """Without gravity_compensated the rows bound T, gravity included (g = (0, G) N on this SIGMA)."""
    path, surface = on_its_side
    nodes = _nodes(path)
    torque = ContactTorqueConstraint(np.array([[-1.0, 3.0], [-2.0, 2.0]]), ForceTable(np.array([0.0, 1.0]), np.array([1.0, 2.0])))
    rows, _ = torque_rows(torque, path, nodes, node_samples(path, nodes), "torque")
    np.testing.assert_array_equal(rows.c, _torque_case(path, surface, False)[0].c)
