"""``feasibility.check_holdable`` on SIGMA's contact pieces: a margin that dips to zero between samples, and a
tool that can be held at rest but cannot set off or stop, with the joint that leaves no room named.

tests/test_feasibility.py's closed forms (M = I, J = I, the box |T_i| <= 1): holding f at rest leaves
1 - f / (|u_x| + |u_y|) of the range, zero at a quarter turn for f = 1 N; setting off (sdd >= 0) or
stopping (sdd <= 0) is possible only while 1 + sign f n_i sgn(u_i) > 0 for each joint i. Direct calls,
no plan: written for the mutants of ``check_holdable`` (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from toppra_contact import Cylinder
from toppra_contact.exceptions import DynamicsError
from toppra_contact.planning import feasibility

from .conftest import named_point, replace_task
from .test_feasibility import CENTER, OFF_CENTER, Piece, _at_120, _on_off_center, _reversed


def _error(piece: Piece) -> str:
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())
    return str(caught.value)


@pytest.mark.parametrize("gridpoints", [41, 60])
def test_a_zero_margin_between_samples_is_found_and_named(case1_task, gridpoints):
    """1 N on Case 1's arc the long way round (cw): at theta = -pi/2 the margin is exactly 0 (|u_x| + |u_y| = 1),
    but no sample falls there, and every sample's margin is positive: the search between samples finds the
    point, the first of the arc's quarter turns, p = (0, 1, 0), at the arc length from the entry."""
    piece = Piece(replace_task(case1_task, direction="cw"), gridpoints=gridpoints)
    assert piece.rows().rest_margin().min() > 1e-6  # the samples alone would pass it
    text = _error(piece)
    assert text.startswith("the path is not traversable at s = ")
    assert ("m: the torque limits hold the tool there only at rest, so the speed limit is zero (1 N is asked, "
            "at most 1 N can be held there at rest); lower the normal force or raise the torque limits") in text
    np.testing.assert_allclose(named_point(text), [0.0, 1.0, 0.0], atol=1e-6)
    p1 = piece.frame(piece.s1)[0] - CENTER
    arc = 0.5 * (math.atan2(p1[1], p1[0]) + math.pi / 2.0)  # radius x angle, cw from the entry to -pi/2
    s = float(text.split("at s = ")[1].split(" m")[0])
    assert s == pytest.approx(piece.s1 + arc, abs=2e-6)  # printed to 6 digits


def test_a_margin_just_above_zero_everywhere_passes(case1_task):
    """0.999 N on the same arc: 1e-3 of the range left at the quarter turns, nothing to refuse."""
    piece = Piece(replace_task(case1_task, direction="cw", normal_force=0.999), gridpoints=41)
    feasibility.check_holdable(piece.constraint, piece.joint, piece.rows())


def test_a_tool_held_at_the_entry_but_unable_to_set_off_names_the_joint(case1_task):
    """1.05 N at Case 1's entry: held (at most 1.226 N) but setting off needs f < 1 / |n_y| = 1.036 N: joint y's
    torque is at its limit at sdd = 0 and grows with sdd."""
    piece = Piece(replace_task(case1_task, normal_force=1.05))
    text = _error(piece)
    assert text.startswith(f"the tool cannot set off forwards from rest at s = {piece.s1:.6g} m, p = [")
    np.testing.assert_allclose(named_point(text), piece.frame(piece.s1)[0], atol=1e-6)
    assert text.endswith("m: holding it there takes joint 'y' to its torque limit, with none left to accelerate; "
                         "lower the normal force or the friction, raise the torque limits, or make the path tangent "
                         "to the surface there (approach = 'quadratic') so that the tool need not stop")


def test_a_tool_held_at_the_exit_but_unable_to_stop_names_the_joint(case1_task):
    """The reversed arc ends at Case 1's entry point: 1.05 N is held there but stopping (sdd <= 0) needs the same
    f < 1.036 N, from the left (the end of the contact piece)."""
    piece = Piece(replace_task(_reversed(case1_task), normal_force=1.05))
    text = _error(piece)
    assert text.startswith(f"the tool cannot come to rest at s = {piece.s2:.6g} m, p = [")
    np.testing.assert_allclose(named_point(text), piece.frame(piece.s2, "left")[0], atol=1e-6)
    assert "takes joint 'y' to its torque limit, with none left to decelerate; " in text


def test_the_joint_named_is_the_one_whose_room_ends_first(case1_task):
    """An arc cw from 150 to 130 degrees on tests/test_feasibility.py's off-centre unit circle: at its start
    n = (-0.866, 0.5), so with 1.2 N (held: at most 1.366 N there, more further on) setting off takes joint x,
    not y, to its limit (1 - 0.866 f < 0 < 1 + 0.5 f); stopping at 130 degrees is possible (1 - 0.766 f > 0)."""
    start, end = math.radians(150.0), math.radians(130.0)
    task = replace_task(case1_task, surface=Cylinder(OFF_CENTER, [0, 0, 1], 1.0), start=_on_off_center(start, 1.3), entry=_on_off_center(start),
        exit=_on_off_center(end), end=_on_off_center(end, 1.3), normal_force=1.2, direction="cw", approach="line")
    piece = Piece(task)
    text = _error(piece)
    assert text.startswith(f"the tool cannot set off forwards from rest at s = {piece.s1:.6g} m, p = [")
    assert "takes joint 'x' to its torque limit, with none left to accelerate" in text
    np.testing.assert_allclose(named_point(text), _on_off_center(start), atol=1e-6)


def test_the_point_that_cannot_be_left_is_printed_with_no_minus_zero(case1_task):
    """1.2 N from 120 degrees on the off-centre circle (tests/test_feasibility.py): held (at most 1.366 N) but
    setting off needs f < 1 / |n_y| = 1.155 N; the entry's x of -8.7e-10 m is printed as 0.0."""
    piece = Piece(_at_120(case1_task, 1.2))
    text = _error(piece)
    assert text.startswith(
        f"the tool cannot set off forwards from rest at s = 0.3 m, p = [0.0, {math.sqrt(3.0) / 2.0:.6f}, 0.0] m: "
        "holding it there takes joint 'y' to its torque limit")
