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

import numpy as np
import pytest

from toppra_contact import Cylinder, JointPath, contour_path
from toppra_contact.exceptions import DynamicsError
from toppra_contact.planning import feasibility, planner


def _entry_along_the_axis(case1_task, d: float):
    """The SIGMA path onto the line y = z = 0 of that cylinder, from (0.2, 0, 0) to (0.6, 0, 0)."""
    surface = Cylinder([0.0, -d, 0.5], [1.0, 0.0, 0.0], math.hypot(d, 0.5))
    path = contour_path(surface, [0.0, 0.5, 0.0], [0.2, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.5, 0.0], "line")
    joint = JointPath(case1_task.load_robot(), path)
    return joint, planner._transitions(joint, path)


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
