"""The paper's SIGMA results (Section 5.2): closed forms, grid convergence, and the published figures.

The planner's error on a grid of N gridpoints is first order in the step (TOPP-RA's
discretization), so Richardson's extrapolation 2 tf(2N) - tf(N) removes it; what is left is
second order, plus toppra's fixed margin (of relative order N 1e-8, test_independent_reference.py).
From 1000 and 2000 gridpoints:

- Case 1, approach and retract: the bang-bang closed form 2 sqrt(L / sdd_max) of a rest-to-rest
  line, to 2e-5 relative (seen: 7.8e-6, 8.3e-6);
- Case 1, contact: the independent phase-plane integration of tests/sigma_arc.py, to 1e-4
  (seen: 2.9e-5);
- Case 2 (no closed form: the whole path is one problem, Section 4): the extrapolations from
  (1000, 2000) and (2000, 4000) gridpoints agree to 2e-5 (seen: 1.5e-6 on tf, 1.0e-5 on t1, 5.4e-6
  on t2), and the independent LP on the same grids is checked in test_independent_reference.py.

The published figures (Case 1: tau = 1.0383, 2.4333, 1.2014 s, tf = 4.673 s; Case 2: tf = 3.992 s,
t1 = 1.4285 s, t2 = 2.492 s) are compared apart, in test_published_figures, at the paper's own
accuracy: our converged Case 2 matches them to 1.4e-4 (tf), 2e-5 (t1) and 8e-4 (t2), Case 1's
approach to 3e-4, but Case 1's contact and retract lie 0.59 % and 0.63 % above the paper's, where the
closed forms above agree with the planner to 1e-5: the paper's phase-plane integration (and its
points rounded to 4 decimals) is the less accurate side. Hence 1 %, and only there.
"""

import numpy as np
import pytest

from .conftest import SIGMA_GRIDPOINTS
from .sigma_arc import rest_to_rest_arc_time

#: The published figures hold to the paper's own accuracy only (module docstring).
PAPER_RTOL = 0.01
#: Richardson's extrapolation against a closed form: lines (exact bang-bang) and the arc (an ODE).
LINE_RTOL = 2e-5
ARC_RTOL = 1e-4
#: Case 2's extrapolations from two pairs of grids.
SELF_RTOL = 2e-5


def richardson(coarse: float, fine: float) -> float:
    """The first-order error removed: 2 f(2N) - f(N)."""
    return 2.0 * fine - coarse


@pytest.fixture(scope="module")
def case1_fine(shipped_plan):
    return shipped_plan("sigma/case1.toml", 2 * SIGMA_GRIDPOINTS)


@pytest.fixture(scope="module")
def case2_fine(shipped_plan):
    return {n: shipped_plan("sigma/case2.toml", n) for n in (2 * SIGMA_GRIDPOINTS, 4 * SIGMA_GRIDPOINTS)}


def case1_closed_forms(plan) -> dict[str, float]:
    """tau_1, tau_2, tau_3 of Case 1, independently of the planner's solution.

    Rest to rest on a unit-speed line with |T_i| = |a_i sdd| <= 1 (5.14), (5.16): accelerate at
    sdd_max = 1 / max|a_i| for half the length, brake for the other half: tau = 2 sqrt(L / sdd_max).
    The arc: tests/sigma_arc.py's integration of the bang-bang phase-plane trajectory of (5.15).
    """
    path = plan.joint_path.cartesian
    _, s1, s2, sf = path.breakpoints
    out = {}
    for name, seg, length in (("approach", path.segments[0], s1), ("retract", path.segments[2], sf - s2)):
        sdd_max = 1.0 / np.abs(seg.coeffs[1, :2]).max()
        out[name] = 2.0 * np.sqrt(length / sdd_max)
    p1 = path.evaluate([s1])[0]
    out["contact"] = rest_to_rest_arc_time(s1, s2, np.arctan2(p1[1] - 1.5, p1[0]))
    return out


def test_case1_converges_to_the_closed_forms(case1_plan, case1_fine):
    closed = case1_closed_forms(case1_plan)
    for name, tau in closed.items():
        coarse, fine = case1_plan.durations[name], case1_fine.durations[name]
        extrapolated = richardson(coarse, fine)
        print(f"{name}: closed form {tau:.9f} s, {SIGMA_GRIDPOINTS} gridpoints {coarse:.9f}, "
              f"extrapolated {extrapolated:.9f} ({(extrapolated - tau) / tau:.2e})")
        assert extrapolated == pytest.approx(tau, rel=ARC_RTOL if name == "contact" else LINE_RTOL)
        # a grid only relaxes the continuous problem's constraints between gridpoints, never its optimum:
        # TOPP-RA converges from above
        assert coarse >= tau * (1 - 1e-9) and fine >= tau * (1 - 1e-9)
    tf = sum(closed.values())
    assert richardson(case1_plan.tf, case1_fine.tf) == pytest.approx(tf, rel=ARC_RTOL)
    assert case1_plan.transitions[0].rest and case1_plan.transitions[1].rest


def test_case2_converges(case2_plan, case2_fine):
    """tf, t1 and t2 extrapolated from (N, 2N) and (2N, 4N) gridpoints agree; each finer grid is faster."""
    plans = [case2_plan, case2_fine[2 * SIGMA_GRIDPOINTS], case2_fine[4 * SIGMA_GRIDPOINTS]]
    for figure in ("tf", "t_entry", "t_exit"):
        values = [getattr(p, figure) for p in plans]
        first, second = richardson(*values[:2]), richardson(*values[1:])
        print(f"{figure}: {values}, extrapolated {first:.9f} and {second:.9f}")
        assert second == pytest.approx(first, rel=SELF_RTOL)
    tf = [p.tf for p in plans]
    assert tf[0] > tf[1] > tf[2]
    entry, exit = case2_plan.transitions
    assert entry.tangent and exit.tangent and not entry.rest and not exit.rest


def test_published_figures(case1_plan, case1_fine, case2_plan, case2_fine):
    """The paper's figures (Section 5.2) against our converged ones, at the paper's accuracy (1 %)."""
    d1, d2 = case1_plan.durations, case1_fine.durations
    for name, published in (("approach", 1.0383), ("contact", 2.4333), ("retract", 1.2014)):
        assert richardson(d1[name], d2[name]) == pytest.approx(published, rel=PAPER_RTOL)
    assert richardson(case1_plan.tf, case1_fine.tf) == pytest.approx(4.673, rel=PAPER_RTOL)
    fine = case2_fine[2 * SIGMA_GRIDPOINTS]
    assert richardson(case2_plan.tf, fine.tf) == pytest.approx(3.992, rel=PAPER_RTOL)
    assert richardson(case2_plan.t_entry, fine.t_entry) == pytest.approx(1.4285, rel=PAPER_RTOL)
    assert richardson(case2_plan.t_exit, fine.t_exit) == pytest.approx(2.492, rel=PAPER_RTOL)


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
