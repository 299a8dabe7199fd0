"""``ContourPlan``'s methods hand their arguments on (planning/trajectory.py): the side asked for at a
gridpoint, ``sample``'s documented defaults (3 points inside each interval, one-sided) and
``two_sided``, ``export``'s rate, ``animate``'s simulation.

Written for the mutants of ``ContourPlan.at``, ``sample``, ``export`` and ``animate`` that the
mutation-testing subset let live (docs/development.md, "Mutation testing"); what the functions behind
them compute is tested in tests/test_export.py, tests/test_animation.py and the samples' tests. One
SIGMA Case 1 plan on 40 gridpoints, made once here: each test calls the method itself.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from toppra_contact import plan_contour
from toppra_contact.planning import animation


@pytest.fixture(scope="module")
def plan(case1_task):
    return plan_contour(case1_task, 40)


def test_at_a_gridpoints_time_each_side_is_its_own_intervals(plan):
    """docs: at a gridpoint's time s'' jumps; side="left" is the interval that ends there, "right" (the default)
    the one that starts there."""
    sdd = plan.sdd
    k = int(np.argmax(np.abs(np.diff(sdd)))) + 1  # the gridpoint of the largest jump of s''
    t = plan.t_grid[k]
    assert abs(sdd[k] - sdd[k - 1]) > 0.1
    assert plan.at(t, "left")["sdd"] == pytest.approx(sdd[k - 1], rel=1e-12)
    assert plan.at(t, "right")["sdd"] == pytest.approx(sdd[k], rel=1e-12)
    assert plan.at(t)["sdd"] == pytest.approx(sdd[k], rel=1e-12)


def test_sample_takes_three_points_inside_each_interval_by_default(plan):
    """docs: every gridpoint and ``inner`` (default 3) points evenly in time inside each interval: 4 N + 1 rows,
    at t_i + j (t_i+1 - t_i) / 4."""
    n = plan.gridpoints.size - 1
    samples = plan.sample()
    assert samples["t"].size == 4 * n + 1
    t = plan.t_grid
    expected = np.append((t[:-1, None] + np.arange(4) / 4.0 * np.diff(t)[:, None]).ravel(), t[-1])
    np.testing.assert_allclose(samples["t"], expected, rtol=1e-12, atol=1e-12)
    assert plan.sample(1)["t"].size == 2 * n + 1


def test_sample_two_sided_has_both_limits_at_every_interior_gridpoint(plan):
    """docs: with ``two_sided``, both one-sided limits at every interior gridpoint, left first: (3 + 2) N rows,
    the interval before's s'' then the interval after's at each interior gridpoint's time."""
    n = plan.gridpoints.size - 1
    samples = plan.sample(two_sided=True)
    assert samples["t"].size == 5 * n
    assert plan.sample(3, True)["t"].size == 5 * n
    sdd = samples["sdd"].reshape(n, 5)
    np.testing.assert_allclose(sdd[:, 0], plan.sdd, rtol=1e-12)  # each interval's own s'' at both its ends
    np.testing.assert_allclose(sdd[:, -1], plan.sdd, rtol=1e-12)
    assert plan.sample(3, False)["t"].size == 4 * n + 1


def test_export_writes_at_the_rate_asked_for(plan, tmp_path):
    """docs/usage.md: ``plan.export(FILE, rate=...)``: rows at t = k / rate, the last holding the end at rest."""
    written = plan.export(tmp_path / "plan.csv", 250.0)
    with open(tmp_path / "plan.csv", newline="") as stream:
        t = np.array([float(row["t"]) for row in csv.DictReader(stream)])
    k = np.arange(int(np.ceil(plan.tf * 250.0)) + 1)
    np.testing.assert_array_equal(t, k / 250.0)
    assert written["rate"] == 250.0 and written["rows"] == t.size


def test_animate_hands_the_plan_the_file_and_the_simulation_to_the_page(plan, tmp_path, monkeypatch):
    """``plan.animate(path, simulation)`` is ``animate_plan(plan, path, simulation)``: its page (tests/test_animation.py
    checks what the page holds) is stubbed here."""
    calls = []
    monkeypatch.setattr(animation, "animate_plan", lambda *args: calls.append(args) or tmp_path / "page.html")
    simulation = object()
    assert plan.animate(tmp_path / "a.html", simulation) == tmp_path / "page.html"
    assert plan.animate(tmp_path / "b.html") == tmp_path / "page.html"
    assert calls == [(plan, tmp_path / "a.html", simulation), (plan, tmp_path / "b.html", None)]
