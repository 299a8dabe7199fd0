"""The continuation of Q(s) (robot/continuation.py): a joint path that jumps between two nodes is reported,
one that bends smoothly is followed on the planned nodes.

:func:`~toppra_contact.robot.continuation.follow` predicts each node from the previous one to second order
and refines a step whose Newton correction exceeds MAX_CORRECTION (0.05 rad), down to MIN_NODE_SPACING,
where it reports the s. Here the solutions are given in closed form (a stand-in for the inverse kinematics
on SIGMA's two prismatic joints, whose configuration space is a vector space), so each correction is known:
a branch switch of 0.1 rad at s = 0.5 must be named there; a jump of 0.04 rad, or a cubic whose third-order
term the prediction misses by 240 ds^3 = 0.03 rad a node, stays below the threshold and keeps the planned
nodes (each well away from 0.05: no tie).

The quintic guesses (:func:`~toppra_contact.robot.continuation.quintic_guess`, built in power form) are
scipy's quintic Hermite (``BPoly.from_derivatives``) to rounding, with a sixth-order error on a closed-form
path, and take each interval's one-sided values: right-hand limits at its start, left-hand at its end.
The table of solved samples keeps them sorted, whatever order they come in, in arrays of its own.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import BPoly

from toppra_contact import KinematicsError
from toppra_contact.robot.continuation import NODE_SPACING, SampleTable, follow, plan_nodes, quintic_guess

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


def _hermite_tables(s, q, B, Bbar, B_left=None):
    """Right- and left-hand tables of samples (q, B, Bbar) at s; ``B_left`` differs from B at breakpoints."""
    right, left = SampleTable(q.shape[1]), SampleTable(q.shape[1])
    J = np.zeros((s.size, 3, q.shape[1]))
    right.add(s, (q, B, Bbar, J))
    left.add(s, (q, B if B_left is None else B_left, Bbar, J))
    return right, left


def _smooth(s):
    """Q = (sin 3s, e^s cos s): values and two derivatives in closed form."""
    q = np.stack([np.sin(3 * s), np.exp(s) * np.cos(s)], axis=1)
    B = np.stack([3 * np.cos(3 * s), np.exp(s) * (np.cos(s) - np.sin(s))], axis=1)
    Bbar = np.stack([-9 * np.sin(3 * s), -2 * np.exp(s) * np.sin(s)], axis=1)
    return q, B, Bbar


def test_the_quintic_guess_is_scipys_quintic_hermite_and_its_error_falls_as_h_to_the_sixth():
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 1.0, 2001)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 30)]))  # uneven spacing
    q, B, Bbar = _smooth(s)
    guess = quintic_guess(*_hermite_tables(s, q, B, Bbar))
    reference = BPoly.from_derivatives(s, np.stack([q, B, Bbar], axis=1))  # scipy's, in Bernstein form
    assert np.abs(guess(x) - reference(x)).max() < 1e-13
    for order, value in enumerate((q, B, Bbar)):  # the Hermite data at every node
        assert np.allclose(guess(s, order), value, rtol=0.0, atol=1e-9)
    errors = []
    for n in (10, 20):  # even spacing h = 1/n
        s = np.linspace(0.0, 1.0, n + 1)
        guess = quintic_guess(*_hermite_tables(s, *_smooth(s)))
        errors.append(np.abs(guess(x) - _smooth(x)[0]).max())
    assert 5.5 < np.log2(errors[0] / errors[1]) < 6.5  # sixth order: 2^6 = 64 times smaller for h / 2


def test_the_quintic_guess_starts_each_interval_from_the_right_hand_limits_and_ends_on_the_left_hand_ones():
    s = np.array([0.0, 0.5, 1.0])  # a breakpoint at 0.5 where B jumps
    q = np.zeros((3, 1))
    B, B_left, Bbar = np.array([[1.0], [-1.0], [0.0]]), np.array([[1.0], [2.0], [0.0]]), np.zeros((3, 1))
    guess = quintic_guess(*_hermite_tables(s, q, B, Bbar, B_left))
    assert guess(0.5 - 1e-9, 1)[0] == pytest.approx(2.0, abs=1e-6)  # the left-hand limit, ending [0, 0.5]
    assert guess(0.5, 1)[0] == pytest.approx(-1.0, abs=1e-12)  # the right-hand one, starting [0.5, 1]


def test_a_sample_table_keeps_its_samples_sorted_and_its_own_whatever_order_they_come_in():
    table = SampleTable(1, tangents=True)
    q, B = np.array([[1.0], [2.0], [3.0]]), np.array([[10.0], [20.0], [30.0]])
    table.add(np.array([0.1, 0.2, 0.3]), (q, B))  # into an empty table, sorted
    q[:] = -1.0  # the caller's arrays are not the table's
    table.add(np.array([0.25, 0.05]), (np.array([[2.5], [0.5]]), np.array([[25.0], [5.0]])))  # unsorted, merged
    assert table.s.tolist() == [0.05, 0.1, 0.2, 0.25, 0.3]
    assert table.values[0][:, 0].tolist() == [0.5, 1.0, 2.0, 2.5, 3.0]
    assert table.values[1][:, 0].tolist() == [5.0, 10.0, 20.0, 25.0, 30.0]
    index, found = table.find(np.array([0.2, 0.15]))
    assert found.tolist() == [True, False] and table.values[0][index[0], 0] == 2.0
    fresh = SampleTable(1, tangents=True)
    fresh.add(np.array([0.3, 0.1]), (np.array([[3.0], [1.0]]), np.array([[30.0], [10.0]])))  # unsorted, into empty
    assert fresh.s.tolist() == [0.1, 0.3] and fresh.values[0][:, 0].tolist() == [1.0, 3.0]
