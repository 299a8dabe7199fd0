"""``feasibility.check_entries``: assumption A5 at every entry, A(q) = D J M^-1 J^T D^T > 1e-10 |D|^2 |J M^-1 J^T|.

SIGMA's slides move the tool in the plane z = 0 with M = I and J = I there (no z row): for a surface normal
n (|n| = 1) A / (|D|^2 |J M^-1 J^T|) is |n_xy|^2, the square of the normal's in-plane part. A cylinder
about the x axis through (0, -d, 0.5) with radius sqrt(d^2 + 0.25) touches the plane along y = 0 with
the in-plane part d / r there (tests/test_errors.py's A5 case is d = 0): d = 1e-5 gives 4e-10 of the
scale (A5 holds), d = 2e-6 gives 1.6e-11 (it does not). Direct calls, no plan: written for the mutants
of ``check_entries`` (docs/development.md, "Mutation testing").
"""

from __future__ import annotations

import math

import pinocchio as pin
import pytest

from toppra_contact import Cylinder, JointPath, contour_path
from toppra_contact.exceptions import DynamicsError
from toppra_contact.planning import feasibility, planner


def _entry_along_the_axis(case1_task, d: float, height: float = 0.5, entry_x: float = 0.2, mass: float = 1.0):
    """The SIGMA path onto the line y = z = 0 of that cylinder (its axis ``height`` above the plane), from
    (entry_x, 0, 0) to (0.6, 0, 0); the slide's mass ``mass`` (M = mass I: J M^-1 J^T = I / mass)."""
    surface = Cylinder([0.0, -d, height], [1.0, 0.0, 0.0], math.hypot(d, height))
    path = contour_path(surface, [0.0, 0.5, 0.0], [entry_x, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.5, 0.0], "line")
    robot = case1_task.load_robot()
    if mass != 1.0:
        slide = robot.model.getJointId("y")
        inertia = robot.model.inertias[slide]
        robot.model.inertias[slide] = pin.Inertia(mass, inertia.lever, inertia.inertia * mass)
        robot.data = robot.model.createData()
    joint = JointPath(robot, path)
    return joint, planner._transitions(joint, path)


def _ratio_d(ratio: float, height: float = 0.5) -> float:
    """d for which |n_xy|^2 = (d / r)^2 is ``ratio``."""
    return height * math.sqrt(ratio / (1.0 - ratio))


@pytest.mark.parametrize("ratio, holds", [(1.2e-10, True), (7e-11, False)])
@pytest.mark.parametrize("height, mass", [(0.5, 1.0), (0.5, 4.0), (1.5, 1.0)], ids=["r 0.5", "mass 4", "r 1.5"])
def test_the_threshold_is_1e_10_of_the_scale(case1_task, ratio, holds, height, mass):
    """Just above and below 1e-10 of |D|^2 |J M^-1 J^T|: with |D| = 2 r = 1 or 3, and with M = 4 I (the scale
    is the 2-norm of J M^-1 J^T, 1 / mass, the gain D J M^-1 J^T D^T shrinking with it)."""
    joint, transitions = _entry_along_the_axis(case1_task, _ratio_d(ratio, height), height, mass=mass)
    if holds:
        feasibility.check_entries(joint, transitions)
    else:
        with pytest.raises(DynamicsError, match="violates assumption A5"):
            feasibility.check_entries(joint, transitions)


def test_the_entry_is_named_to_the_micrometre(case1_task):
    joint, transitions = _entry_along_the_axis(case1_task, 0.0, entry_x=0.21234567)
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_entries(joint, transitions)
    assert str(caught.value).startswith(
        f"at the entry s = {math.hypot(0.21234567, 0.5):.6g} m, p = [0.212346, 0.0, 0.0] m, A(q) = ")


@pytest.mark.parametrize("d", [1e-5, 1e-3, 0.3])
def test_an_entry_whose_normal_the_robot_can_move_along_passes(case1_task, d):
    """The entry and the exit given, as the planner gives them: only the entry is checked (from the exit on the
    path is free: there is no surface to check it against)."""
    joint, transitions = _entry_along_the_axis(case1_task, d)
    assert [tr.s for tr in transitions] == pytest.approx([math.hypot(0.2, 0.5), math.hypot(0.2, 0.5) + 0.4])
    feasibility.check_entries(joint, transitions)


@pytest.mark.parametrize("d", [0.0, 2e-6])
def test_an_entry_whose_normal_the_robot_cannot_move_along_violates_a5(case1_task, d):
    """The message names the entry's s (|(0.2, -0.5)| = 0.538516 m from the start), p and A(q): |D|^2 (d / r)^2
    with D the gradient 2 (p - c) of the cylinder's implicit form, |D| = 2 r."""
    joint, transitions = _entry_along_the_axis(case1_task, d)
    with pytest.raises(DynamicsError) as caught:
        feasibility.check_entries(joint, transitions)
    text = str(caught.value)
    gain = float(text.split("A(q) = D J M^-1 J^T D^T = ")[1].split(" ")[0])
    assert gain == pytest.approx(4.0 * d**2, rel=2e-3, abs=1e-20)  # |D|^2 (d / r)^2, |D| = 2 r; printed to 3 digits
    assert text.startswith("at the entry s = 0.538516 m, p = [0.2, 0.0, 0.0] m, A(q) = D J M^-1 J^T D^T = ")
    assert text.endswith(" violates assumption A5: the robot cannot move its contact point along the surface normal "
                         "there; choose another entry point or surface")
