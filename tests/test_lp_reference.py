"""An independent solution of the discretized problem: one linear program, solved by HiGHS.

With x_i = sd_i^2 and u_i the constant path acceleration on [s_i, s_i+1],
the discretized time-optimal problem is linear: the torque rows
F (a_i u_i + b_i x_i + c_i) <= h that toppra gets, x_i+1 = x_i + 2 delta_i u_i,
x >= 0, and x = 0 at the ends of each rest-to-rest piece; the LP maximises
sum(x) (tests/lp.py). The rows come from the same
``ContactTorqueConstraint.compute_constraint_params`` on the same sub-paths
the planner handed to toppra (which got them time-scaled, see scaling.py), so
this checks the toppra integration (time scaling, splitting at rest points, the
forward pass, the time law), not the rows themselves
(tests/test_constraint_rows.py checks those against closed forms).

Tolerance: tf of the plan is at least the LP's (1e-9 relative, HiGHS's
precision) and at most 1e-4 relative above it, and the two profiles agree to
1e-4 of their peak. toppra's forward pass lowers each x_i+1 by
min(1e-8, 1e-4 x_i+1) (in its scaled units) to stay inside the controllable
sets, and the planner narrows the rows by what that can move them; what we
see is 6e-7 to 9.3e-6 relative at 300-1000 gridpoints (printed with ``-s``).
(On coarse grids over long curved arcs the feasible profiles need not have a
greatest element, and TOPP-RA's greedy profile and the LP's can cross: see
tests/test_properties.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import Cylinder, ForceTable, load_task, plan_contour
from toppra_contact.task import Task

from .conftest import SIGMA
from .lp import duration, solve_lp

REL_TOL = 1e-4


def lp_profile(plan) -> np.ndarray:
    """x at the plan's gridpoints from one LP over all of its sub-problems (their own rows)."""
    blocks = []
    for sub in plan.subproblems:
        (constraint,) = sub.constraints  # the planner's ContactTorqueConstraint (SIGMA: no other), unscaled
        blocks.append((sub.gridpoints, constraint.compute_constraint_params(sub.instance.path, sub.gridpoints)))
    x = solve_lp(blocks)
    assert x is not None, "the LP is infeasible for a plan TOPP-RA found"
    return x


def sigma_task(contact: dict | None = None, **changes) -> Task:
    """Case 1's task with some fields of the task and of its one contact piece changed."""
    from dataclasses import replace

    task = load_task(SIGMA / "case1.toml")
    if contact:
        changes["contacts"] = [replace(task.contacts[0], **contact)]
    return replace(task, **changes)


TASKS = {
    "case 1": lambda: load_task(SIGMA / "case1.toml"),
    "case 2": lambda: load_task(SIGMA / "case2.toml"),
    "case 2, 2 N, limits (1.5, 2)": lambda: sigma_task(
        approach="quadratic", contact=dict(normal_force=ForceTable.constant(2.0)), torque_limit=np.array([1.5, 2.0])
    ),
    "other circle, cw, line": lambda: sigma_task(
        contact=dict(
            surface=Cylinder([0.2, 1.3, 0.0], [0.0, 0.0, 1.0], 0.35),
            entry=np.array([0.2 + 0.35 * np.cos(-0.4), 1.3 + 0.35 * np.sin(-0.4), 0.0]),
            exit=np.array([0.2 + 0.35 * np.cos(-1.5), 1.3 + 0.35 * np.sin(-1.5), 0.0]),
            direction="cw",
            normal_force=ForceTable.constant(0.4),
        ),
        start=np.array([0.9, 0.7, 0.0]),
        end=np.array([0.3, 0.5, 0.0]),
        torque_limit=np.array([0.7, 1.2]),
    ),
}


@pytest.mark.parametrize("n", [300, 1000])
@pytest.mark.parametrize("name", list(TASKS))
def test_toppra_matches_the_lp_optimum(name, n):
    plan = plan_contour(TASKS[name](), n)
    x_lp = lp_profile(plan)
    tf_lp = duration(plan.gridpoints, x_lp)
    gap = (plan.tf - tf_lp) / tf_lp
    print(f"{name}, {n} gridpoints: TOPP-RA tf = {plan.tf:.9f} s, LP tf = {tf_lp:.9f} s, relative gap {gap:.2e}")
    assert -1e-9 <= gap <= REL_TOL
    # the profiles agree too, not only their durations: within toppra's margin, relative to the peak
    np.testing.assert_allclose(plan.sd**2, x_lp, atol=REL_TOL * x_lp.max())
