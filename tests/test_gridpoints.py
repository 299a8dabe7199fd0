"""Plans succeed for any gridpoint count from 50 to 20000 on both paper cases."""

import numpy as np
import pytest

from toppra_contact import plan_contour


@pytest.mark.parametrize("n", [50, 51, 53, 97, 128, 331, 1001, 4099, 20000])
@pytest.mark.parametrize("case", ["case1_task", "case2_task"])
def test_gridpoint_sweep(case, n, request):
    plan = plan_contour(request.getfixturevalue(case), n)
    assert plan.gridpoints.size == n
    assert np.all(np.isfinite(plan.sd)) and plan.sd[0] == 0 and plan.sd[-1] == 0
    # every breakpoint is a gridpoint
    assert np.all(np.isin(plan.joint_path.cartesian.breakpoints, plan.gridpoints))
    assert 3.9 < plan.tf < 4.8
