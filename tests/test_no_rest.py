"""Case 1 planned without rest at its kinks (``rest_at_kinks=False``, ``--no-rest``): the warnings, the
impulse (3.2) the plan reports at the entry, and the plan's progress as it is told.

Fast (one plan of Case 1 on 200 even gridpoints, no simulation): in the mutation-testing subset
(docs/development.md), where tests/test_simulate.py's simulated impulse is too slow to be.

The closed form of the entry's impulse on SIGMA (M = I, the tool point is q): with the circle's
phi(p) = |p - c|^2 - r^2, D = 2 (p1 - c), and (3.2) gives xi = -D p'(t1-) / (D M^-1 D^T) =
-D u sd(s1) / |D|^2, where u is the unit direction of the straight approach from the task's start
to its entry on the circle (the path is parameterized by arc length) and sd(s1) the planned speed at the entry.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings

import numpy as np
import pytest

from toppra_contact import ImpactWarning, plan_contour
from toppra_contact.planning.planner import plan_path

#: Case 1's points (5.4) and circle (5.2), as robots/sigma/case1.toml gives them.
START = np.array([0.4, 0.8, 0.0])
ENTRY = np.array([0.1303, 1.0173, 0.0])
CENTER = np.array([0.0, 1.5, 0.0])
GRIDPOINTS = 200


def _naive(task):
    """The task planned without rest, and its ImpactWarnings, in order. Planned in each test, not in a shared
    fixture: mutmut runs only the tests during which a function ran, and a cached fixture runs it once."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_contour(task, GRIDPOINTS, rest_at_kinks=False)
    return plan, [w for w in caught if issubclass(w.category, ImpactWarning)]


def _speed_at(plan, s: float) -> float:
    return float(plan.sd[int(np.flatnonzero(plan.gridpoints == s)[0])])


def _closed_form_impulse(plan, tr, came_from: np.ndarray, center: np.ndarray) -> float:
    """(3.2) on SIGMA after a straight approach from ``came_from``: -D u sd / |D|^2, D = 2 (p - c)."""
    p = plan.joint_path.cartesian.evaluate([tr.s], 0, "left")[0]
    u = (p - came_from) / np.linalg.norm(p - came_from)
    D = 2.0 * (p - center)
    return float(-(D @ u) * _speed_at(plan, tr.s) / (D @ D))


def test_the_entry_reports_the_impulse_of_3_2(case1_task):
    plan, _ = _naive(case1_task)
    entry, exit_ = plan.transitions[0], plan.transitions[1]
    assert not entry.tangent and not entry.rest and not exit_.rest
    assert _speed_at(plan, entry.s) > 0.1  # crossed at speed
    p1 = plan.joint_path.cartesian.evaluate([entry.s], 0, "left")[0]
    # the task's 4-digit entry, put on the circle (radius 0.5)
    assert np.linalg.norm(p1 - ENTRY) < 1e-4 and np.linalg.norm(p1 - CENTER) == pytest.approx(0.5, abs=1e-12)
    xi = _closed_form_impulse(plan, entry, START, CENTER)
    assert xi > 0.1  # the approach runs into the circle
    assert entry.impulse == pytest.approx(xi, rel=1e-9)
    # the exit leaves the surface: no impulse there (the transition's default)
    assert exit_.impulse == 0.0


def test_every_entry_of_two_contacts_gets_its_impulse(two_circles_task):
    """robots/sigma/two_circles.toml without rest: entries are the 1st and 3rd transitions, each with (3.2) on
    its own circle after its own straight approach (the second from the first exit); exits get none."""
    plan, caught = _naive(two_circles_task)
    first, exit1, second, exit2 = plan.transitions
    assert first.impulse == pytest.approx(_closed_form_impulse(plan, first, START, CENTER), rel=1e-9)
    p_exit1 = plan.joint_path.cartesian.evaluate([exit1.s], 0, "right")[0]
    xi2 = _closed_form_impulse(plan, second, p_exit1, np.array([0.9, 1.3, 0.0]))
    assert xi2 > 0.01 and second.impulse == pytest.approx(xi2, rel=1e-9)
    assert exit1.impulse == 0.0 and exit2.impulse == 0.0
    texts = [str(w.message) for w in caught]
    assert len(texts) == 4 and ["impulse xi" in t for t in texts] == [True, False, True, False]


def test_one_warning_per_kink_with_the_entrys_impulse(case1_task):
    """Two ImpactWarnings, in the order of the path: the entry's names its speed and impulse, the
    exit's its speed only; both name Theorem 3.1 and say what the plan is good for."""
    plan, caught = _naive(case1_task)
    assert len(caught) == 2
    entry, exit_ = plan.transitions[0], plan.transitions[1]
    first, second = (str(w.message) for w in caught)
    for text, tr in ((first, entry), (second, exit_)):
        assert text.startswith(f"planned without rest at the kink s = {tr.s:.6g} m: sd = {_speed_at(plan, tr.s):.4g} m/s")
        assert "(Theorem 3.1)" in text and text.endswith("use this plan for impact analysis only")
    assert f"an impact with impulse xi = {entry.impulse:.4g} (3.2)" in first
    assert "impulse" not in second


def test_the_warning_points_at_plan_paths_caller(case1_task):
    """The warning is attributed to the code that called plan_path (stacklevel), not to the planner."""
    plan = plan_contour(case1_task, GRIDPOINTS)  # with rest: no warning, and the joint path to reuse
    joint = plan.joint_path
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan_path(joint, plan.torque_limit, case1_task.contacts[0].normal_force, GRIDPOINTS, rest_at_kinks=False)
    impacts = [w for w in caught if issubclass(w.category, ImpactWarning)]
    assert len(impacts) == 2
    if "MUTANT_UNDER_TEST" not in os.environ:  # mutmut's trampolines add frames between caller and planner
        assert all(w.filename == __file__ for w in impacts)


def test_the_warnings_stacklevel_names_plan_paths_caller_in_the_planners_own_frames(case1_task, monkeypatch):
    """The frame the ImpactWarning's stacklevel names, counted as warnings.warn counts it but over the
    planner's own frames only (not over mutmut's trampolines, which wrap every function under mutation
    testing: two frames of module ``mutmut.*`` per call), is the frame that called plan_path: this test.
    The test above checks the warning's real filename; this one holds under mutmut too."""
    plan = plan_contour(case1_task, GRIDPOINTS)
    joint = plan.joint_path
    named = []

    def recording_warn(message, category=None, stacklevel=1, **kwargs):
        frame = sys._getframe(1)  # the warning's own frame, stacklevel 1
        for _ in range(stacklevel - 1):
            frame = frame.f_back
            while frame.f_globals.get("__name__", "").startswith("mutmut."):
                frame = frame.f_back
        named.append((category, frame.f_code))

    monkeypatch.setattr(warnings, "warn", recording_warn)
    plan_path(joint, plan.torque_limit, case1_task.contacts[0].normal_force, GRIDPOINTS, rest_at_kinks=False)
    monkeypatch.undo()
    codes = [code for category, code in named if category is ImpactWarning]
    this_test = sys._getframe().f_code
    assert len(codes) == 2 and all(code is this_test for code in codes), [code.co_name for code in codes]


def test_with_rest_no_warning_and_no_impulse(case1_task):
    """With rest (the default) the tool stops at both kinks: no ImpactWarning, and every impulse is 0."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_contour(case1_task, GRIDPOINTS)
    assert not [w for w in caught if issubclass(w.category, ImpactWarning)]
    assert all(tr.rest and tr.impulse == 0.0 for tr in plan.transitions)


def test_progress_counts_up_to_the_whole_grid(case1_task):
    """The progress callback gets (done, total): done grows with every call, never beyond total, and ends at it."""
    told: list[tuple[float, float]] = []
    plan_contour(case1_task, GRIDPOINTS, progress=lambda done, total: told.append((done, total)))
    assert len(told) >= 2
    done = np.array([d for d, _ in told])
    totals = {t for _, t in told}
    assert len(totals) == 1 and np.all(np.diff(done) > 0.0) and done[0] > 0.0
    assert done[-1] == pytest.approx(totals.pop(), rel=1e-12)


@pytest.mark.parametrize("alpha", [1e-6, 1e-3])
def test_an_approach_nearly_tangent_to_the_circle_is_an_impact_all_the_same(case1_task, alpha):
    """Case 1 with its straight approach turned to within ``alpha`` rad of the circle's tangent at the entry
    (into the circle): still neither tangent nor at rest without rest at kinks, so an impact (3.2), however
    small. The closed form gives xi = -D u sd / |D|^2 = sin(alpha) sd / (2 r) with u = cos(alpha) t - sin(alpha) n
    (t the ccw tangent, n the outward normal, |D| = 2 r): a tangency test loose enough to call this tangent
    would plan the impact as free. alpha stays two decades or more above the tangency tolerance (1e-8 of
    |D| |P'|), far from any tie."""
    p1 = CENTER + 0.5 * (ENTRY - CENTER) / np.linalg.norm(ENTRY - CENTER)  # the task's entry, on the circle
    n = (p1 - CENTER) / 0.5
    t = np.array([-n[1], n[0], 0.0])  # ccw
    u = np.cos(alpha) * t - np.sin(alpha) * n
    start = p1 - 0.3 * u  # outside the circle all the way: phi grows by 0.3 sin(alpha) |D| + ... away from p1
    task = dataclasses.replace(case1_task, start=start)
    plan, caught = _naive(task)
    entry = plan.transitions[0]
    assert not entry.tangent and not entry.rest
    sd = _speed_at(plan, entry.s)
    assert sd > 0.1  # crossed at speed
    assert entry.impulse == pytest.approx(np.sin(alpha) * sd / (2 * 0.5), rel=1e-6)
    assert entry.impulse == pytest.approx(_closed_form_impulse(plan, entry, start, CENTER), rel=1e-6)
    assert any(f"impulse xi = {entry.impulse:.4g} (3.2)" in str(w.message) for w in caught)
    # with rest (the default) the same entry is a rest point: the approach's direction jumps there by alpha
    rested = plan_contour(task, GRIDPOINTS)
    assert rested.transitions[0].rest and _speed_at(rested, rested.transitions[0].s) == 0.0
