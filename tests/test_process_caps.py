"""The process limits' gains, zones and ratios, each against a closed form on SIGMA's Case 1 or a plane.

tests/test_process_limits.py checks plans that keep the caps; these check the pieces the rows are
built from at the places where a plan cannot tell them apart: a breakpoint's two one-sided limits
(the free line meets the contact arc at s1), a cap left out (None), a second surface, the edge of
the touch-down zone, a cylinder whose phi is not a distance. Expected values are computed here from
the path's own definition (unit-speed lines and arc, Section 4.1; s1 = |p1 - p0|) and the surfaces'
formulas (docs/process.md), not from a plan.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from toppra_contact import JointPath, load_task
from toppra_contact.exceptions import SolverError
from toppra_contact.planning.planner import make_gridpoints
from toppra_contact.geometry.path import ContourPath
from toppra_contact.geometry.surfaces import Cylinder, Plane
from toppra_contact.constraints.limits import JointSpeedConstraint
from toppra_contact.constraints.third_order import NodeGrid, _speed_kind, speed_rows
from toppra_contact.constraints.process import ToolSpeed, ToolSpeedConstraint, Touchdown, TouchdownConstraint

from .conftest import SIGMA


def _entry(cartesian: ContourPath) -> np.ndarray:
    """s1, where the free approach line meets the contact arc, as a one-sample array."""
    return np.array([cartesian.breakpoints[1]])


def test_tool_speed_gain_takes_each_side_of_the_entry(case1_path: JointPath) -> None:
    """At s1, |P'| = 1 on both sides (unit speed), so r = 1 / cap: the free cap's from the left, the contact one's from the right."""
    cartesian = case1_path.cartesian
    constraint = ToolSpeedConstraint(ToolSpeed(contact=0.25, free=0.5))
    s1 = _entry(cartesian)
    assert constraint.gain(cartesian, s1, "left") == pytest.approx([1.0 / 0.5], rel=1e-9)
    assert constraint.gain(cartesian, s1, "right") == pytest.approx([1.0 / 0.25], rel=1e-9)
    # gains() (the rows' source) passes its side on: the same two values through the joint path
    assert constraint.gains(case1_path, s1, "left")[:, 0] == pytest.approx([2.0], rel=1e-9)
    assert constraint.gains(case1_path, s1, "right")[:, 0] == pytest.approx([4.0], rel=1e-9)


def test_a_missing_cap_is_infinite() -> None:
    """ToolSpeed(contact, None): no cap on free pieces, the documented None; the contact cap where in contact."""
    cap = ToolSpeedConstraint(ToolSpeed(contact=0.25, free=None)).cap(np.array([True, False]))
    assert cap.dtype == float and cap.tolist() == [0.25, np.inf]
    cap = ToolSpeedConstraint(ToolSpeed(contact=None, free=0.5)).cap(np.array([True, False]))
    assert cap.dtype == float and cap.tolist() == [np.inf, 0.5]


def test_tool_speed_ratio_uses_each_samples_own_cap(case1_path: JointPath) -> None:
    """The same motion counted against the contact cap (0.25) and the free one (0.5): ratios 2 to 1."""
    robot = case1_path.robot
    q = np.tile(case1_path.evaluate(_entry(case1_path.cartesian), "right").q[0], (2, 1))
    qd = np.array([[0.1, 0.05], [0.1, 0.05]])[:, : robot.nq]
    ratio = ToolSpeedConstraint(ToolSpeed(contact=0.25, free=0.5)).ratio(robot, q, qd, np.array([True, False]))
    assert ratio[0] == pytest.approx(2.0 * ratio[1], rel=1e-12) and ratio[1] > 0.0


def test_touchdown_gain_and_zone_at_the_entry(case1_path: JointPath) -> None:
    """From the left of s1 the tool comes down the line into the circle: n . P' < 0, the zone is on.

    From the right it slides along the arc: n . P' = 0 and the zone is off (a contact piece).
    The approach's -n . P' is computed here from the task's points: P' = (p1 - p0) / |p1 - p0|,
    n = (p1 - c) / r at the entry.
    """
    task = load_task(SIGMA / "case1.toml")
    cartesian = case1_path.cartesian
    constraint = TouchdownConstraint(Touchdown(speed=0.05, distance=0.01), [task.surface])
    s1 = _entry(cartesian)
    entry, start = cartesian.evaluate(s1, 0, "left")[0], np.asarray(task.start, dtype=float)
    tangent = (entry - start) / np.linalg.norm(entry - start)
    normal = (entry - task.surface.center) / task.surface.radius
    normal[2] = 0.0
    expected = -normal @ tangent / 0.05
    assert expected > 1.0
    assert constraint.gain(cartesian, s1, "left") == pytest.approx([expected], rel=1e-6)
    assert constraint.gain(cartesian, s1, "right") == pytest.approx([0.0], abs=1e-9)
    assert constraint.active(cartesian, s1, "left").tolist() == [True]
    assert constraint.active(cartesian, s1, "right").tolist() == [False]


def test_touchdown_zone_is_phi_over_its_gradient_within_the_distance() -> None:
    """Points off a cylinder of radius 2 (phi = rho^2 - r^2, |D| = 2 rho): the first-order distance phi / |D|.

    At rho = 2.1, phi / |D| = (4.41 - 4) / 4.2 = 0.0976: inside a 0.1 zone; at rho = 2.11,
    0.4521 / 4.22 = 0.1071: outside. phi * |D| (1.72 and 1.91) would put both outside, and
    phi alone (0.41, 0.45) too: only on SIGMA's r = 0.5 circle do the three nearly agree.
    A second surface (a plane far away) does not hide the first.
    """
    cylinder = Cylinder(center=[0.0, 0.0, 0.0], axis=[0.0, 0.0, 1.0], radius=2.0)
    far = Plane(point=[0.0, 0.0, -10.0], normal_vector=[0.0, 0.0, 1.0])
    p = np.array([[2.1, 0.0, 0.0], [2.11, 0.0, 0.0]])
    towards = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])  # straight at the axis, 1 m/s
    for surfaces in ([cylinder], [cylinder, far], [far, cylinder]):
        constraint = TouchdownConstraint(Touchdown(speed=0.5, distance=0.1), surfaces)
        assert constraint.normal_speeds(p, towards).tolist() == pytest.approx([1.0, 0.0])
    # a plane's phi is the distance itself: its edge d belongs to the zone (phi / |D| <= d, docs/process.md and TouchdownConstraint._near)
    plane = TouchdownConstraint(Touchdown(speed=0.5, distance=0.25), [Plane(point=[0.0, 0.0, 0.0], normal_vector=[0.0, 0.0, 1.0])])
    edge = np.array([[0.0, 0.0, 0.25], [0.0, 0.0, 0.5]])
    assert plane.normal_speeds(edge, np.array([[0.0, 0.0, -1.0]] * 2)).tolist() == [1.0, 0.0]


def test_touchdown_ratio_is_zero_in_contact(case1_path: JointPath) -> None:
    """Moving into the circle at its entry: ratio -n . p' / v off contact, 0 on a contact sample (n . p' = 0 there by the path)."""
    task = load_task(SIGMA / "case1.toml")
    robot = case1_path.robot
    constraint = TouchdownConstraint(Touchdown(speed=0.05, distance=0.01), [task.surface])
    q = np.tile(case1_path.evaluate(_entry(case1_path.cartesian), "left").q[0], (2, 1))
    p = robot.frame_position(q[0])
    inward = -(p - task.surface.center)
    inward[2] = 0.0
    qd = np.tile(0.1 * inward / np.linalg.norm(inward), (2, 1))[:, : robot.nq]  # SIGMA: p' = q' in the plane
    ratio = constraint.ratio(robot, q, qd, np.array([False, True]))
    assert ratio.tolist() == pytest.approx([0.1 / 0.05, 0.0], rel=1e-6)


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("constraint, key", [
    (ToolSpeedConstraint(ToolSpeed(contact=1e-300, free=1e-300)), "[limits] tool_speed"),
    (TouchdownConstraint(Touchdown(speed=1e-300, distance=1.0), []), "[limits] touchdown"),
])
def test_a_cap_below_floating_point_names_its_key(case1_path: JointPath, constraint, key: str) -> None:
    """A cap of 1e-300 m/s squares to an overflowing gain: the error names the task-file key to fix."""
    if isinstance(constraint, TouchdownConstraint):
        constraint = TouchdownConstraint(constraint.limit, [load_task(SIGMA / "case1.toml").surface])
    grid = np.linspace(0.0, case1_path.cartesian.breakpoints[-1], 41)
    with pytest.raises(SolverError, match=key.replace("[", r"\[").replace("]", r"\]")):
        constraint.compute_constraint_params(case1_path, grid)


def test_joint_speed_gains_take_each_side_of_the_entry(case1_path: JointPath) -> None:
    """SIGMA's joints are the tool's x and y (q = p, B = P'): at s1, r_i = |P'_i| / v_i from the line on the left, the arc on the right.

    P' is the approach line's unit direction (p1 - p0) / |p1 - p0| from the left, the arc's unit tangent from
    the right; both written here from the task's points (Section 4.1), not from the path's segments.
    """
    task = load_task(SIGMA / "case1.toml")
    limit = np.array([0.5, 2.0])
    constraint = JointSpeedConstraint(limit)
    s1 = _entry(case1_path.cartesian)
    start, entry = np.asarray(task.start, dtype=float), np.asarray(task.entry, dtype=float)
    line = (entry - start) / np.linalg.norm(entry - start)
    radial = (entry - task.surface.center) / task.surface.radius
    tangent = np.array([-radial[1], radial[0], 0.0])  # ccw about +z (the task's direction)
    assert constraint.gains(case1_path, s1, "left")[0] == pytest.approx(np.abs(line[:2]) / limit, rel=1e-3)
    assert constraint.gains(case1_path, s1, "right")[0] == pytest.approx(np.abs(tangent[:2]) / limit, rel=1e-3)


def test_third_order_speed_rows_hold_in_the_zone_only(case1_path: JointPath) -> None:
    """speed_rows at the nodes of two intervals of Case 1's approach line, s' = ds/dxi = 1.

    Interval 0 ends at the entry s1 (distances 4 mm to 0 from the circle, inside a 1 cm zone),
    interval 1 starts at p0 (0.31 m away). The touch-down rows are (r s')^2 = (-n . P' / v)^2 in the
    zone, n the circle's radial direction at each node and P' the line's unit direction (both from the
    task's points here), and 0 outside it; the joint speeds' rows are (|P'_i| / v_i)^2 everywhere.
    Each column is named (kind, joint) for the joint speeds and (kind, None) for a single cap
    (LinearRows' docstring).
    """
    task = load_task(SIGMA / "case1.toml")
    s1 = case1_path.cartesian.breakpoints[1]
    theta = np.linspace(0.0, 1.0, 5)
    s = np.stack([s1 - 0.004 + 0.004 * theta, 0.04 * theta])
    nodes = NodeGrid(np.array([0.0, 1.0, 2.0]), s, np.ones_like(s), np.zeros_like(s), np.zeros_like(s))
    start, entry = np.asarray(task.start, dtype=float), np.asarray(task.entry, dtype=float)
    line = (entry - start) / np.linalg.norm(entry - start)
    p = start + s[0][:, None] * line
    radial = (p - task.surface.center) * np.array([1.0, 1.0, 0.0])
    towards = -(radial / np.linalg.norm(radial, axis=1)[:, None]) @ line
    guard = speed_rows(TouchdownConstraint(Touchdown(speed=0.05, distance=0.01), [task.surface]), case1_path, nodes, "touchdown")
    assert guard.b.shape == (2, 5, 1) and guard.names == [("touchdown", None)]
    np.testing.assert_allclose(guard.b[0, :, 0], (towards / 0.05) ** 2, rtol=1e-3)
    assert not guard.b[1].any()
    limit = np.array([0.5, 2.0])
    speeds = speed_rows(JointSpeedConstraint(limit), case1_path, nodes, "velocity")
    assert speeds.b.shape == (2, 5, 2) and speeds.names == [("velocity", 0), ("velocity", 1)]
    np.testing.assert_allclose(speeds.b, np.broadcast_to((np.abs(line[:2]) / limit) ** 2, (2, 5, 2)), rtol=1e-3)


def test_tool_speed_rows_take_each_intervals_own_side(case1_path: JointPath) -> None:
    """The rows y = r^2 x at an interval's start (a right-hand limit) and end (a left-hand one), r = |P'| / cap.

    Case 1's path has unit speed on every piece (Section 4.1), so r^2 = 1 / cap^2: 1 / 0.25^2 = 16 on the
    arc, 1 / 0.5^2 = 4 on the lines. The grid holds s1 and s2: the interval that ends at s1 ends on the line
    (4), the one that starts there starts on the arc (16), and the last gridpoint is the path's end (4).
    """
    cartesian = case1_path.cartesian
    _, s1, s2, _ = cartesian.breakpoints
    grid = make_gridpoints(cartesian.breakpoints, 41)
    assert s1 in grid and s2 in grid
    a, b = ToolSpeedConstraint(ToolSpeed(contact=0.25, free=0.5)).compute_constraint_params(case1_path, grid)[:2]
    assert a.shape == b.shape == (grid.size, 3)  # three rows a sample (SpeedCapConstraint's docstring)
    start_on_arc = (grid >= s1) & (grid < s2)
    end_on_arc = (grid > s1) & (grid <= s2)
    np.testing.assert_allclose(b[:-1, 0], np.where(start_on_arc, 16.0, 4.0)[:-1], rtol=1e-9)
    np.testing.assert_allclose(b[:-1, 1], np.where(end_on_arc, 16.0, 4.0)[1:], rtol=1e-9)
    np.testing.assert_allclose(a[:-1, 1], 2.0 * np.diff(grid) * b[:-1, 1], rtol=1e-12)  # y(1) = h (x + 2 delta u)
    np.testing.assert_allclose(b[-1], 4.0, rtol=1e-9)  # the end, its own left-hand value in every column


def test_the_last_interval_starts_right_of_a_breakpoint(case1_path: JointPath) -> None:
    """On the grid 0, s1, (s1 + s2) / 2, s2, sf the last interval starts at the exit s2: its start is the retract line's (4), its end the path's end (4)."""
    _, s1, s2, sf = case1_path.cartesian.breakpoints
    grid = np.array([0.0, s1, 0.5 * (s1 + s2), s2, sf])
    b = ToolSpeedConstraint(ToolSpeed(contact=0.25, free=0.5)).compute_constraint_params(case1_path, grid)[1]
    np.testing.assert_allclose(b[:, 0], [4.0, 16.0, 16.0, 4.0, 4.0], rtol=1e-9)  # each interval's start
    np.testing.assert_allclose(b[:-1, 1], [4.0, 16.0, 16.0, 4.0], rtol=1e-9)  # each interval's end


def test_third_order_speed_rows_are_named_by_their_task_keys() -> None:
    """The third-order rows name each speed cap by its [limits] key in the task file (velocity: docs/limits.md; tool_speed, touchdown: docs/process.md)."""
    assert _speed_kind(JointSpeedConstraint([1.0, 1.0])) == "velocity"
    assert _speed_kind(ToolSpeedConstraint(ToolSpeed(0.1, None))) == "tool_speed"
    assert _speed_kind(TouchdownConstraint(Touchdown(0.01, 0.002), [])) == "touchdown"


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_cap_below_floating_point_is_reported_where_it_starts(case1_path: JointPath) -> None:
    """A contact cap of 1e-300 m/s (none in the air): the first interval it overflows is the one that starts at the entry s1.

    The message names that interval's ends and the entry point p1, the task's entry projected onto the circle
    (c + r (e - c) / |e - c|, computed here), to the 6 digits it prints.
    """
    task = load_task(SIGMA / "case1.toml")
    cartesian = case1_path.cartesian
    s1 = cartesian.breakpoints[1]
    grid = make_gridpoints(cartesian.breakpoints, 41)
    after = grid[np.flatnonzero(grid == s1)[0] + 1]
    offset = np.asarray(task.entry, dtype=float) - task.surface.center
    p1 = task.surface.center + task.surface.radius * offset / np.linalg.norm(offset)
    with pytest.raises(SolverError) as error:
        ToolSpeedConstraint(ToolSpeed(contact=1e-300, free=None)).compute_constraint_params(case1_path, grid)
    found = re.search(r"speed is zero on \[(\S+), (\S+)\] m \(p = \[(\S+), (\S+), (\S+)\] m\)", str(error.value))
    assert found is not None, str(error.value)
    numbers = [float(x) for x in found.groups()]
    assert numbers[:2] == pytest.approx([s1, after], abs=1e-5)  # 6 significant digits of numbers below 1
    assert numbers[2:] == pytest.approx(p1.tolist(), abs=2e-6)


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_cap_that_overflows_at_the_end_is_reported_on_the_last_interval(case1_path: JointPath) -> None:
    """A touch-down guard of 1e-300 m/s towards a plane 1 mm below Case 1's end point (zone 1.5 mm): only the
    last interval comes that close moving towards it (the start sits as close but moves away), so the message
    names [s_N-1, s_N] and p = P(s_N-1), on the retract line (p_f - (s_f - s_N-1) d, d its unit direction)."""
    task = load_task(SIGMA / "case1.toml")
    end = np.asarray(task.end, dtype=float)
    plane = Plane(point=end - np.array([0.0, 0.001, 0.0]), normal_vector=[0.0, 1.0, 0.0])
    grid = make_gridpoints(case1_path.cartesian.breakpoints, 41)
    with pytest.raises(SolverError) as error:
        TouchdownConstraint(Touchdown(speed=1e-300, distance=0.0015), [plane]).compute_constraint_params(case1_path, grid)
    found = re.search(r"speed is zero on \[(\S+), (\S+)\] m \(p = \[(\S+), (\S+), (\S+)\] m\)", str(error.value))
    assert found is not None, str(error.value)
    numbers = [float(x) for x in found.groups()]
    assert numbers[:2] == pytest.approx(grid[-2:].tolist(), abs=1e-5)
    direction = (end - np.asarray(task.exit, dtype=float)) / np.linalg.norm(end - np.asarray(task.exit, dtype=float))
    assert numbers[2:] == pytest.approx((end - (grid[-1] - grid[-2]) * direction).tolist(), abs=1e-5)


def test_an_interval_whose_start_alone_is_in_the_zone_holds_the_cap_at_every_node(case1_path: JointPath) -> None:
    """Where the cap applies at any node of an interval, all its nodes hold it, the start's right-hand samples too.

    A plane through Case 1's start p0, its normal along the approach line, so that the tool moves away from it
    (phi = s there), beside the circle it moves towards; the touch-down zone 1.2 mm. On the grid 0, 1, 2, 3 mm
    interval 0 lies in the plane's zone, interval 1 only by its start (s = 1 mm; its midpoint 1.5 mm and end 2 mm
    lie outside), interval 2 and the last gridpoint not at all (the circle is far). The gain is the speed towards
    the circle (towards the plane it is negative, so 0): intervals 0 and 1 have the rows of a zone that holds
    everywhere (a circle-only guard of distance 10 m), interval 2 and s_N none.
    """
    task = load_task(SIGMA / "case1.toml")
    start, entry = np.asarray(task.start, dtype=float), np.asarray(task.entry, dtype=float)
    assert np.linalg.norm(entry - start) > 0.1  # the circle is far from the grid's 3 mm
    behind = Plane(point=start, normal_vector=(entry - start) / np.linalg.norm(entry - start))
    grid = np.array([0.0, 0.001, 0.002, 0.003])
    _, b, *_ = TouchdownConstraint(Touchdown(speed=0.05, distance=0.0012), [behind, task.surface]).compute_constraint_params(case1_path, grid)
    _, everywhere, *_ = TouchdownConstraint(Touchdown(speed=0.05, distance=10.0), [task.surface]).compute_constraint_params(case1_path, grid)
    assert b.shape == everywhere.shape == (4, 3)  # degree 2: three Bernstein coefficients per gridpoint
    assert (everywhere[:3] > 0.0).all()
    np.testing.assert_array_equal(b[:2], everywhere[:2])
    assert not b[2:].any()
