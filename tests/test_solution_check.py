"""``feasibility.check_solution``: TOPP-RA's solution against the rows it was given, on rows written by hand.

The rows are toppra's (a, b, c, F, h): on interval i, v = a_i u_i + b_i x_i + c_i with x = sd^2 and
u_i = (x_i+1 - x_i) / (2 delta_i), and F v <= h must hold; the solution may exceed it by at most
ROW_TOLERANCE (1e-6, a fraction of the torque range, the rows being normalized), else a SolverError
names the interval and the excess. No planner runs: the tests plan nothing, and no plan of the suite
exceeds its rows (tests/test_passes.py), so the planner's tests never reach the error.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact.exceptions import SolverError
from toppra_contact.planning.feasibility import ROW_TOLERANCE, check_solution

#: |v| <= 1 for one joint, as two rows.
F_BOX, H_BOX = np.array([[1.0], [-1.0]]), np.array([1.0, 1.0])
GRID = np.array([0.0, 1.0, 3.0])
SD = np.sqrt([0.0, 1.0, 0.5])  # x = 0, 1, 0.5: u = 0.5 on [0, 1], -0.125 on [1, 3]


def _rows(a, b, c):
    return tuple(np.array(v, dtype=float).reshape(-1, 1) for v in (a, b, c))


def test_the_rows_are_read_from_toppras_tuple():
    """toppra's ``compute_constraint_params`` gives (a, b, c, F, h, ubound, xbound): the first five are the rows."""
    rows = (*_rows([0, 0, 0], [0, 0, 0], [0, 2.0, 0]), F_BOX, H_BOX, None, None)
    with pytest.raises(SolverError, match=r"by 1 of their range on \[1, 3\] m"):
        check_solution(rows, GRID, SD)


def test_rows_within_their_bounds_pass():
    """v = u (a = 1): 0.5 and -0.125, within |v| <= 1; the last gridpoint's row is never read (an interval's
    rows are its start's)."""
    check_solution((*_rows([1, 1, 99], [0, 0, 99], [0, 0, 99]), F_BOX, H_BOX), GRID, SD)


@pytest.mark.parametrize("excess", [0.5 * ROW_TOLERANCE, ROW_TOLERANCE])
def test_an_excess_up_to_the_tolerance_passes(excess):
    check_solution((*_rows([0, 0, 0], [0, 0, 0], [0, -(1.0 + excess), 0]), F_BOX, H_BOX), GRID, SD)


def test_an_excess_beyond_the_tolerance_names_the_interval_and_how_much():
    """v = c on [1, 3] is 1 + 2e-6 below -1: a SolverError naming [1, 3] m and 2e-06 of the range."""
    with pytest.raises(SolverError) as caught:
        check_solution((*_rows([0, 0, 0], [0, 0, 0], [0, -(1.0 + 2e-6), 0]), F_BOX, H_BOX), GRID, SD)
    assert str(caught.value) == ("TOPP-RA's solution exceeds the torque limits by 2e-06 of their range on [1, 3] m "
                                 "(a numerical failure); try another gridpoint count")


@pytest.mark.parametrize("a, b, c, interval", [
    ([3, 0, 0], [0, 0, 0], [0, 0, 0], "[0, 1]"),  # v_0 = 3 u_0 = 1.5: 0.5 beyond
    ([0, 10, 0], [0, 0, 0], [0, 0, 0], "[1, 3]"),  # v_1 = 10 u_1 = -1.25: 0.25 beyond
    ([0, 0, 0], [0, 2, 0], [0, 0, 0], "[1, 3]"),  # v_1 = 2 x_1 = 2: 1 beyond
    ([0, 0, 0], [5, 0, 0], [1, 0, 0], None),  # x_0 = 0: b_0 x_0 = 0, v_0 = 1, within
    ([1, 1, 0], [0.6, 1.2, 0], [0, 0, 0], "[1, 3]"),  # v_0 = 0.5, v_1 = -0.125 + 1.2 = 1.075: 0.075 beyond
])
def test_each_rows_term_is_read_at_the_intervals_start(a, b, c, interval):
    """v_i = a_i u_i + b_i x_i + c_i with the rows and x of gridpoint i, the start of interval i."""
    params = (*_rows(a, b, c), F_BOX, H_BOX)
    x = SD**2
    u = np.diff(x) / (2.0 * np.diff(GRID))
    v = np.array(a[:2]) * u + np.array(b[:2]) * x[:2] + np.array(c[:2])
    worst = np.abs(v).max() - 1.0
    if interval is None:
        assert worst <= ROW_TOLERANCE
        check_solution(params, GRID, SD)
        return
    with pytest.raises(SolverError) as caught:
        check_solution(params, GRID, SD)
    text = str(caught.value)
    assert text.startswith(f"TOPP-RA's solution exceeds the torque limits by {worst:.3g} of their range on {interval} m")


def test_the_interval_named_is_the_worst_and_the_rows_are_f_times_v():
    """Two joints, rows v_1 <= 1, v_2 <= 2 and v_1 + v_2 <= 2 (F of 3 rows): on [0, 1] v = (1.2, 0.5) exceeds
    v_1 <= 1 by 0.2; on [1, 3] v = (0.9, 1.6) exceeds v_1 + v_2 <= 2 by 0.5, the worst: that one is named,
    with 0.5."""
    F = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    h = np.array([1.0, 2.0, 2.0])
    c = np.array([[1.2, 0.5], [0.9, 1.6], [0.0, 0.0]])
    zeros = np.zeros_like(c)
    with pytest.raises(SolverError) as caught:
        check_solution((zeros, zeros, c, F, h), GRID, SD)
    assert str(caught.value).startswith("TOPP-RA's solution exceeds the torque limits by 0.5 of their range on [1, 3] m")
    c[1] = [0.9, 1.1 - 1e-7]  # now the first interval is the only one beyond: 0.2 on [0, 1]
    with pytest.raises(SolverError) as caught:
        check_solution((zeros, zeros, c, F, h), GRID, SD)
    assert str(caught.value).startswith("TOPP-RA's solution exceeds the torque limits by 0.2 of their range on [0, 1] m")
