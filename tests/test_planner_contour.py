"""plan_contour's own steps, each against the number it must give: a contact's force ramp ([contact] ramp).

Fast (no plan, or SIGMA on few gridpoints): in the mutation-testing subset (docs/development.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from toppra_contact import TaskError, load_task
from toppra_contact.constraints.forces import ForceTable
from toppra_contact.planning import planner

from .conftest import SIGMA

#: Case 1's contact piece, 0.5 m of arc (any length serves: the ramp is a fraction of it).
LENGTH = 0.5


def _ramp(task, ramp: float, k: int = 0, force: ForceTable | None = None):
    contact = dataclasses.replace(task.contacts[k], ramp=ramp, **({"normal_force": force} if force else {}))
    return planner._ramped(task, k, contact, LENGTH)


def test_a_ramp_rises_over_its_length_and_falls_over_the_last():
    """[contact] ramp = d over a curve of length L: the force rises linearly from 0 over the first d / L of
    the curve and falls back over the last (constraints/forces.ramped). 1 N with d = L / 4: knots 0, 1/4,
    3/4, 1 with 0, 1, 1, 0 N; d = L / 2, the most allowed: one peak at 1/2. No ramp: the force as given."""
    task = load_task(SIGMA / "case1.toml")
    assert _ramp(task, 0.0) is task.contacts[0].normal_force
    quarter = _ramp(task, LENGTH / 4.0)
    np.testing.assert_array_equal(quarter.fractions, [0.0, 0.25, 0.75, 1.0])
    np.testing.assert_array_equal(quarter.newtons, [0.0, 1.0, 1.0, 0.0])
    half = _ramp(task, 0.5 * LENGTH)
    np.testing.assert_array_equal(half.fractions, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(half.newtons, [0.0, 1.0, 0.0])


def test_a_ramp_longer_than_half_the_curve_names_the_contact_and_the_most_allowed():
    """Beyond L / 2 the force could not rise and fall within the curve: a TaskError naming the task's file,
    the contact ([contact] for the only one, [[contact_segment]] k for the k-th of several), the ramp, the
    curve's length and the most allowed, L / 2. A task without a file is "task"."""
    task = load_task(SIGMA / "case1.toml")
    with pytest.raises(TaskError) as caught:
        _ramp(task, 0.3)
    assert str(caught.value) == (
        f"{task.source}: [contact] ramp = 0.3 m is longer than half the contact curve, which is 0.5 m long (arc "
        "length): give at most 0.25 m, the force must rise and fall within the curve"
    )
    two = load_task(SIGMA / "two_circles.toml")
    with pytest.raises(TaskError, match=r"two_circles\.toml: \[\[contact_segment\]\] 2 ramp = 0\.3 m is longer"):
        _ramp(two, 0.3, k=1)
    with pytest.raises(TaskError, match=r"^task: \[contact\] ramp = 0\.3 m is longer"):
        _ramp(dataclasses.replace(task, source=None), 0.3)


def test_a_knot_inside_a_ramp_is_refused_with_the_contact_named():
    """A force table with a knot at 1/10 of the curve and a ramp over its first fifth: the ramp would
    override the knot, and the error says so with the contact and the ramp named."""
    task = load_task(SIGMA / "case1.toml")
    table = ForceTable(np.array([0.0, 0.1, 1.0]), np.array([1.0, 2.0, 1.0]))
    with pytest.raises(TaskError) as caught:
        _ramp(task, 0.2 * LENGTH, force=table)
    text = str(caught.value)
    assert text.startswith(f"{task.source}: [contact] ramp = 0.1 m: the force table has knot(s) at fraction(s) [0.1]")
