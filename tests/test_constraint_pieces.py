"""Pieces of constraints/ that a plan cannot see, checked one by one against their documented values.

Input checks (a margin in (0, 1], a force band whose min stays below its max, a ``"urdf"`` limit the
model lacks), the Fourier-Motzkin rows' scale, the joint acceleration rows on SIGMA and the torque
terms on a fresh grid. Each expected value is written from the docstring or the task's geometry:
SIGMA has M = I, no gravity in its plane and J = [I; 0] (Section 5.1), so its joint accelerations
are its torques and a = B = P'(s).
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import ContactTorqueConstraint, JointPath, Robot, constant_force, load_task
from toppra_contact.constraints.elimination import eliminate_force
from toppra_contact.constraints.forces import ForceBand, ForceTable, ramped
from toppra_contact.constraints.limits import JointAccelerationConstraint, resolve_limit
from toppra_contact.constraints.margin import Margin
from toppra_contact.constraints.rows import rest_margin
from toppra_contact.constraints.terms import ContactTerms
from toppra_contact.constraints.third_order import DERIVATIVE, NODES
from toppra_contact.exceptions import TaskError
from toppra_contact.planning.planner import make_gridpoints

from .conftest import SIGMA


@pytest.mark.parametrize("value", [0.0, -0.5, 1.0 + 1e-9, 1.5, True, "0.8", None])
def test_a_margin_outside_0_to_1_or_not_a_number_is_refused(value: object) -> None:
    """docs/tasks.md, `margin`: a number in (0, 1] per kind (a bool is not a number there); the margin module says 0 < m_k <= 1."""
    with pytest.raises(TaskError, match=r"margin jerk = .* must be a number in \(0, 1\]"):
        Margin(jerk=value)  # type: ignore[arg-type]


@pytest.mark.parametrize("value", [1.0, 1, 0.8, 1e-6])
def test_a_margin_inside_0_to_1_is_kept(value: float) -> None:
    """Both ends' neighbours: 1 (the default, no margin) is allowed, 0 is not."""
    assert Margin(torque=value).torque == value


def test_a_force_band_whose_min_exceeds_its_max_at_a_knot_is_refused() -> None:
    """min 1 N everywhere, max 2 N at entry and exit but 0.5 N halfway: min > max at the max's inner knot only."""
    lower = ForceTable.constant(1.0)
    with pytest.raises(TaskError, match=r"force band min \[1.0, 1.0\] exceeds max \[2.0, 0.5, 2.0\] somewhere"):
        ForceBand(lower, ForceTable(np.array([0.0, 0.5, 1.0]), np.array([2.0, 0.5, 2.0])))
    with pytest.raises(TaskError, match="exceeds max"):  # min above max at a knot of the min's own table
        ForceBand(ForceTable(np.array([0.0, 0.25, 1.0]), np.array([0.5, 3.0, 0.5])), ForceTable.constant(2.0))
    band = ForceBand(lower, ForceTable(np.array([0.0, 0.5, 1.0]), np.array([2.0, 1.0, 2.0])))  # touching: allowed
    assert band.upper(0.5) == 1.0


def test_a_urdf_limit_the_model_lacks_names_the_kind() -> None:
    """SIGMA's URDF gives effort 1 and velocity 10 per axis; with the velocities zeroed, "urdf" must say "velocity"."""
    robot = Robot.from_urdf(SIGMA / "sigma.urdf", "tool")
    assert resolve_limit("urdf", robot, "velocity").tolist() == [10.0, 10.0]
    robot.model.velocityLimit[:] = 0.0
    with pytest.raises(TaskError, match="no positive velocity limit"):
        resolve_limit("urdf", robot, "velocity")
    robot.model.effortLimit[:] = 0.0
    with pytest.raises(TaskError, match="no positive effort limit"):
        resolve_limit("urdf", robot, "torque")


def test_eliminated_rows_are_divided_by_the_larger_coefficient_of_f() -> None:
    r"""Two joints, T = a u + b x + g - w f, the force in [f_lo, f_hi], box |T_i| <= 1 (docstring of eliminate_force).

    Written out by hand: the pair (f <= f_hi, T_i inside its box) is the torque at f_hi, and the
    pair of joints 1 and 2 is w_2-weighted row 1 plus w_1-weighted row 2, f cancelled; each is
    divided by the larger weight (max(1, |w_i|) with the band, max(|w_1|, |w_2|) between joints).
    w = (0.5, 0.25) makes every divisor other than 1 and below it: 0.5 for the joint pair.
    The columns are in the order of the pairs (band, joint 1, joint 2) x (band, joint 1, joint 2), p != q.
    """
    a, b, g = np.array([[1.0, 2.0]]), np.array([[3.0, -1.0]]), np.array([[0.5, 0.25]])
    w = np.array([[0.5, 0.25]])
    f_lo, f_hi = np.array([0.2]), np.array([1.0])
    alpha, beta, gamma = eliminate_force(ContactTerms(a, b, g, w, f_lo, f_hi), np.array([[-1.0, 1.0], [-1.0, 1.0]]))
    # w > 0: T_i decreases with f, so T_i <= 1 bounds f from below and T_i >= -1 from above
    up = [(a[0, i], b[0, i], g[0, i] - 1.0, -w[0, i]) for i in range(2)]  # T_i - 1 <= 0, coefficient of f
    down = [(-a[0, i], -b[0, i], -1.0 - g[0, i], w[0, i]) for i in range(2)]  # -1 - T_i <= 0
    band_hi, band_lo = (0.0, 0.0, -f_hi[0], 1.0), (0.0, 0.0, f_lo[0], -1.0)
    above, below = [band_hi, down[0], down[1]], [band_lo, up[0], up[1]]

    def pair(p: tuple, q: tuple) -> np.ndarray:
        kp, kq = p[3], -q[3]
        return (kp * np.array(q[:3]) + kq * np.array(p[:3])) / max(kp, kq)

    expected = np.array([pair(above[p], below[q]) for p in range(3) for q in range(3) if p != q])
    np.testing.assert_allclose(np.stack([alpha[0], beta[0], gamma[0]], axis=1), expected, rtol=1e-15, atol=1e-15)
    # the joint pair, by hand: (0.25 (T_1 - 1) + 0.5 (-1 - T_2)) / 0.5, f cancelled
    joint_pair = (0.25 * np.array(up[0][:3]) + 0.5 * np.array(down[1][:3])) / 0.5
    assert any(np.allclose(row, joint_pair, rtol=0.0, atol=1e-15) for row in expected)


def test_joint_acceleration_rows_are_sigmas_torque_rows(case1_path: JointPath) -> None:
    """On SIGMA (M = I, no gravity, J = [I; 0]) q'' is the torque without contact force, so the default
    JointAccelerationConstraint's rows are ContactTorqueConstraint's with 0 N, midpoint control points included
    (their closed form: tests/test_constraint_rows.py)."""
    grid = make_gridpoints(case1_path.cartesian.breakpoints, 41)
    limit = np.array([2.0, 3.0])
    accel = JointAccelerationConstraint(limit).compute_constraint_params(case1_path, grid)
    torque = ContactTorqueConstraint(limit, constant_force(0.0)).compute_constraint_params(case1_path, grid)
    assert accel[0].shape == (grid.size, 3 * 2)  # start, end and midpoint blocks of both joints
    for mine, theirs in zip(accel[:5], torque[:5]):
        np.testing.assert_allclose(mine, theirs, rtol=0.0, atol=1e-12)


def test_grid_terms_of_a_fresh_constraint_are_sigmas_closed_form(case1_path: JointPath) -> None:
    """grid_terms before any solve: a = B = P'(s) on SIGMA, w = the unit normal n where in contact, f = 1 N there."""
    task = load_task(SIGMA / "case1.toml")
    cartesian = case1_path.cartesian
    grid = make_gridpoints(cartesian.breakpoints, 41)
    terms = ContactTorqueConstraint(np.array([1.0, 1.0]), constant_force(1.0)).grid_terms(case1_path, grid).start
    starts = grid[:-1]
    np.testing.assert_allclose(terms.a[:-1], cartesian.evaluate(starts, 1, "right")[:, :2], atol=1e-9)
    contact = cartesian.in_contact(starts, "right")
    p = cartesian.evaluate(starts, 0, "right")
    normal = (p - task.surface.center)[:, :2] / task.surface.radius
    np.testing.assert_allclose(terms.w[:-1][contact], normal[contact], atol=1e-9)
    assert terms.f_hi[:-1][contact].tolist() == [1.0] * int(contact.sum())
    assert not terms.f_hi[:-1][~contact].any()


def test_a_ramp_takes_more_than_0_and_at_most_half_of_the_curve() -> None:
    """ramped's docstring: 0 < fraction <= 1/2. At 1/2 the two ramps meet: the table 0, f, 0 at 0, 1/2, 1."""
    triangle = ramped(ForceTable.constant(2.0), 0.5)
    assert triangle.fractions.tolist() == [0.0, 0.5, 1.0] and triangle.newtons.tolist() == [0.0, 2.0, 0.0]
    for fraction in (0.0, -0.1, 0.5 + 1e-9, 0.6, 1.2):
        with pytest.raises(TaskError, match=r"a ramp must take more than 0 and at most half of the contact curve"):
            ramped(ForceTable.constant(2.0), fraction)


def test_a_knot_on_a_ramps_end_is_kept_and_one_inside_is_refused() -> None:
    """Knots at exactly rho and 1 - rho (0.25, 0.75) are where the ramps end: kept. One at 0.9 or 0.1 is inside: an error."""
    table = ForceTable(np.array([0.0, 0.25, 0.5, 0.75, 1.0]), np.array([1.0, 2.0, 3.0, 2.0, 1.0]))
    out = ramped(table, 0.25)
    assert out.fractions.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0] and out.newtons.tolist() == [0.0, 2.0, 3.0, 2.0, 0.0]
    for knot in (0.1, 0.9):
        inner = ForceTable(np.array([0.0, knot, 1.0]), np.array([1.0, 1.0, 1.0]))
        with pytest.raises(TaskError, match=rf"knot\(s\) at fraction\(s\) \[{knot}\], inside the ramps"):
            ramped(inner, 0.25)


def test_the_third_order_derivative_matrix_differentiates_quartics_exactly() -> None:
    """DERIVATIVE maps a quartic's values at the five nodes to its derivative there: p = 1 + 2t - t^3 + 3t^4, p' = 2 - 3t^2 + 12t^3.

    (It is computed at import, so mutmut cannot mutate it in a forked child; this checks it directly.)
    """
    t = NODES
    np.testing.assert_allclose(DERIVATIVE @ (1.0 + 2.0 * t - t**3 + 3.0 * t**4), 2.0 - 3.0 * t**2 + 12.0 * t**3, atol=1e-12)


def test_midpoint_rows_do_not_interpolate_across_a_force_knot(case1_path: JointPath) -> None:
    """A force table 0.5, 2, 0.5 N at fractions 0, 1/2, 1 of Case 1's arc: f has a kink at the arc's middle.

    On SIGMA c = g - w f = -f(s) n(s) (no gravity, w = n): at each interval's midpoint on the arc the
    interpolated row must match -f(s_m) n(s_m), n from the arc's angle theta1 + (s - s1) / r (ccw), within
    the quintic's error (below 1e-8 here; tests/test_constraint_rows.py). Interpolating f across the kink
    would miss by about the slope jump times a step, 1e-2.
    """
    task = load_task(SIGMA / "case1.toml")
    cartesian = case1_path.cartesian
    _, s1, s2, _ = cartesian.breakpoints
    knot = s1 + 0.5 * (s2 - s1)
    grid = np.union1d(make_gridpoints(cartesian.breakpoints, 61), [knot])
    table = ForceTable(np.array([0.0, 0.5, 1.0]), np.array([0.5, 2.0, 0.5]))
    rows = ContactTorqueConstraint(np.array([1.0, 1.0]), table).grid_rows(case1_path, grid)
    middle = 0.5 * (grid[:-1] + grid[1:])
    on_arc = (middle > s1) & (middle < s2)
    radius, center = task.surface.radius, task.surface.center
    offset = np.asarray(task.entry, dtype=float) - center
    theta = np.arctan2(offset[1], offset[0]) + (middle[on_arc] - s1) / radius
    force = table((middle[on_arc] - s1) / (s2 - s1))
    expected = -force[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    np.testing.assert_allclose(rows.mid.c[on_arc], expected, atol=1e-6)  # the entry's projection: 1e-7 in theta


def test_rest_margin_at_a_breakpoint_is_its_left_hand_rows(case1_path: JointPath) -> None:
    """GridRows.rest_margin: starts, then ends, then midpoints; at the ends of the intervals that end at a
    breakpoint, rest_margin (LP-checked in tests/test_constraint_rows.py) of the left-hand rows there."""
    cartesian = case1_path.cartesian
    grid = make_gridpoints(cartesian.breakpoints, 41)
    rows = ContactTorqueConstraint(np.array([2.0, 2.0]), constant_force(1.0)).grid_rows(case1_path, grid)
    n = grid.size
    margin = rows.rest_margin()
    assert margin.shape == (n + (n - 1) + (n - 1),) and np.all(np.isfinite(margin))
    ends = margin[n : 2 * n - 1]
    assert rows.inner.size == 2
    np.testing.assert_allclose(ends[rows.inner], rest_margin(rows.end.a[rows.inner], rows.end.c[rows.inner]), rtol=1e-12)
