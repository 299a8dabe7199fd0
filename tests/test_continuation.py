"""The continuation of Q(s) (robot/continuation.py): a joint path that jumps between two nodes is reported,
one that bends smoothly is followed on the planned nodes.

:func:`~toppra_contact.robot.continuation.follow` predicts each node from the previous one to second order
and refines a step whose Newton correction exceeds MAX_CORRECTION (0.05 rad), down to MIN_NODE_SPACING,
where it reports the s. Here the solutions are given in closed form (a stand-in for the inverse kinematics
on SIGMA's two prismatic joints, whose configuration space is a vector space), so each correction is known:
a branch switch of 0.1 rad at s = 0.5 must be named there; a jump of 0.04 rad, or a cubic whose third-order
term the prediction misses by 240 ds^3 = 0.03 rad a node, stays below the threshold and keeps the planned
nodes (each well away from 0.05: no tie).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import KinematicsError
from toppra_contact.robot.continuation import NODE_SPACING, follow, plan_nodes

from .conftest import SIGMA


class ClosedFormIK:
    """Q(s) = (s, y(s)) with y, y', y'' given: ``point`` returns them whatever the guess (as Newton would)."""

    def __init__(self, y) -> None:
        self.model = pin.buildModelFromUrdf(str(SIGMA / "sigma.urdf"))
        self.y = y

    def point(self, s, guess, p, R, d1, d2):
        y, dy, ddy = self.y(s)
        return np.array([s, y]), np.array([1.0, dy]), np.array([0.0, ddy]), np.zeros((3, 2))


def _follow(y):
    planned, _ = plan_nodes(np.array([0.0, 1.0]))
    zeros = np.zeros((planned.size, 3))
    targets = (zeros, None, zeros, zeros)
    one = lambda s: (np.zeros(3), None, np.zeros(3), np.zeros(3))  # noqa: E731
    nodes = follow(ClosedFormIK(y), np.array([0.0, 0.0]), planned, targets, planned.size, one)
    return planned, nodes


def test_a_branch_switch_of_a_tenth_of_a_radian_is_named_where_it_happens():
    with pytest.raises(KinematicsError, match=r"^at s = 0\.5 m the joint path turns too fast to follow \(a joint "
                       r"moves 0\.1 rad off its prediction within \S+ m\)") as err:
        _follow(lambda s: (0.0 if s < 0.5 else 0.1, 0.0, 0.0))
    within = float(str(err.value).split("within ")[1].split(" m")[0])
    assert within <= 1e-6  # refined down to the finest step (MIN_NODE_SPACING, 1e-6 m) before it is reported


@pytest.mark.parametrize("y", [
    lambda s: (0.0 if s < 0.5 else 0.04, 0.0, 0.0),  # a jump below the threshold
    lambda s: (240.0 * s**3, 720.0 * s**2, 1440.0 * s),  # missed by 240 ds^3 = 0.03 rad per node
], ids=["jump 0.04 rad", "cubic"])
def test_corrections_below_the_threshold_keep_the_planned_nodes(y):
    planned, nodes = _follow(y)
    assert planned.size == int(1.0 / NODE_SPACING) + 1
    assert [node[0] for node in nodes] == planned.tolist()
    s = np.array([node[0] for node in nodes])
    assert np.array([node[1][0][1] for node in nodes]) == pytest.approx([y(x)[0] for x in s], abs=0)
