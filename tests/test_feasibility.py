"""planning/feasibility.py's checks at rest, called directly on SIGMA's contact pieces, against closed forms.

SIGMA is two unit masses on x and y slides (M = I, J = I, no gravity in its plane): at rest on a contact
curve with unit tangent u and normal n the torque is T = u sdd - f n. In the box |T_i| <= b:

- the largest force held is b (|n_x| + |n_y|) (sdd free: tests/test_errors.py's held_at);
- the rest margin max_sdd min_i (1 - |T_i| / b) is 1 - f / (b (|u_x| + |u_y|)) (the pair's term of
  ``rows.rest_margin``, n x u = 1), and to set off (sdd >= 0) or to stop (sdd <= 0) also at most
  1 + sign f n_i sgn(u_i) / b for each joint (where that joint's interval of sdd reaches 0);
- the best path acceleration at rest is an interval's end: tests/test_diagnose.py's closed form.

Fast (no plan is made but where a message's wording is checked through ``plan_contour``, 100 gridpoints):
in the mutation-testing subset (docs/development.md), written for the mutants of ``largest_force``,
``rest_acceleration``, ``tightest_spot``, ``_joint_name`` and ``_raise_not_holdable``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import Cylinder, JointPath, contour_path, plan_contour
from toppra_contact.constraints.contact_torque import ContactTorqueConstraint
from toppra_contact.constraints.forces import ContactLaw, ForceBand, ForceTable
from toppra_contact.exceptions import DynamicsError
from toppra_contact.planning import feasibility

from .conftest import named_point, replace_contact, replace_task

#: Case 1's circle and its entry and exit (the task file's points: the path starts its arc at their projections).
CENTER = np.array([0.0, 1.5, 0.0])
ENTRY, EXIT = np.array([0.1303, 1.0173, 0.0]), np.array([0.3716, 1.1654, 0.0])
#: tests/test_planner_rules.py's unit circle about (0.5, 0): at 120 degrees plus 1e-9 rad its point is
#: x = -8.7e-10 (printed to the micrometre: 0.0, not -0.0), y = sqrt(3) / 2, its normal (-1/2, sqrt(3)/2).
OFF_CENTER, AT_120 = np.array([0.5, 0.0, 0.0]), 2.0 * math.pi / 3.0 + 1e-9


def _band(lo: float, hi: float) -> ForceBand:
    return ForceBand(ForceTable.constant(lo), ForceTable.constant(hi))


def _on_off_center(theta: float, radius: float = 1.0) -> np.ndarray:
    return OFF_CENTER + radius * np.array([math.cos(theta), math.sin(theta), 0.0])


def _at_120(case1_task, force, box=1.0, to=AT_120 + 0.2):
    """A contact from 120 degrees on the off-centre circle, reached by a 0.3 m radial line (a rest point)."""
    return replace_task(case1_task, torque_limit=np.array([box, box]), surface=Cylinder(OFF_CENTER, [0, 0, 1], 1.0),
                        start=_on_off_center(AT_120, 1.3), entry=_on_off_center(AT_120),
                        exit=_on_off_center(to), end=_on_off_center(to, 1.3), normal_force=force,
                        direction="ccw", approach="line")


def _reversed(task):
    """Case 1's arc the other way round: from the paper's exit cw to its entry, which is the weak point
    (|n_x| + |n_y| = 1.226 there, 1.41 at the start): the tool must come to rest there."""
    return replace_contact(task, entry=EXIT, exit=ENTRY, direction="cw")


class Piece:
    """A task's contact piece as the planner checks it: the path, the torque rows and the piece's grid."""

    def __init__(self, task, gridpoints: int = 41, gravity: float = 0.0) -> None:
        robot = task.load_robot()
        if gravity:
            robot.model.gravity = pin.Motion(np.array([0.0, -gravity, 0.0, 0.0, 0.0, 0.0]))
            robot.data = robot.model.createData()
        contact = task.contacts[0]
        self.path = contour_path(contact.surface, task.start, contact.entry, contact.exit, task.end,
                                 task.approach, contact.direction)
        self.joint = JointPath(robot, self.path)
        self.s1, self.s2 = self.path.contact_intervals[0]
        self.box = np.asarray(task.torque_limit, dtype=float)
        self.constraint = ContactTorqueConstraint(task.torque_limit, [ContactLaw.along(contact.normal_force, self.s1, self.s2)])
        self.grid = np.linspace(self.s1, self.s2, gridpoints)

    def rows(self, grid=None):
        return self.constraint.grid_rows(self.joint, self.grid if grid is None else grid)

    def frame(self, s: float, side: str = "right"):
        """(p, u, n) at s: the point, the unit tangent P' and the surface's unit outward normal."""
        p = self.path.evaluate([s], 0, side)[0]
        u = self.path.evaluate([s], 1, side)[0]
        surface = self.path.surface_at(s, side) or self.path.surface_at(s, "left" if side == "right" else "right")
        n = surface.gradient(p)
        return p, u / np.linalg.norm(u), n / np.linalg.norm(n)


def _held(piece: Piece, s: float, side: str = "right") -> float:
    _, _, n = piece.frame(s, side)
    return float(piece.box[0] * abs(n[0]) + piece.box[1] * abs(n[1]))


def _hold_margin(piece: Piece, f: float, s: float, side: str = "right") -> float:
    _, u, _ = piece.frame(s, side)
    b = piece.box[0]
    return 1.0 - f / (b * (abs(u[0]) + abs(u[1])))


def _start_margin(piece: Piece, f: float, s: float, sign: int, side: str) -> float:
    _, u, n = piece.frame(s, side)
    b = piece.box[0]
    reach = min(1.0 + sign * f * n[i] * np.sign(u[i]) / b for i in range(2))
    return min(_hold_margin(piece, f, s, side), reach)


def _sdd_range(piece: Piece, f, s: float, side: str = "right") -> tuple:
    """The path accelerations at rest with T = u sdd - f n in the box (tests/test_diagnose.py's closed form),
    for a force or an array of them: (lower, upper), empty where lower > upper."""
    _, u, n = piece.frame(s, side)
    f = np.asarray(f, dtype=float)
    lower, upper = np.full(f.shape, -np.inf), np.full(f.shape, np.inf)
    for ui, ni, b in zip(u[:2], n[:2], piece.box):  # -b <= ui sdd - f ni <= b
        a, c = (f * ni - b) / ui, (f * ni + b) / ui
        lower, upper = np.maximum(lower, np.minimum(a, c)), np.minimum(upper, np.maximum(a, c))
    return lower, upper


# largest_force, rest_acceleration


@pytest.mark.parametrize("box", [(1.0, 1.0), (0.5, 0.5), (1.0, 2.0)], ids=["1 N", "0.5 N", "1 and 2 N"])
def test_the_largest_force_held_at_rest_is_the_boxs_closed_form(case1_task, box):
    piece = Piece(replace_task(case1_task, torque_limit=np.array(box)))
    for s in np.linspace(piece.s1, piece.s2, 5)[:-1]:  # from the right: s2's right is the free retract
        assert feasibility.largest_force(piece.constraint, piece.joint, s) == pytest.approx(_held(piece, s), rel=1e-9)
    # the side asked: at the exit from the left, in contact (from the right the path is free)
    assert feasibility.largest_force(piece.constraint, piece.joint, piece.s2, "left") == pytest.approx(
        _held(piece, piece.s2, "left"), rel=1e-9)


def test_no_force_held_where_the_weight_alone_exceeds_the_limits_is_minus_1(case1_task):
    """SIGMA with 9.81 N of weight on its y slide (ten times its 1 N limit): at the entry the normal points down
    (n_y = -0.97), so a pushing force only adds to T_y: not even 0 N is held, and ``largest_force`` says -1."""
    piece = Piece(case1_task, gravity=9.81)
    assert feasibility.largest_force(piece.constraint, piece.joint, piece.s1) == -1.0


@pytest.mark.parametrize("force", [0.5, 1.0, 1.2])
def test_the_best_path_acceleration_at_rest_is_the_boxs_closed_form(case1_task, force):
    piece = Piece(replace_task(case1_task, normal_force=force))
    for s, side in ((piece.s1, "right"), (0.5 * (piece.s1 + piece.s2), "right"), (piece.s2, "left")):
        lower, upper = _sdd_range(piece, force, s, side)
        assert feasibility.rest_acceleration(piece.constraint, piece.joint, s, side, 1.0) == pytest.approx(upper, abs=1e-9)
        assert feasibility.rest_acceleration(piece.constraint, piece.joint, s, side, -1.0) == pytest.approx(lower, abs=1e-9)


def test_the_best_path_acceleration_at_rest_takes_the_best_force_of_a_band(case1_task):
    """With a band the force is the planner's to choose: the largest sdd over the band's forces (a concave,
    piecewise linear function of f, sampled finely here), not the sdd of its least force."""
    band = (0.2, 1.1)
    piece = Piece(replace_contact(case1_task, normal_force=_band(*band)))
    forces = np.linspace(*band, 9001)
    for s, side in ((piece.s1, "right"), (0.5 * (piece.s1 + piece.s2), "right"), (piece.s2, "left")):
        lower, upper = _sdd_range(piece, forces, s, side)
        held = lower <= upper
        best, least = upper[held].max(), lower[held].min()
        assert feasibility.rest_acceleration(piece.constraint, piece.joint, s, side, 1.0) == pytest.approx(best, abs=1e-3)
        assert feasibility.rest_acceleration(piece.constraint, piece.joint, s, side, -1.0) == pytest.approx(least, abs=1e-3)
    # at the entry the best acceleration needs more than the band's least force: it is not the least force's
    upper_at_least = _sdd_range(piece, band[0], piece.s1)[1]
    assert feasibility.rest_acceleration(piece.constraint, piece.joint, piece.s1, "right", 1.0) > upper_at_least + 0.05


def test_no_path_acceleration_at_rest_where_the_band_cannot_be_held_is_none(case1_task):
    """A band from 1.3 N at Case 1's entry, where at most 1.226 N is held: no sdd at all."""
    piece = Piece(replace_contact(case1_task, normal_force=_band(1.3, 1.4)))
    for sense in (1.0, -1.0):
        assert feasibility.rest_acceleration(piece.constraint, piece.joint, piece.s1, "right", sense) is None


# _joint_name


def test_the_joint_named_is_the_one_owning_the_configuration_index(case1_task):
    model = case1_task.load_robot().model
    assert [feasibility._joint_name(model, i) for i in range(model.nq)] == ["x", "y"]


# tightest_spot


def test_the_tightest_spot_of_case_1_is_setting_off_from_the_entry(case1_task):
    """Case 1 (1 N): holding needs 1 - 1 / 1.226 of the range at the entry, but setting off forwards from it
    leaves only 1 - 0.965 (its y joint's interval of sdd ends near 0): the spot named is the piece's first
    gridpoint, and the margin is that closed form."""
    piece = Piece(case1_task)
    margin, where = feasibility.tightest_spot(piece.joint, piece.rows())
    expected = _start_margin(piece, 1.0, piece.s1, 1, "right")
    assert expected < _hold_margin(piece, 1.0, piece.s1) - 0.1
    assert margin == pytest.approx(expected, abs=1e-9)
    assert where.startswith(f"starting from rest at s = {piece.s1:.6g} m, p = [")
    p, _, _ = piece.frame(piece.s1)
    np.testing.assert_allclose(named_point(where), p, atol=1e-6)


def test_the_tightest_spot_of_the_reversed_arc_is_coming_to_rest_at_its_end(case1_task):
    """The reversed arc ends where Case 1's starts: stopping there (sdd <= 0) leaves 1 - 0.965 of the range,
    less than setting off from its start (1 - 0.743) or holding anywhere: the last gridpoint, from the left."""
    piece = Piece(_reversed(case1_task))
    margin, where = feasibility.tightest_spot(piece.joint, piece.rows())
    expected = _start_margin(piece, 1.0, piece.s2, -1, "left")
    assert expected < _start_margin(piece, 1.0, piece.s1, 1, "right") - 0.1
    assert expected < _start_margin(piece, 1.0, piece.s2, 1, "left") - 0.1  # stopping, not setting off
    assert margin == pytest.approx(expected, abs=1e-9)
    assert where.startswith(f"coming to rest at s = {piece.s2:.6g} m, p = [")
    p, _, _ = piece.frame(piece.s2, "left")
    np.testing.assert_allclose(named_point(where), p, atol=1e-6)


def test_the_tightest_spot_holding_at_rest_is_the_weakest_sample(case1_task):
    """0.3 N on the cw arc the long way round (tests/test_errors.py), through four quarter turns, where
    |u_x| + |u_y| = 1: holding is tightest there (1 - 0.3 = 0.7), setting off and stopping at its ends leave
    more (1 - 0.3 x 0.97 and 1 - 0.3 x 0.74): the sample of least closed-form margin, one next to a quarter turn."""
    piece = Piece(replace_task(case1_task, normal_force=0.3, direction="cw"), gridpoints=61)
    margin, where = feasibility.tightest_spot(piece.joint, piece.rows())
    grid = piece.grid
    samples = np.concatenate([grid, 0.5 * (grid[:-1] + grid[1:])])
    holds = np.array([_hold_margin(piece, 0.3, s) for s in samples])
    k = int(np.argmin(holds))
    assert margin == pytest.approx(holds[k], abs=1e-8) and margin == pytest.approx(0.7, abs=1e-2)
    assert where.startswith(f"holding the tool at rest at s = {samples[k]:.6g} m, p = [")
    p = named_point(where)
    np.testing.assert_allclose(p, piece.frame(samples[k])[0], atol=1e-6)
    assert min(abs(p[0] - CENTER[0]), abs(p[1] - CENTER[1])) < 0.02  # at a quarter turn (the arc passes four)


def test_the_tightest_spot_prints_a_point_just_left_of_zero_as_0(case1_task):
    """1.1 N from 120 degrees on the off-centre circle: setting off there leaves 1 - 1.1 x sqrt(3)/2; its
    x of -8.7e-10 m is printed as 0.0."""
    piece = Piece(_at_120(case1_task, 1.1))
    margin, where = feasibility.tightest_spot(piece.joint, piece.rows())
    assert margin == pytest.approx(1.0 - 1.1 * math.sqrt(3.0) / 2.0, abs=1e-6)
    assert where == f"starting from rest at s = 0.3 m, p = [0.0, {math.sqrt(3.0) / 2.0:.6f}, 0.0] m"


# the messages of check_holdable (_raise_not_holdable)


def test_a_force_not_held_even_at_rest_names_the_point_the_force_and_the_most_held(case1_task):
    """1.4 N from 120 degrees: at most |n_x| + |n_y| = 1.36603 N is held at the entry (the arc's weakest point,
    1.41 N further on): the message names it to the micrometre, 0.0 for x = -8.7e-10."""
    with pytest.raises(DynamicsError) as caught:
        plan_contour(_at_120(case1_task, 1.4), 100)
    assert str(caught.value) == (
        f"the torque limits cannot hold the path at s = 0.3 m, p = [0.0, {math.sqrt(3.0) / 2.0:.6f}, 0.0] m, "
        f"even at rest: 1.4 N is asked, at most {0.5 + math.sqrt(3.0) / 2.0:.6g} N can be held there at rest; "
        "lower the normal force or raise the torque limits")


def test_less_than_a_newton_held_is_still_a_force_held(case1_task):
    """Case 1 with a box of 0.5 N m and 0.8 N asked: at most 0.5 x 1.226 = 0.613 N is held at the entry."""
    piece = Piece(replace_task(case1_task, torque_limit=np.array([0.5, 0.5]), normal_force=0.8))
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())
    text = str(caught.value)
    assert text.startswith(f"the torque limits cannot hold the path at s = {piece.s1:.6g} m, p = [")
    assert f"even at rest: 0.8 N is asked, at most {_held(piece, piece.s1):.6g} N can be held there at rest; " in text
    np.testing.assert_allclose(named_point(text), piece.frame(piece.s1)[0], atol=1e-6)


def test_a_force_not_held_at_the_end_of_a_piece_is_read_on_its_contact_side(case1_task):
    """1.3 N on the reversed arc: held at its start (1.41 N) but not at its end (1.226 N), the last sample,
    from the left, where the tool is still in contact (from the right the path is free, no force is held)."""
    piece = Piece(replace_task(_reversed(case1_task), normal_force=1.3))
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())
    text = str(caught.value)
    assert text.startswith(f"the torque limits cannot hold the path at s = {piece.s2:.6g} m, p = [")
    assert f"even at rest: 1.3 N is asked, at most {_held(piece, piece.s2, 'left'):.6g} N can be held there at rest" in text
    np.testing.assert_allclose(named_point(text), piece.frame(piece.s2, "left")[0], atol=1e-6)


def test_a_weight_beyond_the_limits_is_said_so_in_contact_and_off_it(case1_task):
    """SIGMA with 9.81 N of weight on y and 1 N limits: on the contact arc not even 0 N is held (the normal
    points down); on the free approach no contact force acts, the weight alone is too much."""
    piece = Piece(case1_task, gravity=9.81)
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())
    text = str(caught.value)
    assert text.startswith("the torque limits cannot hold the path at s = ")
    assert text.endswith("even at rest: 1 N is asked, and not even 0 N can be held there (the robot's weight alone "
                         "exceeds the limits); lower the normal force or raise the torque limits")
    approach = np.linspace(0.0, piece.s1, 11)
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows(approach))
    text = str(caught.value)
    assert text.startswith("the torque limits cannot hold the path at s = ")
    assert text.endswith("even at rest: no contact force acts there: the robot's own weight alone needs more torque "
                         "than the limits give; raise the torque limits")
    s = float(text.split("at s = ")[1].split(" m")[0])
    assert 0.0 <= s <= piece.s1
