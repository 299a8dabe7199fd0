"""planning/grid.py's make_gridpoints: intervals per piece by the largest remainder, even or by a density.

The expected grids are worked out by hand here from the docstring's rule (at least two intervals a
piece, the rest shared in proportion to each piece's length or integral of the density, floors
first, then one more to the largest remainders), on three-piece paths with round numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact.exceptions import SolverError
from toppra_contact.planning.grid import MIN_INTERVALS_PER_PIECE, make_gridpoints

BREAKS = np.array([0.0, 1.0, 3.0, 3.5])  # pieces of length 1, 2 and 0.5


def test_even_grid_shares_by_length_and_the_largest_remainders() -> None:
    """20 gridpoints: 7 taken by the two intervals a piece and the end; the other 13 shared as 13 x (1, 2, 0.5) / 3.5
    = (3.71, 7.43, 1.86): floors (3, 7, 1), then the 2 left over to the two largest remainders (0.86, 0.71): 6, 9, 4."""
    grid = make_gridpoints(BREAKS, 20)
    expected = np.concatenate([np.linspace(0.0, 1.0, 7)[:-1], np.linspace(1.0, 3.0, 10)[:-1], np.linspace(3.0, 3.5, 5)])
    np.testing.assert_allclose(grid, expected, rtol=0.0, atol=1e-15)
    assert grid.size == 20 and np.isin(BREAKS, grid).all()


def test_the_fewest_gridpoints_give_two_intervals_a_piece() -> None:
    """2 x 3 + 1 = 7 gridpoints: each piece halved; 6 are refused with the count asked for."""
    assert MIN_INTERVALS_PER_PIECE == 2
    np.testing.assert_allclose(make_gridpoints(BREAKS, 7), [0.0, 0.5, 1.0, 2.0, 3.0, 3.25, 3.5], rtol=0.0, atol=1e-15)
    message = r"^gridpoints = 6 is too few for a path of 3 pieces: use at least 7 \(2 intervals per piece\)$"
    with pytest.raises(SolverError, match=message):
        make_gridpoints(BREAKS, 6)


def test_a_density_spreads_the_gridpoints_evenly_in_its_integral() -> None:
    """rho = 3, 1, 1, 2 on [0, 0.5], [0.5, 1], [1, 3], [3, 3.5]: F = 0, 1.5, 2, 4, 5 at those points, so the
    pieces weigh 2, 2 and 1 and 17 gridpoints give (17 - 7) x (2, 2, 1) / 5 + 2 = 6, 6 and 4 intervals, at
    F = 0, 1/3, ... 5/3 (s = F / 3 below F = 1.5, then 0.5 + (F - 1.5)), F = 2 ... 11/3 (s = 1 + F - 2) and
    F = 4 ... 5 (s = 3 + (F - 4) / 2)."""
    density = (np.array([0.0, 0.5, 1.0, 3.0, 3.5]), np.array([3.0, 1.0, 1.0, 2.0]))
    grid = make_gridpoints(BREAKS, 17, density)
    first = [0.0, 1 / 9, 2 / 9, 1 / 3, 4 / 9, 0.5 + (5 / 3 - 1.5)]
    second = [1.0, 4 / 3, 5 / 3, 2.0, 7 / 3, 8 / 3]
    third = [3.0, 3.125, 3.25, 3.375, 3.5]
    np.testing.assert_allclose(grid, first + second + third, rtol=0.0, atol=1e-14)
    assert grid[0] == 0.0 and grid[6] == 1.0 and grid[12] == 3.0 and grid[-1] == 3.5  # the breakpoints exactly


def test_a_density_that_moves_the_shares_moves_the_counts() -> None:
    """The same path with rho = 1 except 9 on [3, 3.5]: weights 1, 2 and 4.5 (F = 0, 1, 3, 7.5), so 20 gridpoints
    give 13 x (1, 2, 4.5) / 7.5 = (1.73, 3.47, 7.8): floors (1, 3, 7) + 2, two left to the largest remainders (0.8,
    0.73): 4, 5 and 10 intervals, each piece's evenly in s (rho constant on each)."""
    density = (np.array([0.0, 3.0, 3.5]), np.array([1.0, 9.0]))
    grid = make_gridpoints(BREAKS, 20, density)
    expected = np.concatenate([np.linspace(0.0, 1.0, 5)[:-1], np.linspace(1.0, 3.0, 6)[:-1], np.linspace(3.0, 3.5, 11)])
    np.testing.assert_allclose(grid, expected, rtol=0.0, atol=1e-14)
