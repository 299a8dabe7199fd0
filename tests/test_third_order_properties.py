"""Properties of every third-order plan, on SIGMA's Case 1 with random jerk and torque-rate limits.

For limits drawn by hypothesis (a few examples: a plan takes seconds):

- its export at 1 kHz passes ``check_trajectory`` against the task's own limits, as the
  robot's controller would read it (backward differences from rest, docs/limits.md);
- its tf is never below the second-order plan's with the same lower-order limits: a motion
  that keeps the jerk and torque-rate limits keeps the others, so it is one of TOPP-RA's
  candidates (less TOPP-RA's own grid error, far below :data:`BELOW`);
- raising a jerk or torque-rate limit never lengthens the plan, within the default grid's error
  (:data:`GRID_ERROR`, as tests/test_third_order.py measures it against closed forms).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from toppra_contact import check_trajectory, load_task, plan_contour
from tests.conftest import SIGMA, replace_contact

pytestmark = pytest.mark.slow

#: The default third-order grid's relative tf error (tests/test_third_order.py: 2e-4 to 4e-4 measured).
GRID_ERROR = 1e-3
#: How far below the second-order tf a third-order one may end: TOPP-RA's grid error at its default grid.
BELOW = 1e-4
SETTINGS = settings(max_examples=2, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def case1():
    # the torque rate asks for a continuous command: the contact's 1 N ramps on and off over 2 cm
    return replace_contact(load_task(SIGMA / "case1.toml"), ramp=0.02)


@pytest.fixture(scope="module")
def second_order(case1):
    return plan_contour(case1)


limits = st.tuples(
    st.floats(2.0, 20.0),  # jerk, m/s^3 on each axis
    st.one_of(st.none(), st.floats(2.0, 20.0)),  # torque rate, N/s, or none
    st.sampled_from(["jerk", "torque_rate"]),  # which one to raise
)


@SETTINGS
@given(limits=limits)
def test_third_order_plans_pass_check_never_beat_second_order_and_improve_with_their_limits(
    case1, second_order, tmp_path_factory, limits
):
    jerk, rate, raised = limits
    if raised == "torque_rate" and rate is None:
        raised = "jerk"
    task = dataclasses.replace(case1, jerk_limit=np.full(2, jerk), torque_rate_limit=None if rate is None else np.full(2, rate))
    plan = plan_contour(task)

    export = tmp_path_factory.mktemp("third") / "plan.csv"
    plan.export(export, 1000.0)
    check = check_trajectory(export, task)
    assert check.passed, check.first_violation.describe()

    assert plan.tf >= second_order.tf * (1.0 - BELOW), (plan.tf, second_order.tf)

    field = "jerk_limit" if raised == "jerk" else "torque_rate_limit"
    looser = plan_contour(dataclasses.replace(task, **{field: 2.0 * getattr(task, field)}))
    assert looser.tf <= plan.tf * (1.0 + GRID_ERROR), (raised, looser.tf, plan.tf)
