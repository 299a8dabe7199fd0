"""The paper's SIGMA results (Section 5.2), closed forms and an independent solution.

Published: Case 1 tau = (1.0383, 2.4333, 1.2014), tf = 4.673 s; Case 2
tf = 3.992 s, t1 = 1.4285 s, t2 = 2.492 s. We match them within 1 %.
"""

import numpy as np
import pytest

from toppra_contact import plan_contour

from .sigma_arc import rest_to_rest_arc_time

PAPER_RTOL = 0.01


def test_case1_segment_times(case1_plan):
    d = case1_plan.durations
    assert d["approach"] == pytest.approx(1.0383, rel=PAPER_RTOL)
    assert d["contact"] == pytest.approx(2.4333, rel=PAPER_RTOL)
    assert d["retract"] == pytest.approx(1.2014, rel=PAPER_RTOL)
    assert case1_plan.tf == pytest.approx(4.673, rel=PAPER_RTOL)
    assert case1_plan.transitions[0].rest and case1_plan.transitions[1].rest


def test_case2_times(case2_plan):
    assert case2_plan.tf == pytest.approx(3.992, rel=PAPER_RTOL)
    assert case2_plan.t_entry == pytest.approx(1.4285, rel=PAPER_RTOL)
    assert case2_plan.t_exit == pytest.approx(2.492, rel=PAPER_RTOL)
    entry, exit = case2_plan.transitions
    assert entry.tangent and exit.tangent and not entry.rest and not exit.rest


def test_case1_free_segments_are_bang_bang_closed_form(case1_plan):
    """Rest to rest on a unit-speed line with |T_i| = |a_i sdd| <= 1: tau = 2 sqrt(L / sdd_max)."""
    path = case1_plan.joint_path.cartesian
    _, s1, s2, sf = path.breakpoints
    for seg, length, tau in (
        (path.segments[0], s1, case1_plan.durations["approach"]),
        (path.segments[2], sf - s2, case1_plan.durations["retract"]),
    ):
        sdd_max = 1.0 / np.abs(seg.coeffs[1, :2]).max()
        assert tau == pytest.approx(2.0 * np.sqrt(length / sdd_max), abs=1e-3)


def test_case1_contact_segment_matches_independent_solution(case1_task):
    fine = plan_contour(case1_task, 10000)
    path = fine.joint_path.cartesian
    _, s1, s2, _ = path.breakpoints
    p1 = path.evaluate([s1])[0]
    tau2 = rest_to_rest_arc_time(s1, s2, np.arctan2(p1[1] - 1.5, p1[0]))
    # TOPP-RA converges from above (discretization and toppra's 1e-4 safety margin)
    assert fine.durations["contact"] == pytest.approx(tau2, rel=5e-4)
    assert fine.durations["contact"] >= tau2 * (1 - 1e-6)


@pytest.mark.parametrize("case", ["case1_task", "case2_task"])
def test_tf_converges_with_gridpoints(case, request):
    """tf at 500, 2000, 8000 gridpoints settles.

    TOPP-RA's error is first order in the grid step, so each 4x refinement
    should shrink the change in tf about 4x: we ask for at least 2x, for tf to
    decrease (a finer grid only relaxes the discretized constraints), and for
    the last change to be below 0.1 %.
    """
    task = request.getfixturevalue(case)
    tf = np.array([plan_contour(task, n).tf for n in (500, 2000, 8000)])
    changes = -np.diff(tf)
    assert np.all(changes > 0)
    assert changes[1] <= 0.5 * changes[0]
    assert changes[1] / tf[-1] < 1e-3


@pytest.mark.parametrize("plan_name", ["case1_plan", "case2_plan"])
def test_dense_samples_hold_every_limit(plan_name, request):
    """Torques, circle and force on samples at every gridpoint and 3 inside each interval.

    Tolerance on torques: 1e-6 relative. With toppra's interpolation scheme the
    torque box holds at both ends of each interval, and the torque is then off
    by at most O(delta^2) inside it; at 1000 gridpoints that is below 1e-8.
    """
    plan = request.getfixturevalue(plan_name)
    out = plan.sample(3)
    assert out["t"].size == 4 * (plan.gridpoints.size - 1) + 1
    assert np.abs(out["tau"]).max() <= 1.0 + 1e-6
    contact = out["normal_force"] > 0
    p = out["q"][contact]
    np.testing.assert_allclose(p[:, 0] ** 2 + (p[:, 1] - 1.5) ** 2 - 0.25, 0.0, atol=1e-12)
    np.testing.assert_allclose(out["normal_force"][contact], 1.0)
    s1, s2 = plan.joint_path.cartesian.contact_intervals[0]
    inside = (out["s"] > s1) & (out["s"] < s2)
    assert np.all(contact[inside]) and not np.any(contact[(out["s"] < s1) | (out["s"] > s2)])
    assert np.all(np.diff(out["t"]) > 0)


def test_case1_stops_at_entry_and_exit(case1_plan):
    for tr in case1_plan.transitions:
        i = int(np.argmin(np.abs(case1_plan.gridpoints - tr.s)))
        assert case1_plan.gridpoints[i] == tr.s
        assert case1_plan.sd[i] == 0.0
    assert case1_plan.transitions[0].impulse == 0.0


def test_case2_impulse_is_zero_and_speed_positive(case2_plan):
    entry = case2_plan.transitions[0]
    i = int(np.argmin(np.abs(case2_plan.gridpoints - entry.s)))
    assert case2_plan.sd[i] > 0.1
    assert abs(entry.impulse) < 1e-12
