"""The plan's ``timings`` (docs/usage.md, ``--json``): seconds per stage, each a share of the plan's own time.

Fast (Case 1 on 300 even gridpoints, three rest-to-rest pieces, and the two-circle task): in the
mutation-testing subset (docs/development.md). Each stage's time is a sum over the pieces of wall
times with the IK samples moved to ``inverse_kinematics``, so none is negative, and together they
cannot exceed the whole plan's (``plan``), which is measured around them.
"""

from __future__ import annotations

import pytest

from toppra_contact import plan_contour

STAGES = ("path", "inverse_kinematics", "constraints", "solve", "checks")


@pytest.mark.parametrize("name", ["case1_task", "two_circles_task"])
def test_each_stage_is_a_share_of_the_plans_time(name, request):
    plan = plan_contour(request.getfixturevalue(name), 300)
    timings = plan.summary()["timings"]
    assert set(timings) == {*STAGES, "plan"}
    assert all(timings[k] >= 0.0 for k in STAGES), timings
    assert timings["solve"] > 0.0 and timings["constraints"] > 0.0  # every piece builds its rows and solves
    assert sum(timings[k] for k in STAGES) <= timings["plan"] * (1.0 + 1e-9), timings
    assert 0.0 < plan.summary()["solve_seconds"] <= timings["plan"]
