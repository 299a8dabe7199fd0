"""planning/feasibility.py's checks in the cases the earlier tests did not construct, against closed forms.

Written for mutants left "not killed" in docs/development.md ("Mutation testing", the ``mutp`` run's
survivors); direct calls, no plan, a few milliseconds of CPU each but the IK of a short path.

- Setting off with Coulomb friction mu on SIGMA (M = I, J = I, the box |T_i| <= 1): at rest the torque is
  T = u sdd + f (mu u - n) (the surface's force on the tool f (n - mu t), tests/test_feasibility.py's
  frictionless form plus the friction pushed back on forwards), so joint i's interval of sdd >= 0 reaches
  1 - c_i sgn(u_i) = 1 + f n_i sgn(u_i) - mu f |u_i| of its range: friction takes room from *every*
  joint moving forwards, which without friction (n perpendicular to u) never happens to both.
- A5 (``check_entries``) with a mass matrix that is not diagonal: SIGMA with its y slide turned by 30
  degrees about z (axis (1/2, sqrt(3)/2) at 60 degrees to x). With the carriage massless and the slide's
  unit mass at the tool, M = J^T J, so J M^-1 J^T is the projection onto the plane: the scale
  |D|^2 |J M^-1 J^T| is |D|^2 as on the upright robot, and A / scale the same (d / r)^2.
- A5 at the second of two contacts.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import Cylinder, JointPath, Plane, contour_path
from toppra_contact.constraints.contact_torque import ContactTorqueConstraint
from toppra_contact.constraints.forces import ContactLaw, ForceTable
from toppra_contact.exceptions import DynamicsError
from toppra_contact.geometry.path import ContactCurve, multi_contour_path
from toppra_contact.planning import feasibility, planner

from .conftest import named_point, replace_task
from .test_entries import _ratio_d
from .test_feasibility import CENTER, OFF_CENTER, Piece, _on_off_center


def _friction_piece(case1_task, surface, start, entry, exit, end, force, mu: float, direction=None):
    """(constraint, joint path, rows on 5 gridpoints, Cartesian path) of a contact piece: ``force`` in newtons
    or a ForceTable, Coulomb friction ``mu``."""
    robot = case1_task.load_robot()
    path = contour_path(surface, start, entry, exit, end, "line", direction)
    joint = JointPath(robot, path)
    s1, s2 = path.contact_intervals[0]
    table = force if isinstance(force, ForceTable) else ForceTable.constant(force)
    law = ContactLaw.along(table, s1, s2, friction=mu)
    constraint = ContactTorqueConstraint(case1_task.torque_limit, [law])
    return constraint, joint, constraint.grid_rows(joint, np.linspace(s1, s2, 5)), path


def _reach(force: float, mu: float, u: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Each joint's room to set off forwards at rest, 1 + f n_i sgn(u_i) - mu f |u_i| (box 1 N)."""
    return 1.0 + force * n[:2] * np.sign(u[:2]) - mu * force * np.abs(u[:2])


def _set_off_error(constraint, joint, rows) -> str:
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(constraint, joint, rows)
    text = str(caught.value)
    assert text.startswith("the tool cannot set off forwards from rest at s = ")
    return text


def test_friction_that_stops_the_only_joint_moving_is_named_beside_a_joint_that_does_not_move(case1_task):
    """Along the plane x = 1 (outward normal -x) in +y: u = (0, 1) exactly, so joint x takes no part in sdd
    (a_x = 0) and holds 0.6 N alone (room 1 - 0.6); joint y, the only one moving, must also push against
    mu f = 1.2 N of friction: room 1 - 1.2 < 0. Held at rest (sdd = -1.2 leaves T = (0.6, 0)), but it
    cannot set off: joint 'y' is named, not 'x' (whose room is unbounded: sdd does not move its torque)."""
    u, n = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    constraint, joint, rows, path = _friction_piece(
        case1_task, Plane([1.0, 0.0, 0.0], n), [0.7, 0.2, 0.0], [1.0, 0.2, 0.0], [1.0, 0.6, 0.0], [0.7, 0.6, 0.0], 0.6, 2.0)
    assert rows.start.a[0, 0] == 0.0  # exactly: the case this test is for
    assert _reach(0.6, 2.0, u, n)[1] == pytest.approx(-0.2)
    text = _set_off_error(constraint, joint, rows)
    assert "holding it there takes joint 'y' to its torque limit, with none left to accelerate" in text
    np.testing.assert_allclose(named_point(text), [1.0, 0.2, 0.0], atol=1e-6)
    assert text.startswith(f"the tool cannot set off forwards from rest at s = {path.contact_intervals[0][0]:.6g} m")


@pytest.mark.parametrize("degrees, joint_name", [(30.0, "x"), (60.0, "x")])
def test_friction_that_takes_room_from_both_joints_names_the_one_left_none(case1_task, degrees, joint_name):
    """0.8 N with mu = 1 ccw from 30 (60) degrees on tests/test_feasibility.py's off-centre unit circle:
    n = (cos a, sin a), u = (-sin a, cos a). Joint x's room is 1 - 0.8 (cos a + sin a) < 0 (-0.093 at
    both angles); joint y's, 1 + 0.8 (sin a - cos a) (0.71 at 30 degrees, 1.29 at 60), is positive but,
    at 30 degrees, less than 1 (friction took some): the joint named is x, the one with no room."""
    a = math.radians(degrees)
    u, n = np.array([-math.sin(a), math.cos(a), 0.0]), np.array([math.cos(a), math.sin(a), 0.0])
    reach = _reach(0.8, 1.0, u, n)
    assert reach[0] < 0.0 < reach[1]
    constraint, joint, rows, _ = _friction_piece(
        case1_task, Cylinder(OFF_CENTER, [0, 0, 1], 1.0), _on_off_center(a, 1.3), _on_off_center(a),
        _on_off_center(a + 0.3), _on_off_center(a + 0.3, 1.3), 0.8, 1.0, "ccw")
    np.testing.assert_allclose(1.0 - rows.start.c[0] * np.sign(rows.start.a[0]), reach, atol=1e-12)
    text = _set_off_error(constraint, joint, rows)
    assert f"holding it there takes joint '{joint_name}' to its torque limit" in text
    np.testing.assert_allclose(named_point(text), _on_off_center(a), atol=1e-6)


def test_a_held_force_of_minus_zero_is_printed_as_0_n(case1_task, monkeypatch):
    """An LP may return -0.0 for a largest force of 0 (the weight alone exactly at the limits): the message
    says "at most 0 N", never "-0 N" (``_raise_not_holdable``'s + 0.0)."""
    piece = Piece(case1_task)
    monkeypatch.setattr(feasibility, "largest_force", lambda *args, **kwargs: -0.0)
    s = 0.5 * (piece.s1 + piece.s2)
    with pytest.raises(DynamicsError) as caught:
        feasibility._raise_not_holdable(piece.constraint, piece.joint, s, 0.0, "right")
    assert "(1 N is asked, at most 0 N can be held there at rest)" in str(caught.value)


@pytest.mark.parametrize("radius", [0.05])
def test_a_zero_margin_between_samples_on_a_small_circle_is_found(case1_task, radius):
    """1 N on a circle of radius r the long way round (tests/test_holdable.py's case, scaled about Case 1's
    centre): the margin 1 - 1 / (|u_x| + |u_y|) is 0 at the quarter turn and grows as |s - s*| / r beside it,
    steeply on a small circle: the search must locate that point to far below 1e-9 r of the margin, and
    every sample's margin is positive. The point is (0, 1.5 - r) (theta = -pi/2)."""
    scale = radius / 0.5
    task = replace_task(case1_task, direction="cw", start=CENTER + scale * (case1_task.start - CENTER),
                        end=CENTER + scale * (case1_task.end - CENTER),
                        entry=CENTER + scale * (np.asarray(case1_task.contacts[0].entry) - CENTER),
                        exit=CENTER + scale * (np.asarray(case1_task.contacts[0].exit) - CENTER),
                        surface=Cylinder(CENTER, [0, 0, 1], radius))
    piece = Piece(task, gridpoints=41)
    assert piece.rows().rest_margin().min() > 1e-6
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())
    text = str(caught.value)
    assert text.startswith("the path is not traversable at s = ")
    np.testing.assert_allclose(named_point(text), [0.0, 1.5 - radius, 0.0], atol=1e-6)


# check_entries


def _turned_sigma(case1_task, degrees: float = 30.0):
    """SIGMA with its y slide turned by ``degrees`` about z: axis (sin, cos) of that angle."""
    robot = case1_task.load_robot()
    y = robot.model.getJointId("y")
    robot.model.jointPlacements[y] = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, -math.radians(degrees)), np.zeros(3))
    robot.data = robot.model.createData()
    return robot


def _mass_matrix_by_rnea(robot, q) -> np.ndarray:
    """M column by column, tau(q, 0, e_i) - tau(q, 0, 0): independent of CRBA's upper triangle."""
    nv = robot.model.nv
    zero = np.zeros(nv)
    bias = pin.rnea(robot.model, robot.data, q, zero, zero)
    return np.column_stack([pin.rnea(robot.model, robot.data, q, zero, e) - bias for e in np.eye(nv)])


@pytest.mark.parametrize("ratio, holds", [(1.1e-10, True), (0.9e-10, False)])
def test_the_a5_threshold_with_a_mass_matrix_that_is_not_diagonal(case1_task, ratio, holds):
    """tests/test_entries.py's cylinder about x (in-plane normal d / r at the entry) under the turned robot:
    M = [[1, 1/2], [1/2, 1]] (by RNEA), J M^-1 J^T the plane's projection (2-norm 1), so 1.1e-10 of the
    scale passes and 0.9e-10 does not, as on the upright robot."""
    robot = _turned_sigma(case1_task)
    d = _ratio_d(ratio)
    surface = Cylinder([0.0, -d, 0.5], [1.0, 0.0, 0.0], math.hypot(d, 0.5))
    path = contour_path(surface, [0.0, 0.5, 0.0], [0.2, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.5, 0.0], "line")
    joint = JointPath(robot, path)
    transitions = planner._transitions(joint, path)
    q = joint.evaluate([transitions[0].s], "left").q[0]
    M = _mass_matrix_by_rnea(robot, q)
    np.testing.assert_allclose(M, [[1.0, 0.5], [0.5, 1.0]], atol=1e-12)
    J = robot.frame_jacobian(q)
    np.testing.assert_allclose(J @ np.linalg.solve(M, J.T), np.diag([1.0, 1.0, 0.0]), atol=1e-12)
    if holds:
        feasibility.check_entries(joint, transitions)
    else:
        with pytest.raises(DynamicsError, match="violates assumption A5"):
            feasibility.check_entries(joint, transitions)


def test_a5_is_checked_at_the_second_contacts_entry(case1_task):
    """Two contacts along y = 0: the first on a cylinder about x through (0, -0.3, 0.5) (in-plane normal
    0.3 / r: A5 holds), the second on one through (0, 0, 0.5), whose normal at y = 0 is (0, 0, -1), which
    SIGMA cannot move along (A = 0): refused at the second entry, s = |(0.2, -0.5)| + 0.4 along the path."""
    first = Cylinder([0.0, -0.3, 0.5], [1.0, 0.0, 0.0], math.hypot(0.3, 0.5))
    second = Cylinder([0.0, 0.0, 0.5], [1.0, 0.0, 0.0], 0.5)
    curves = [ContactCurve(first, [0.2, 0.0, 0.0], [0.4, 0.0, 0.0]), ContactCurve(second, [0.6, 0.0, 0.0], [0.8, 0.0, 0.0])]
    path = multi_contour_path([0.0, 0.5, 0.0], curves, [0.0, 0.5, 0.0], "line")
    joint = JointPath(case1_task.load_robot(), path)
    transitions = planner._transitions(joint, path)
    s_second = math.hypot(0.2, 0.5) + 0.4
    assert [tr.s for tr in transitions] == pytest.approx([s_second - 0.4, s_second - 0.2, s_second, s_second + 0.2])
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_entries(joint, transitions)
    assert str(caught.value).startswith(f"at the entry s = {s_second:.6g} m, p = [0.6, 0.0, 0.0] m, A(q) = ")


@pytest.mark.parametrize("gridpoints", [3, 41])
def test_no_search_between_samples_where_the_margin_cannot_reach_zero(case1_task, gridpoints, monkeypatch):
    """1 N ccw from 10 to 80 degrees on the off-centre unit circle (no quarter turn): the margin
    1 - f / g(theta), g = |sin| + |cos| >= sin 10 + cos 10 = 1.158 on the arc, is at least 0.137 everywhere on
    it, not only at the samples: no point between them can be at zero, and the check runs no search
    (``minimize_scalar``) at all, even on 3 gridpoints (stretches of 0.305 m, longer than that margin; the
    gridpoints' two sides a stretch of length 0)."""
    a, b = math.radians(10.0), math.radians(80.0)
    constraint, joint, _, path = _friction_piece(
        case1_task, Cylinder(OFF_CENTER, [0, 0, 1], 1.0), _on_off_center(a, 1.3), _on_off_center(a),
        _on_off_center(b), _on_off_center(b, 1.3), 1.0, 0.0, "ccw")
    s1, s2 = path.contact_intervals[0]
    rows = constraint.grid_rows(joint, np.linspace(s1, s2, gridpoints))
    theta = np.linspace(a, b, 10001)
    assert (1.0 - 1.0 / (np.sin(theta) + np.cos(theta))).min() == pytest.approx(1.0 - 1.0 / (math.sin(a) + math.cos(a)))
    s, m, _ = feasibility._samples(rows)
    at_gridpoints = np.arange(s.size) % 3 != 1  # the midpoints' rows are an interpolation's estimate
    closed = 1.0 - 1.0 / (np.sin(a + s - s1) + np.cos(a + s - s1))  # unit radius: the angle grows as s
    np.testing.assert_allclose(m[at_gridpoints], closed[at_gridpoints], atol=1e-9)
    assert m.min() > 0.13
    searches = []
    monkeypatch.setattr(feasibility, "minimize_scalar", lambda *args, **kwargs: searches.append(args))
    feasibility.check_holdable(constraint, joint, rows)
    assert searches == []


def test_a_steep_margin_far_from_zero_sends_no_search_elsewhere(case1_task, monkeypatch):
    """The same arc with the force dropping from 1 N to 0 N and back over 3 % of it on each side of the middle
    (45 degrees, where g = sqrt 2): there the margin climbs from 0.29 to 1 at about 19 / m, but stays far
    above zero (at least 1 - 1 / 1.158 = 0.137 on the whole arc, f <= 1 N), and near the ends, where it is
    lowest, its slope is 0.61 / m at most: no stretch is searched, either beside the steep ramps or far from
    them (41 gridpoints)."""
    a, b = math.radians(10.0), math.radians(80.0)
    table = ForceTable(np.array([0.0, 0.44, 0.47, 0.53, 0.56, 1.0]), np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0]))
    constraint, joint, _, path = _friction_piece(
        case1_task, Cylinder(OFF_CENTER, [0, 0, 1], 1.0), _on_off_center(a, 1.3), _on_off_center(a),
        _on_off_center(b), _on_off_center(b, 1.3), table, 0.0, "ccw")
    rows = constraint.grid_rows(joint, np.linspace(*path.contact_intervals[0], 41))
    s, m, _ = feasibility._samples(rows)
    assert m.min() > 0.13 and m.max() == pytest.approx(1.0)
    searches = []
    monkeypatch.setattr(feasibility, "minimize_scalar", lambda *args, **kwargs: searches.append(args))
    feasibility.check_holdable(constraint, joint, rows)
    assert searches == []


def test_where_a_sample_shows_the_tool_cannot_be_held_no_search_runs(case1_task, monkeypatch):
    """1.3 N on Case 1's arc: at the entry at most 1.226 N is held (tests/test_feasibility.py), so the samples
    there already have a negative margin: the check names the worst of them (its s, p and the force held
    there, the closed form |n_x| + |n_y|) without searching between samples."""
    piece = Piece(replace_task(case1_task, normal_force=1.3), gridpoints=41)
    rows = piece.rows()
    s, m, sides = feasibility._samples(rows)
    worst = int(np.argmin(m))
    assert m[worst] < -1e-3
    searches = []
    monkeypatch.setattr(feasibility, "minimize_scalar", lambda *args, **kwargs: searches.append(args))
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, rows)
    assert searches == []
    text = str(caught.value)
    p, _, n = piece.frame(s[worst], sides[worst])
    assert text.startswith(f"the torque limits cannot hold the path at s = {s[worst]:.6g} m, p = [")
    np.testing.assert_allclose(named_point(text), p, atol=1e-6)
    assert f"at most {abs(n[0]) + abs(n[1]):.6g} N can be held there at rest" in text


def test_a_margin_that_steps_at_a_tangent_entry_sends_no_search(case1_task, monkeypatch):
    """Along the plane x = 1 in +y after a quadratic approach tangent to it (no rest at the entry): free, at
    rest, SIGMA's margin is 1 (no force, no weight in its plane); in contact with 0.9 N it is 1 - 0.9 = 0.1
    all along (u = (0, 1), n = (-1, 0)). It steps at the entry's gridpoint (its two sides, a stretch of
    length 0) but is flat on either side: nothing can dip to zero between samples, and none is searched,
    on a grid of 0.25 m (the step is not a slope)."""
    path = contour_path(Plane([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]), [0.5, -0.3, 0.0], [1.0, 0.2, 0.0],
                        [1.0, 0.7, 0.0], [0.5, 1.2, 0.0], "quadratic")
    joint = JointPath(case1_task.load_robot(), path)
    s1, s2 = path.contact_intervals[0]
    law = ContactLaw.along(ForceTable.constant(0.9), s1, s2)
    constraint = ContactTorqueConstraint(case1_task.torque_limit, [law])
    grid = np.concatenate([np.linspace(0.0, s1, int(np.ceil(s1 / 0.25)) + 1), np.linspace(s1, s2, 3)[1:]])
    rows = constraint.grid_rows(joint, grid)
    s, m, _ = feasibility._samples(rows)
    entry = int(np.flatnonzero(s == s1)[0])  # the entry's left side, then its right side
    assert m[entry] == pytest.approx(1.0) and m[entry + 1] == pytest.approx(0.1)
    np.testing.assert_allclose(m[s < s1], 1.0, atol=1e-9)
    np.testing.assert_allclose(m[entry + 1 :], 0.1, atol=1e-9)
    searches = []
    monkeypatch.setattr(feasibility, "minimize_scalar", lambda *args, **kwargs: searches.append(args))
    feasibility.check_holdable(constraint, joint, rows)
    assert searches == []
