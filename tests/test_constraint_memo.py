"""ContactTorqueConstraint keeps what it computed for one path and grid (``_cached``), and only for them.

The planner asks for the rows before toppra does; both must get the rows of the grid they pass. Kept:
the same path and a grid of the same values (another array with them counts as the same); made
again: another path, another grid (a value or the size), or the same array changed in place since.
Case 1's joint path on SIGMA, on grids of a few dozen points.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import ContactTorqueConstraint, JointPath, constant_force, load_task
from toppra_contact.exceptions import DynamicsError
from toppra_contact.geometry.path import ContactCurve, multi_contour_path
from toppra_contact.planning.planner import make_gridpoints

from .conftest import SIGMA


def _path() -> JointPath:
    task = load_task(SIGMA / "case1.toml")
    robot = task.load_robot()
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    return JointPath(robot, multi_contour_path(task.start, curves, task.end, task.approach), robot.q_reference)


@pytest.fixture(scope="module")
def paths() -> tuple[JointPath, JointPath]:
    return _path(), _path()


def test_the_same_path_and_grid_values_get_what_was_computed(paths) -> None:
    path, _ = paths
    constraint = ContactTorqueConstraint(np.array([1.0, 1.0]), constant_force(1.0))
    grid = make_gridpoints(path.cartesian.breakpoints, 21)
    rows = constraint.grid_rows(path, grid)
    assert constraint.grid_rows(path, grid.copy()) is rows
    assert constraint.grid_rows(path, grid.tolist()) is rows  # a list of the same values
    assert constraint.grid_terms(path, grid) is constraint.grid_terms(path, grid.copy())
    params = constraint.compute_constraint_params(path, grid)
    assert constraint.compute_constraint_params(path, grid.copy()) is params


def test_another_grid_or_path_gets_its_own_rows(paths) -> None:
    path, other = paths
    constraint = ContactTorqueConstraint(np.array([1.0, 1.0]), constant_force(1.0))
    grid = make_gridpoints(path.cartesian.breakpoints, 21)
    first = constraint.grid_rows(path, grid)
    moved = grid.copy()
    moved[3] = 0.5 * (grid[3] + grid[4])  # the same size, one value other
    rows = constraint.grid_rows(path, moved)
    assert rows is not first and rows.gridpoints.tolist() == moved.tolist()
    longer = make_gridpoints(path.cartesian.breakpoints, 25)
    assert constraint.grid_rows(path, longer).gridpoints.tolist() == longer.tolist()
    back = constraint.grid_rows(path, grid)
    assert back.gridpoints.tolist() == grid.tolist()
    np.testing.assert_array_equal(back.start.c, first.start.c)
    assert constraint.grid_rows(other, grid) is not back  # an equal path, but another object
    assert constraint.grid_rows(other, grid).gridpoints.tolist() == grid.tolist()


def test_a_grid_changed_in_place_is_another_grid(paths) -> None:
    """The memo keeps a copy of the grid: the caller's array changed since the last call is not the grid it had."""
    path, _ = paths
    constraint = ContactTorqueConstraint(np.array([1.0, 1.0]), constant_force(1.0))
    grid = make_gridpoints(path.cartesian.breakpoints, 21)
    first = constraint.grid_rows(path, grid)
    before = grid.copy()
    grid[3] = 0.5 * (grid[3] + grid[4])
    rows = constraint.grid_rows(path, grid)
    assert rows is not first and rows.gridpoints.tolist() == grid.tolist()
    assert first.gridpoints.tolist() == before.tolist()


def test_torque_limits_for_another_number_of_joints_are_refused(paths) -> None:
    path, _ = paths
    constraint = ContactTorqueConstraint(np.array([1.0, 1.0, 1.0]), constant_force(1.0))
    with pytest.raises(DynamicsError, match=r"^3 torque limits given for a robot with 2 joints$"):
        constraint.grid_rows(path, make_gridpoints(path.cartesian.breakpoints, 21))
