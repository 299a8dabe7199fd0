"""constraints/process.py: what tests/test_process_caps.py leaves to the objects themselves.

toppra's text form of the caps, the task-file key a tool-speed overflow names (the constraint
built inside the test, where a mutant of its constructor is switched on), a path whose speed
jumps at a breakpoint (|P'| = 2 left of s = 1, 1 right of it: the package's own paths are
unit-speed, so the two sides agree there), and the surfaces a touch-down guards (each once).
The path is a stub written here, free throughout: P(s) = (2s, 0, 0) up to s = 1, (1 + s, 0, 0) after.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact.constraints.process import (
    ToolSpeed, ToolSpeedConstraint, Touchdown, TouchdownConstraint, process_constraints,
)
from toppra_contact.exceptions import SolverError


class KinkedLine:
    """A free path along x with speed 2 before s = 1 and 1 after (P(s) = (2s, 0, 0), then (1 + s, 0, 0))."""

    surfaces = [None, None]

    def evaluate(self, s, order: int = 0, side: str = "right") -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1)
        first = (s < 1.0) | ((s == 1.0) & (side == "left"))
        out = np.zeros((s.size, 3))
        if order == 0:
            out[:, 0] = np.where(first, 2.0 * s, 1.0 + s)
        elif order == 1:
            out[:, 0] = np.where(first, 2.0, 1.0)
        return out

    def in_contact(self, s, side: str = "right") -> np.ndarray:
        return np.zeros(np.size(s), dtype=bool)


def test_the_caps_text_form_is_toppras_with_the_limit() -> None:
    """repr (toppra's Constraint.__repr__): the type, the interpolation scheme and the limit."""
    text = repr(ToolSpeedConstraint(ToolSpeed(contact=0.25, free=None)))
    assert "Type: ConstraintType.CanonicalLinear" in text and "Discretization Scheme: DiscretizationType.Interpolation" in text
    assert "Tool speed limit: ToolSpeed(contact=0.25, free=None)" in text
    text = repr(TouchdownConstraint(Touchdown(speed=0.01, distance=0.002), []))
    assert "Touch-down limit: Touchdown(speed=0.01, distance=0.002)" in text


def test_the_tool_speed_gain_takes_the_side_it_is_asked_for() -> None:
    """|P'| / cap at s = 1: 2 / 0.5 from the left, 1 / 0.5 from the right."""
    constraint = ToolSpeedConstraint(ToolSpeed(contact=None, free=0.5))
    at = np.array([1.0])
    assert constraint.gain(KinkedLine(), at, "left").tolist() == [4.0]
    assert constraint.gain(KinkedLine(), at, "right").tolist() == [2.0]


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_tool_speed_below_floating_point_names_its_key() -> None:
    """A feed rate of 1e-300 m/s squares to an overflowing gain: the error names [limits] tool_speed."""
    constraint = ToolSpeedConstraint(ToolSpeed(contact=1e-300, free=1e-300))
    with pytest.raises(SolverError, match=r"\[limits\] tool_speed caps it below what floating point resolves"):
        constraint.compute_constraint_params(SimpleNamespace(cartesian=KinkedLine()), np.linspace(0.0, 2.0, 5))


def test_a_touchdown_guards_each_surface_once_in_order() -> None:
    """The path's contact surfaces, None for free pieces, a surface met twice kept once (by identity)."""
    a, b = object(), object()
    cartesian = SimpleNamespace(surfaces=[None, a, None, b, None, a, None])
    caps = process_constraints(None, Touchdown(speed=0.01, distance=0.002), cartesian)
    assert len(caps) == 1 and caps[0].surfaces == [a, b] and caps[0].surfaces[0] is a and caps[0].surfaces[1] is b
    tool, touch = process_constraints(ToolSpeed(0.1, 0.2), Touchdown(0.01, 0.002), cartesian)
    assert isinstance(tool, ToolSpeedConstraint) and tool.limit == ToolSpeed(0.1, 0.2)
    assert isinstance(touch, TouchdownConstraint) and touch.limit == Touchdown(0.01, 0.002)
    assert process_constraints(None, None, cartesian) == []
