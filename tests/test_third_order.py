"""The third-order planner against closed forms: jerk- and torque-rate-limited S-curves on SIGMA's lines.

SIGMA (M = I, F = 0, eq. 5.1) on Case 1's straight approach and retract (5.5)-(5.8), each a
rest-to-rest line of unit speed along a direction (a1, a3): the joint forces are
(a1, a3) s'', the joint jerk (a1, a3) s''' and, with M = I, the rate of the forces too. With
|a1| > |a3| the x axis binds first, so on each line the minimum time is that of the
time-optimal rest-to-rest motion with |s''| <= A = 1/|a1|, |s'''| <= J/|a1| (a jerk limit J or
a torque-rate limit J per axis) and, with a joint speed limit v, |s'| <= v/|a1|: the S-curve of
3 (A not reached), 5 (A reached) or 7 (v reached too) constant-jerk segments (:func:`s_curve_time`).

The plan is a feasible continuous motion (its dense checks hold), so it can never beat the
closed form; at the default grid it is within DEFAULT_GRID_ERROR of it (docs/limits.md:
the measured error is 1.5e-4 to 4e-4 on these lines).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from toppra_contact import load_task, plan_contour
from tests.conftest import SIGMA, replace_contact

#: The third-order plan's relative tf error on these lines at the default grid (1000 gridpoints
#: for the three pieces, some 270 on each line): measured 2e-4 to 4e-4, first order in the step
#: where the optimal jerk switches inside an interval.
DEFAULT_GRID_ERROR = 1e-3


def s_curve_phases(length: float, accel: float, jerk: float, speed: float | None = None) -> list[tuple[float, float]]:
    """The time-optimal rest-to-rest profile with |s''| <= accel, |s'''| <= jerk (and |s'| <= speed), as
    its constant-jerk phases (duration, jerk).

    Without a speed limit: if accel is reached (length >= 2 accel^3 / jerk^2) five segments,
    +J for T_j = accel / jerk, 0 for T_a, -J for 2 T_j, 0 for T_a, +J for T_j, with
    accel (T_j + T_a)(2 T_j + T_a) = length; else three, T_j = (length / (2 jerk))^(1/3). With a
    speed limit that the profile would pass, seven: accelerate to the speed in 2 T_j + T_a
    (T_j = min(accel / jerk, sqrt(speed / jerk))), cruise, and brake alike.
    """
    tj = accel / jerk
    if length >= 2.0 * accel**3 / jerk**2:
        b, c = 3.0 * tj, 2.0 * tj**2 - length / accel
        ta = 0.5 * (-b + np.sqrt(b * b - 4.0 * c))
        peak = accel * (tj + ta)
        phases = [(tj, jerk), (ta, 0.0), (2.0 * tj, -jerk), (ta, 0.0), (tj, jerk)]
    else:
        tj = (length / (2.0 * jerk)) ** (1.0 / 3.0)
        peak = jerk * tj**2
        phases = [(tj, jerk), (2.0 * tj, -jerk), (tj, jerk)]
    if speed is None or peak <= speed:
        return phases
    tj = min(accel / jerk, np.sqrt(speed / jerk))
    ta = max(speed / (jerk * tj) - tj, 0.0)  # 0 when the accel is not reached on the way to the speed
    ramp = 2.0 * tj + ta
    cruise = (length - speed * ramp) / speed
    return [(tj, jerk), (ta, 0.0), (tj, -jerk), (cruise, 0.0), (tj, -jerk), (ta, 0.0), (tj, jerk)]


def s_curve_time(length: float, accel: float, jerk: float, speed: float | None = None) -> float:
    """The duration of :func:`s_curve_phases`."""
    return float(sum(span for span, _ in s_curve_phases(length, accel, jerk, speed)))


@pytest.mark.parametrize("length, accel, jerk, speed, count", [
    (1.0, 1.0, 5.0, None, 5), (0.05, 1.0, 5.0, None, 3), (1.0, 1.0, 5.0, 0.5, 7), (1.0, 1.0, 5.0, 0.1, 7),
])
def test_s_curve_closed_form_integrates_to_rest_at_its_length(length, accel, jerk, speed, count):
    """Its phases integrated exactly: the motion covers ``length``, ends at rest, and keeps each limit."""
    phases = s_curve_phases(length, accel, jerk, speed)
    assert len(phases) == count and all(span >= 0.0 for span, _ in phases)
    s = v = a = 0.0
    peak_v = peak_a = 0.0
    for span, j in phases:  # s''' = j constant: the cubic exactly
        s, v, a = s + v * span + a * span**2 / 2 + j * span**3 / 6, v + a * span + j * span**2 / 2, a + j * span
        peak_v, peak_a = max(peak_v, abs(v)), max(peak_a, abs(a))
    assert s == pytest.approx(length, rel=1e-12)
    assert abs(v) < 1e-12 and abs(a) < 1e-12
    assert peak_a <= accel * (1 + 1e-12)
    if speed is not None:
        assert peak_v <= speed * (1 + 1e-12)


@pytest.fixture(scope="module")
def case1():
    return load_task(SIGMA / "case1.toml")


def _line(task, which: str) -> tuple[float, float]:
    """Length and |x share| of Case 1's approach or retract line."""
    a, b = (task.start, task.entry) if which == "approach" else (task.exit, task.end)
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    return length, float(np.max(np.abs(d[:2]) / length))


@pytest.fixture(scope="module")
def jerk_plan(case1):
    return plan_contour(dataclasses.replace(case1, jerk_limit=np.array([5.0, 5.0])))


@pytest.mark.parametrize("which", ["approach", "retract"])
def test_jerk_limited_lines_are_five_segment_s_curves(case1, jerk_plan, which):
    length, share = _line(case1, which)
    expected = s_curve_time(length, 1.0 / share, 5.0 / share)
    got = jerk_plan.durations[which]
    assert expected <= got * (1.0 + 1e-9)
    assert got == pytest.approx(expected, rel=DEFAULT_GRID_ERROR)


def test_jerk_limited_plan_keeps_every_limit_and_rests_to_third_order(jerk_plan):
    from toppra_contact.analysis.checks import check_plan, failed_checks

    checks = check_plan(jerk_plan)
    assert not failed_checks(checks)
    assert checks["max_jerk_ratio"] == pytest.approx(1.0, abs=1e-6)  # the jerk binds (5 N/s^3 is tight)
    # q' = q'' = 0 at the start, at the stops at entry and exit, and at the end
    for t in (0.0, jerk_plan.t_entry, jerk_plan.t_exit, jerk_plan.tf):
        for side in ("left", "right"):
            if (t == 0.0 and side == "left") or (t == jerk_plan.tf and side == "right"):
                continue
            state = jerk_plan.at(t, side)
            assert np.abs(state["qd"]).max() < 1e-9
            assert np.abs(state["qdd"]).max() < 1e-9



def test_states_land_at_their_times_and_leave_the_rates_out_when_asked(jerk_plan):
    """plan.states(i, f) is at t_i + f (t_i+1 - t_i): the law's time inverted (Newton on t(theta), each
    sample until its own error is within 1e-15 of its interval), dense in every interval; ``rates=False``
    gives the same state without qddd and tau_rate (what a simulation asks for)."""
    n = jerk_plan.gridpoints.size - 1
    fraction = np.tile(np.linspace(0.0, 1.0, 9), n)
    interval = np.repeat(np.arange(n), 9)
    full = jerk_plan.states(interval, fraction)
    span = np.diff(jerk_plan.t_grid)[interval]
    assert np.abs(full["t"] - (jerk_plan.t_grid[interval] + fraction * span)).max() <= 1e-12 * jerk_plan.tf
    assert {"qddd", "tau_rate"} <= full.keys()
    bare = jerk_plan.states(interval, fraction, rates=False)
    assert bare.keys() == full.keys() - {"qddd", "tau_rate", "tau_cmd_rate"}
    for key, value in bare.items():
        np.testing.assert_array_equal(value, full[key], err_msg=key)

def test_three_segment_s_curve_when_the_acceleration_is_never_reached(case1):
    plan = plan_contour(dataclasses.replace(case1, jerk_limit=np.array([1.0, 1.0])))
    length, share = _line(case1, "approach")
    assert length < 2.0 * (1.0 / share) ** 3 / (1.0 / share) ** 2  # A is not reached: three segments
    expected = s_curve_time(length, 1.0 / share, 1.0 / share)
    assert expected <= plan.durations["approach"] * (1.0 + 1e-9)
    assert plan.durations["approach"] == pytest.approx(expected, rel=DEFAULT_GRID_ERROR)


def test_seven_segment_s_curve_with_a_speed_limit(case1):
    v = 0.3
    task = dataclasses.replace(case1, jerk_limit=np.array([5.0, 5.0]), velocity_limit=np.array([v, v]))
    plan = plan_contour(task)
    length, share = _line(case1, "approach")
    expected = s_curve_time(length, 1.0 / share, 5.0 / share, v / share)
    unlimited = s_curve_time(length, 1.0 / share, 5.0 / share)
    assert expected > unlimited * 1.01  # the speed limit binds: seven segments
    assert expected <= plan.durations["approach"] * (1.0 + 1e-9)
    assert plan.durations["approach"] == pytest.approx(expected, rel=DEFAULT_GRID_ERROR)


def test_torque_rate_limited_line_is_the_rate_limited_bang_bang(case1):
    """With M = I the forces' rate is (a1, a3) s''': a torque-rate limit R is a jerk limit R on SIGMA.

    The contact's force needs a ramp (the command must not step at touch-down).
    """
    task = replace_contact(dataclasses.replace(case1, torque_rate_limit=np.array([5.0, 5.0])), ramp=0.02)
    plan = plan_contour(task)
    length, share = _line(case1, "approach")
    expected = s_curve_time(length, 1.0 / share, 5.0 / share)
    assert expected <= plan.durations["approach"] * (1.0 + 1e-9)
    assert plan.durations["approach"] == pytest.approx(expected, rel=DEFAULT_GRID_ERROR)
    samples = plan.sample()
    assert np.abs(samples["tau_rate"]).max() / 5.0 <= 1.0 + 1e-6
    # the torque is continuous: its largest step between neighbouring samples is what its rate allows
    step = np.abs(np.diff(samples["tau"], axis=0)).max(axis=1)
    assert np.all(step <= 5.0 * np.diff(samples["t"]) * (1.0 + 1e-6) + 1e-12)


def test_a_torque_rate_limit_refuses_a_force_that_steps(case1):
    from toppra_contact.exceptions import DynamicsError

    with pytest.raises(DynamicsError, match=r"normal force starts at 1 N.*ramp"):
        plan_contour(dataclasses.replace(case1, torque_rate_limit=np.array([5.0, 5.0])))
