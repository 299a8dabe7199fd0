"""The time scaling of constraints/scaling.py, row by row, against its docstrings' closed forms.

``TimeScaled`` wraps a toppra constraint: rows a u + b x + c become (a x_ref) u~ + (b x_ref) x~ + c,
the bounds on u and x are divided by x_ref; box rows |v| <= 1 are narrowed by toppra's forward-pass
margin (TINY = 1e-8) on the side it moves them towards; with ``drop_below`` the rows far below the
largest at their gridpoint are zeroed. ``speed_scale`` is the median of 1 / max_i |a_i|. A stub
constraint hands fixed rows in, so each number out is written by hand.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from toppra.constants import TINY
from toppra.constraint import ConstraintType, DiscretizationType, LinearConstraint

from toppra_contact.constraints.scaling import TimeScaled, speed_scale, zero_speed_error
from toppra_contact.exceptions import SolverError


class Rows(LinearConstraint):
    """A constraint that returns the rows it was given, whatever the path and grid."""

    def __init__(self, params: tuple, box: bool | None = None) -> None:
        super().__init__()
        self.params = params
        self.discretization_type = DiscretizationType.Interpolation
        self.constraint_type = ConstraintType.CanonicalLinear
        self.n_extra_vars = 3
        self.identical = True
        self.dof = 2
        self._format_string = "    stub rows\n"
        self.asked = []
        if box is not None:
            self.box_rows = lambda path, gridpoints: self.asked.append((path, gridpoints)) or box

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        self.called = (path, gridpoints, args, kwargs)
        return self.params


def _rows(n: int = 3) -> tuple[np.ndarray, ...]:
    a = np.arange(1.0, 2 * n + 1).reshape(n, 2) * np.array([1.0, -1.0])
    b = np.arange(2.0, 2 * n + 2).reshape(n, 2) * 0.5
    c = np.full((n, 2), 0.25)
    return a, b, c


def test_rows_are_scaled_by_x_ref_and_the_bounds_divided_by_it() -> None:
    """Not box rows: a and b times x_ref, c, F and g as they are; u's and x's bounds over x_ref."""
    a, b, c = _rows()
    F, g = np.ones((3, 2, 2)), np.ones((3, 2))
    ubound, xbound = np.array([[-2.0, 4.0]] * 3), np.array([[0.0, 8.0]] * 3)
    out = TimeScaled(Rows((a, b, c, F, g, ubound, xbound)), 4).compute_constraint_params(None, np.linspace(0, 1, 3))
    for got, want in zip(out, (4 * a, 4 * b, c, F, g, ubound / 4, xbound / 4)):
        np.testing.assert_array_equal(got, want)
    assert out[2] is c and out[3] is F and out[4] is g


def test_the_wrapped_constraint_gets_every_argument() -> None:
    inner = Rows(_rows() + (None,) * 4)
    grid = np.linspace(0, 1, 3)
    TimeScaled(inner, 2.0).compute_constraint_params("the path", grid, 7, scale=3)
    assert inner.called[0] == "the path" and inner.called[1] is grid
    assert inner.called[2:] == ((7,), {"scale": 3})


def test_bounds_alone_pass_through_and_missing_ones_stay_missing() -> None:
    """A constraint of bounds only (a = b = c = None, as toppra's velocity constraint): None stays None."""
    xbound = np.array([[0.0, 3.0]] * 2)
    out = TimeScaled(Rows((None, None, None, None, None, None, xbound)), 2.0, 1e-3).compute_constraint_params(
        None, np.linspace(0, 1, 2)
    )
    assert out[:6] == (None,) * 6
    np.testing.assert_array_equal(out[6], xbound / 2.0)
    a, b, c = _rows(2)
    out = TimeScaled(Rows((a, b, c, None, None, None, None)), 2.0).compute_constraint_params(None, np.linspace(0, 1, 2))
    assert out[5] is None and out[6] is None


def test_the_wrapper_takes_the_constraints_type_and_says_its_scale() -> None:
    """toppra reads these attributes of each constraint: they are the wrapped one's; x_ref and drop_below floats."""
    inner = Rows(_rows() + (None,) * 4)
    scaled = TimeScaled(inner, 3, 1)
    assert scaled.constraint is inner
    assert scaled.discretization_type == DiscretizationType.Interpolation
    assert scaled.constraint_type == ConstraintType.CanonicalLinear
    assert (scaled.n_extra_vars, scaled.identical, scaled.dof) == (3, True, 2)
    assert type(scaled.x_ref) is float and scaled.x_ref == 3.0
    assert type(scaled.drop_below) is float and scaled.drop_below == 1.0
    assert scaled._format_string == "    Time-scaled (x_ref = 3):\n    stub rows\n"
    del inner._format_string
    assert scaled._format_string == "    Time-scaled (x_ref = 3):\n"


def test_box_rows_are_narrowed_on_the_side_toppras_margin_moves_them() -> None:
    r"""_reserve_margin's docstring: mu = a x_ref TINY / 4 Delta_i, h = 1 - |mu|, rows (a x_ref / h, b x_ref / h, (c - mu) / h).

    Steps of TINY and 2 TINY, x_ref = 0.4: rate 0.1 on the first interval, 0.05 on the second, 0 at the
    last gridpoint (no step). a = 1 gives mu = 0.1, a = -2 gives mu = -0.2 (the other side).
    """
    grid = np.array([0.0, TINY, 3 * TINY])
    a = np.array([[1.0, -2.0], [2.0, 1.0], [5.0, -5.0]])
    b = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    c = np.array([[0.5, -0.5], [0.0, 0.25], [0.1, 0.2]])
    inner = Rows((a, b, c, None, None, None, None), box=True)
    out = TimeScaled(inner, 0.4).compute_constraint_params("the path", grid)
    rate = np.array([[0.1], [0.05], [0.0]])
    mu = a * rate
    h = 1.0 - np.abs(mu)
    np.testing.assert_allclose(mu[:2], [[0.1, -0.2], [0.1, 0.05]], rtol=1e-12)
    np.testing.assert_allclose(out[0], a * 0.4 / h, rtol=1e-12)
    np.testing.assert_allclose(out[1], b * 0.4 / h, rtol=1e-12)
    np.testing.assert_allclose(out[2], (c - mu) / h, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(out[2][2], c[2])  # the last row: no step, no margin
    assert inner.asked[0][0] == "the path"
    np.testing.assert_array_equal(inner.asked[0][1], grid)


def test_a_constraint_whose_rows_are_not_boxes_here_is_only_scaled() -> None:
    """box_rows(path, gridpoints) False (a force band): plain scaling, no margin even on a tiny step."""
    grid = np.array([0.0, TINY, 3 * TINY])
    a, b, c = _rows()
    out = TimeScaled(Rows((a, b, c, None, None, None, None), box=False), 0.4).compute_constraint_params(None, grid)
    np.testing.assert_array_equal(out[0], 0.4 * a)
    np.testing.assert_array_equal(out[1], 0.4 * b)
    assert out[2] is c


def _margin_of(centre: float) -> tuple[np.ndarray, np.ndarray]:
    """A grid and rows whose largest |mu| is ``centre`` on the second interval: step TINY, x_ref 4, rate 1."""
    grid = np.array([0.0, TINY, 2 * TINY, 3 * TINY])
    rate = (4.0 * TINY / 4.0) / (grid[2] - grid[1])
    a = np.array([[0.1, 0.0], [0.0, -centre / rate], [0.2, 0.1], [9.0, 9.0]])
    assert abs(a[1, 1] * rate) == centre  # the precondition of the boundary case below
    return grid, a


def test_a_step_too_short_for_toppras_margin_is_an_error_naming_the_interval() -> None:
    """Half the range or more (m = 2 |mu| >= 1/2) is refused, naming the interval with the largest |mu|."""
    grid, a = _margin_of(0.25)  # m = 0.5 exactly: refused
    rows = Rows((a, a, a, None, None, None, None), box=True)
    with pytest.raises(SolverError, match=r"the grid interval \[1e-08, 2e-08\] m is too short for toppra's fixed margin "
                       r"\(it would take 50% of a limit's range\): use fewer gridpoints"):
        TimeScaled(rows, 4.0).compute_constraint_params(None, grid)
    grid, a = _margin_of(0.5)  # m = 1 exactly: all of it, "or more"
    with pytest.raises(SolverError, match=r"\(it would take 100% or more of a limit's range\)"):
        TimeScaled(Rows((a, a, a, None, None, None, None), box=True), 4.0).compute_constraint_params(None, grid)
    grid, a = _margin_of(0.6)  # m = 1.2: capped at 100 %, "or more"
    with pytest.raises(SolverError, match=r"\[1e-08, 2e-08\] m .* \(it would take 100% or more of a limit's range\)"):
        TimeScaled(Rows((a, a, a, None, None, None, None), box=True), 4.0).compute_constraint_params(None, grid)
    grid, a = _margin_of(0.45)  # m = 0.9: not "or more"
    with pytest.raises(SolverError, match=r"\(it would take 90% of a limit's range\)"):
        TimeScaled(Rows((a, a, a, None, None, None, None), box=True), 4.0).compute_constraint_params(None, grid)
    grid, a = _margin_of(0.2)  # m = 0.4: kept
    out = TimeScaled(Rows((a, a, a, None, None, None, None), box=True), 4.0).compute_constraint_params(None, grid)
    assert np.isclose(out[0][1, 1], 4.0 * a[1, 1] / 0.8, rtol=1e-12)


def test_rows_far_below_the_largest_at_their_gridpoint_are_dropped_only_when_asked() -> None:
    """_drop_tiny: an entry is zeroed where both |a| and |b| are at most ``drop_below`` of the largest of its row.

    At 1e-3 of the largest, exactly, an entry goes (at most); the largest is per gridpoint (row), not overall.
    """
    a = np.array([[1.0, 1e-3, 1e-4, 1e-4, 0.5, 0.5], [1e-3, 1e-3, 1e-4, 1e-3, 1e-3, 1e-9]])
    b = np.array([[2.0, 2e-3, 1e-1, 2e-4, 1e-6, 1.0], [1.0, 1e-3, 2e-3, 1e-6, 1e-3, 1.5e-3]])
    c = np.zeros_like(a)
    kept = TimeScaled(Rows((a, b, c, None, None, None, None)), 1.0).compute_constraint_params(None, np.arange(2.0))
    np.testing.assert_array_equal(kept[0], a)
    np.testing.assert_array_equal(kept[1], b)
    out = TimeScaled(Rows((a, b, c, None, None, None, None)), 2.0, 1e-3).compute_constraint_params(None, np.arange(2.0))
    # row 0: largest |a| 1, |b| 2; entries 1 (1e-3 and 2e-3: both at the ratio) and 3 are tiny; entry 2 has a
    # large b, entries 4 and 5 a large a. Row 1: largest |a| 1e-3, |b| 1: only entry 5 has |a| <= 1e-6, and
    # its |b| 1.5e-3 is above 1e-3 of 1: none is tiny (with the largest |a| or |b| over both rows, entries 1
    # and 5 would be)
    tiny = np.array([[False, True, False, True, False, False], [False] * 6])
    expected_a = np.where(tiny, 0.0, 2.0 * a)
    expected_b = np.where(tiny, 0.0, 2.0 * b)
    np.testing.assert_array_equal(out[0], expected_a)
    np.testing.assert_array_equal(out[1], expected_b)
    assert out[0][0, 1] == 0.0 and out[1][0, 1] == 0.0 and out[0][0, 2] == 2e-4 and out[0][0, 4] == 1.0


def test_the_time_unit_is_the_median_of_one_over_the_largest_u_coefficient() -> None:
    """speed_scale: median over the gridpoints of 1 / max_i |a_i|, rows with a = 0 counted as infinite; 1 if
    the median is not finite or there are no rows."""
    assert speed_scale(np.empty((0, 2))) == 1.0
    assert speed_scale(np.array([[1.0, -0.5], [0.25, -2.0], [4.0, 0.0]])) == 0.5  # 1, 1/2, 1/4: odd count
    even = speed_scale(np.array([[-1.0], [2.0], [4.0], [8.0]]))  # 1, 1/2, 1/4, 1/8: between the middle two
    assert even == 0.375 and type(even) is float
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a = 0 is infinite without dividing by 0 (no RuntimeWarning)
        assert speed_scale(np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 0.0], [8.0, 8.0]])) == 0.375  # inf, 1/2, 1/4, 1/8
    assert speed_scale(np.array([[0.0], [0.0], [2.0], [4.0]])) == 1.0  # inf, inf, 1/2, 1/4: median inf
    assert speed_scale(np.zeros((3, 2))) == 1.0
    assert speed_scale(np.array([[4.0]])) == 0.25
    # a median of 0 (infinite coefficients) is no time unit either: 1
    assert speed_scale(np.array([[np.inf], [np.inf], [1.0]])) == 1.0


def test_the_zero_speed_error_names_the_interval_the_point_and_the_cause() -> None:
    """The "would take forever" error: the interval to 6 digits, p rounded to 1e-6 with -0 printed as 0, then the cause."""
    error = zero_speed_error(0.1234567, 2.0, np.array([-1e-9, 0.12345678, -0.25]), ": a cap of 0")
    assert isinstance(error, SolverError)
    assert str(error) == (
        "the plan would take forever: TOPP-RA's speed is zero on [0.123457, 2] m (p = [0.0, 0.123457, -0.25] m): a cap of 0"
    )
