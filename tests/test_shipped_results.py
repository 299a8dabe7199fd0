"""Regression tests: the shipped tasks' minimum times, as the planner gave them by default.

They notice a change, not an error (``pytest -m regression`` runs them alone): these are the
planner's own figures (default gridpoint placement), not independent references. The paper's
figures, the closed forms and the independent reference are checked in test_paper_cases.py,
test_independent_reference.py and test_placement.py. A
change of the method or its defaults changes them beyond 1e-7 relative and must update them here,
saying why in its commit; a refactor (modules moved or split, the same arithmetic) must not. The
tolerance is far above what rounding between processors should move them by (toppra's LPs are
continuous in their rows away from ties; the same figures were seen to all 16 digits before and
after the regrouping of the modules).
"""

from pathlib import Path

import pytest


pytestmark = pytest.mark.regression

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

#: tf (s) of each shipped task with the default gridpoints, as of the layout by stage (issue 13); the arms'
#: since joint speeds are kept between gridpoints (JointSpeedConstraint, issue 14's defect).
SHIPPED_TF = {
    "sigma/case1.toml": 4.695422627764505,
    "sigma/case2.toml": 3.9925227216882777,
    "sigma/two_circles.toml": 7.399933499981592,
    # issue 22, point 3: UR's published limits (preset universal_robots_ur5: pi rad/s, not the URDF's 3.15 and
    # 3.2 rad/s; was 0.8490 s, 0.8446 s and 5.4256 s on the URDF's limits)
    "ur5/wipe_table.toml": 0.8535753776098817,
    "ur5/wipe_table_tilted.toml": 0.8494793025663111,  # tilt [5, 3] degrees (issue 15, point 4)
    # issue 15: a curve fitted through CAM points, the tool along the sphere's normal (was 0.7336 s, "fixed");
    # issue 22, point 3: Franka's published limits, the third-order plan (was 1.5472 s on the URDF's limits)
    "panda/polish_ring.toml": 2.823785286776816,
    # issue 15: a raster on a mesh part, tilted 5 degrees, corners rounded (was 1.5955 s, "fixed", stopping at them;
    # 5.7574 s while the tilted orientation stopped at both ends of every fillet, before its smoothing there)
    "ur5/sand_raster.toml": 5.509583077599966,
    # issue 22: the Panda's limits as Franka publishes them, jerk and torque rate too (the third-order plan)
    "panda/polish_sphere_franka.toml": 2.426646083134107,
    # issue 25: the FR3 polishing a table, its published limits (the third-order plan, torque rate 500 N m/s)
    "fr3/polish_table.toml": 1.328396905742936,
    # issue 23: the wipe on a real cell: the UR5's published limits, 10 rad/s^2, the touch-down guard, 2 cm force
    # ramps and margin 0.8 (the accelerations bind at 8 rad/s^2)
    "ur5/wipe_table_cell.toml": 1.7623219241743735,
}

#: The third-order plans' relative tolerance: their program (IPOPT, an interior-point method) stops at
#: its own tolerance (1e-10) after a row selection whose rounds may differ with rounding, so the tf it stops
#: at may move more than TOPP-RA's LP solutions do; 1e-5 of tf is still far below any change of the method.
TOLERANCE = {"panda/polish_sphere_franka.toml": 1e-5, "fr3/polish_table.toml": 1e-5, "panda/polish_ring.toml": 1e-5}


def test_every_shipped_task_is_listed():
    assert sorted(str(p.relative_to(ROBOTS)) for p in ROBOTS.glob("*/*.toml")) == sorted(SHIPPED_TF)


@pytest.mark.parametrize("name", sorted(SHIPPED_TF))
def test_regression_shipped_task_tf_unchanged(name, shipped_plan):
    plan = shipped_plan(name)  # shared with the other tests of the default plans (conftest.py)
    assert plan.tf == pytest.approx(SHIPPED_TF[name], rel=TOLERANCE.get(name, 1e-7))
