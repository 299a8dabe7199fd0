"""The default gridpoints: count and placement (planner.DEFAULT_GRIDPOINTS, placement.py).

The shipped task files give no [solver] gridpoints, so they are planned with the
default: 2000 gridpoints placed by the density of a first plan on 200 even ones.
Target (issue 7): tf within 0.1 % of the converged value on both paper cases and
both arm tasks.
"""

import numpy as np
import pytest

from toppra_contact import load_task
from toppra_contact.planning.planner import COARSE_GRIDPOINTS, DEFAULT_GRIDPOINTS, make_gridpoints

from .conftest import PANDA_TASK, SIGMA, UR5_TASK
from .sigma_arc import rest_to_rest_arc_time

TARGET = 1e-3  # the 0.1 %


def test_shipped_tasks_use_the_default():
    for path in (SIGMA / "case1.toml", SIGMA / "case2.toml", SIGMA / "two_circles.toml", UR5_TASK, PANDA_TASK):
        assert load_task(path).gridpoints is None, path
    assert DEFAULT_GRIDPOINTS == 2000 and COARSE_GRIDPOINTS == 200


def test_case1_default_against_the_independent_solution(shipped_plan):
    """Case 1 (rest at entry and exit): the exact tf is two bang-bang closed forms plus a scipy arc.

    Free segments: tau = 2 sqrt(L / sdd_max) on unit-speed lines; contact: the
    forward/backward phase-plane integration of tests/sigma_arc.py (together 4.69479 s).
    Measured: the default plan is 1.2e-4 above it (TOPP-RA converges from above; 9e-5 of
    it is toppra's forward-pass margin, which lowers every x by min(1e-8, 1e-4 x), near
    the rest points, 3e-5 the discretization). We ask 3e-4, three
    times tighter than the target, and that it is not below (1e-6 for rounding).
    """
    plan = shipped_plan("sigma/case1.toml")
    assert plan.gridpoints.size == DEFAULT_GRIDPOINTS
    path = plan.joint_path.cartesian
    _, s1, s2, sf = path.breakpoints
    free = 0.0
    for seg, length in ((path.segments[0], s1), (path.segments[2], sf - s2)):
        free += 2.0 * np.sqrt(length / (1.0 / np.abs(seg.coeffs[1, :2]).max()))
    p1 = path.evaluate([s1])[0]
    exact = free + rest_to_rest_arc_time(s1, s2, np.arctan2(p1[1] - 1.5, p1[0]))
    assert plan.tf == pytest.approx(exact, rel=3e-4)
    assert plan.tf >= exact * (1 - 1e-6)


def test_case2_default_within_target_and_better_than_even_spacing(shipped_plan):
    """Case 2 (tangent, no rest): against the converged tf, Richardson's extrapolation 2 tf(4000) - tf(2000)
    of even plans (3.991473 s; it agrees with the one from 1000 and 2000 to 1.5e-6, test_paper_cases.py).

    Measured: the default is 2.6e-4 above it, even spacing at the same count
    7.0e-4. Asked: within the target, and less than half of even spacing's error
    (the placement must earn its extra coarse plan).
    """
    name = "sigma/case2.toml"
    default, even = shipped_plan(name), shipped_plan(name, DEFAULT_GRIDPOINTS)
    fine = 2.0 * shipped_plan(name, 2 * DEFAULT_GRIDPOINTS).tf - even.tf
    assert abs(default.tf / fine - 1) < TARGET
    assert abs(default.tf - fine) < 0.5 * abs(even.tf - fine)
    assert np.all(np.isin(default.joint_path.cartesian.breakpoints, default.gridpoints))


@pytest.mark.parametrize("task_file", [UR5_TASK, PANDA_TASK], ids=["ur5", "panda"])
def test_arm_defaults_within_target(task_file, shipped_plan):
    """The arm tasks against 8000 even gridpoints: measured 4e-6 (UR5) and 2.5e-5 (Panda); target 1e-3."""
    default, fine = shipped_plan(task_file), shipped_plan(task_file, 8000)
    assert abs(default.tf / fine.tf - 1) < TARGET


def test_make_gridpoints_follows_a_density():
    """Pieces [0, 1], [1, 3]; density 1 on [0, 2), 3 on [2, 3]: F(s) = s, then 2 + 3 (s - 2).

    F's shares are 1/5 and 4/5: of 50 intervals, one each plus 48 x (1/5, 4/5) = (9.6, 38.4),
    rounded down and the one left over to the larger remainder: 11 and 39. On [1, 3] the
    points are even in F (spaced 3 times closer on [2, 3] than on [1, 2]). Without a
    density: even by length, 17 and 33 intervals (np.linspace).
    """
    breaks = np.array([0.0, 1.0, 3.0])
    grid = make_gridpoints(breaks, 51, (np.array([0.0, 2.0, 3.0]), np.array([1.0, 3.0])))
    assert grid.size == 51 and np.all(np.diff(grid) > 0) and np.all(np.isin(breaks, grid))
    first = grid[grid <= 1.0]
    assert first.size == 12
    np.testing.assert_allclose(np.diff(first), 1.0 / 11, rtol=1e-12)
    second = grid[grid >= 1.0]
    F = np.where(second <= 2.0, second, 2.0 + 3.0 * (second - 2.0))
    np.testing.assert_allclose(np.diff(F), 4.0 / 39, rtol=1e-9)
    even = make_gridpoints(breaks, 51)
    np.testing.assert_array_equal(even, np.concatenate([np.linspace(0, 1, 18)[:-1], np.linspace(1, 3, 34)]))
