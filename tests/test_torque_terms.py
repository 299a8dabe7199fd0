"""constraints/terms.py: the terms of (4.10) at samples and on a grid, against SIGMA's closed forms.

SIGMA (5.1) has M = I and F = 0; stood on its side here (gravity -9.81 m/s^2 along y, so that g
enters a joint), its torques are T = B u + Bbar x + g - w f with g = (0, 9.81) N (the slide's 1 kg),
and w = J^T (n - mu t) = (n - mu t)_xy with J = [I; 0]: the normal n of Case 1's circle and the unit
tangent t on the arc, 0 on the lines. A grid's terms are the starts of the intervals (right-hand
limits), s_N and the interval ends at breakpoints (left-hand limits), in that order.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import JointPath, load_task
from toppra_contact.constraints.forces import ContactLaw, ForceBand, ForceTable
from toppra_contact.constraints.terms import ContactTerms, GridTerms, _grid_indices, contact_terms
from toppra_contact.geometry.path import ContactCurve, multi_contour_path

from .conftest import SIGMA

G = 9.81


@pytest.fixture(scope="module")
def on_its_side() -> tuple[JointPath, object]:
    """Case 1's joint path on a SIGMA with gravity along -y (set before any RNEA: its pool copies the model)."""
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    robot.model.gravity = pin.Motion(np.array([0.0, -G, 0.0]), np.zeros(3))
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    path = JointPath(robot, multi_contour_path(task.start, curves, task.end, task.approach), robot.q_reference)
    return path, task.surface


def _expected(path: JointPath, surface, s: np.ndarray, side, mu: float, force) -> tuple[np.ndarray, ...]:
    """B, Bbar, g and w = n - mu t (0 off the arc) from the Cartesian path, one-sided as ``side`` says."""
    cartesian = path.cartesian
    sides = np.broadcast_to(np.asarray(side == "left") if isinstance(side, str) else side, s.shape)
    p, dp, ddp = (np.array([cartesian.evaluate(np.array([x]), k, "left" if left else "right")[0]
                            for x, left in zip(s, sides)]) for k in range(3))
    contact = np.array([cartesian.in_contact(np.array([x]), "left" if left else "right")[0] for x, left in zip(s, sides)])
    n = (p - surface.center) / surface.radius
    t = dp / np.linalg.norm(dp, axis=1, keepdims=True)
    w = np.where(contact[:, None], n - mu * t, 0.0)[:, :2]
    f = np.where(contact, force(s), 0.0)
    return dp[:, :2], ddp[:, :2], np.tile([0.0, G], (s.size, 1)), w, f


@pytest.mark.parametrize("side", ["right", "left", "mixed"])
def test_the_terms_at_samples_are_sigmas_closed_form_with_gravity_and_friction(on_its_side, side) -> None:
    path, surface = on_its_side
    cartesian = path.cartesian
    _, s1, s2, sf = cartesian.breakpoints
    table = ForceTable(np.array([0.0, 0.5, 1.0]), np.array([1.0, 3.0, 2.0]))
    law = ContactLaw.along(table, s1, s2, friction=0.5)
    s = np.array([0.25 * s1, s1, 0.5 * (s1 + s2), s1 + 0.9 * (s2 - s1), s2, 0.5 * (s2 + sf)])
    sides = np.array([False, True, False, True, False, True]) if side == "mixed" else side
    samples = path.evaluate(s, "right") if side == "right" else path.evaluate(s, "left")
    if side == "mixed":
        right, left = path.evaluate(s, "right"), path.evaluate(s, "left")
        pick = sides[:, None]
        samples = type(right)(s, np.where(pick, left.q, right.q), np.where(pick, left.B, right.B),
                              np.where(pick, left.Bbar, right.Bbar), np.where(pick[:, :, None], left.J, right.J))
    terms = contact_terms(path, [law], samples, sides)
    B, Bbar, g, w, f = _expected(path, surface, s, sides, 0.5, law.force)
    np.testing.assert_allclose(terms.a, B, atol=1e-9)
    np.testing.assert_allclose(terms.b, Bbar, atol=1e-7)
    np.testing.assert_allclose(terms.g, g, atol=1e-12)
    np.testing.assert_allclose(terms.w, w, atol=1e-9)
    np.testing.assert_allclose(terms.f_lo, f, atol=1e-12)
    np.testing.assert_array_equal(terms.f_hi, terms.f_lo)
    contact = np.abs(f) > 0
    # s1 in contact from the right, s2 from the left; mixed takes s1 from the left and s2 from the right
    assert contact.sum() == {"right": 3, "left": 3, "mixed": 2}[side]


def test_a_band_gives_both_ends(on_its_side) -> None:
    path, _ = on_its_side
    _, s1, s2, _ = path.cartesian.breakpoints
    law = ContactLaw.along(ForceBand(ForceTable.constant(0.5), ForceTable.constant(4.0)), s1, s2)
    s = np.array([0.5 * s1, 0.5 * (s1 + s2)])
    terms = contact_terms(path, [law], path.evaluate(s, "right"), "right")
    assert terms.f_lo.tolist() == [0.0, 0.5] and terms.f_hi.tolist() == [0.0, 4.0]


def test_terms_stack_and_are_replaced_field_by_field() -> None:
    one = ContactTerms(*(np.full((2, 2), k) for k in range(4)), np.array([4.0, 4.0]), np.array([5.0, 5.0]))
    two = ContactTerms(*(np.full((1, 2), 10 + k) for k in range(4)), np.array([14.0]), np.array([15.0]))
    both = one.stack(two)
    assert [x.shape[0] for x in both.fields()] == [3] * 6
    assert [x[-1].tolist() for x in both.fields()] == [[10, 10], [11, 11], [12, 12], [13, 13], 14.0, 15.0]
    assert [x[0].tolist() for x in both.fields()] == [[0, 0], [1, 1], [2, 2], [3, 3], 4.0, 5.0]
    assert [x is y for x, y in zip(one.fields(), (one.a, one.b, one.g, one.w, one.f_lo, one.f_hi))] == [True] * 6
    one.replace(np.array([1]), two)
    assert [x[1].tolist() for x in one.fields()] == [[10, 10], [11, 11], [12, 12], [13, 13], 14.0, 15.0]
    assert [x[0].tolist() for x in one.fields()] == [[0, 0], [1, 1], [2, 2], [3, 3], 4.0, 5.0]


def test_grid_indices_find_the_gridpoints_equal_to_values() -> None:
    grid = np.array([0.0, 1.0, 2.0, 3.0])
    assert _grid_indices(grid, np.array([-1.0, 1.0, 2.5, 3.0, 5.0])).tolist() == [1, 3]
    assert _grid_indices(grid, np.array([0.0])).tolist() == [0]
    for empty in (_grid_indices(grid, np.empty(0)), _grid_indices(np.empty(0), np.array([1.0]))):
        assert empty.shape == (0,) and empty.dtype.kind == "i"
    assert grid[_grid_indices(grid, np.array([3.0 + 1e-12]))].size == 0


def test_a_grids_terms_are_the_interval_starts_then_left_hand_limits_at_breakpoints(on_its_side) -> None:
    """GridTerms.on_grid with terms that record what they were asked: s in f_lo, the side (True: left) in f_hi, q in g."""
    path, _ = on_its_side
    breaks = path.cartesian.breakpoints
    grid = np.union1d(np.linspace(breaks[0], breaks[-1], 12), breaks)
    n = grid.size - 1
    inner_points = np.flatnonzero(np.isin(grid[1:-1], breaks))  # the entry and exit: interval i ends at s_i+1
    assert inner_points.size == 2

    def record(samples, sides):
        zero = np.zeros_like(samples.q)
        return ContactTerms(samples.B, samples.Bbar, samples.q, zero, samples.s.copy(), np.asarray(sides, dtype=float))

    kinks = np.array([grid[3], grid[5] + 1e-3, grid[7]])
    terms = GridTerms.on_grid(path, grid, kinks, record)
    assert terms.gridpoints is grid
    assert terms.inner.tolist() == inner_points.tolist()
    assert terms.kinks.tolist() == [3, 7]
    m = n + 1 + inner_points.size
    assert terms.samples.f_lo.shape == (m,)
    np.testing.assert_array_equal(terms.samples.f_lo, np.concatenate([grid, grid[1:-1][inner_points]]))
    np.testing.assert_array_equal(terms.samples.f_hi, [0.0] * n + [1.0] * (1 + inner_points.size))
    right, left = path.evaluate(grid, "right"), path.evaluate(grid, "left")
    start = terms.start
    np.testing.assert_array_equal(start.f_lo, grid)
    np.testing.assert_allclose(start.a[:-1], right.B[:-1], atol=1e-12)
    np.testing.assert_allclose(start.a[-1], left.B[-1], atol=1e-12)
    np.testing.assert_array_equal(terms.left.f_lo, grid[1:-1][inner_points])
    np.testing.assert_allclose(terms.left.a, left.B[1:-1][inner_points], atol=1e-12)
    end = terms.end
    np.testing.assert_array_equal(end.f_lo, grid[1:])
    np.testing.assert_array_equal(end.f_hi, [1.0 if i in inner_points or i == n - 1 else 0.0 for i in range(n)])
    np.testing.assert_allclose(end.a, np.where(np.isin(np.arange(n), inner_points)[:, None], left.B[1:], right.B[1:]),
                               atol=1e-12)
    # the ends are copies: the samples' starts stay right-hand limits
    assert not np.shares_memory(end.a, terms.samples.a)
    np.testing.assert_array_equal(terms.samples.f_hi[1:n], 0.0)
    # B jumps at the entry (a line meets the circle at an angle): the two sides differ there
    k = inner_points[0] + 1
    assert np.linalg.norm(right.B[k] - left.B[k]) > 0.1


def test_a_breakpoint_at_the_last_interior_gridpoint_is_an_inner_one(on_its_side) -> None:
    """The grid 0, s1, (s1 + s2) / 2, s2, sf: the intervals 0 and 2 end at breakpoints, the second of them at s_N-1."""
    path, _ = on_its_side
    _, s1, s2, sf = path.cartesian.breakpoints
    grid = np.array([0.0, s1, 0.5 * (s1 + s2), s2, sf])

    def record(samples, sides):
        zero = np.zeros_like(samples.q)
        return ContactTerms(samples.B, samples.Bbar, samples.q, zero, samples.s.copy(), np.asarray(sides, dtype=float))

    terms = GridTerms.on_grid(path, grid, np.empty(0), record)
    assert terms.inner.tolist() == [0, 2] and terms.kinks.size == 0
    assert GridTerms.on_grid(path, grid, grid[2:4], record).kinks.tolist() == [2, 3]  # gridpoint indices
    np.testing.assert_array_equal(terms.left.f_lo, [s1, s2])
    np.testing.assert_array_equal(terms.end.f_lo, grid[1:])
