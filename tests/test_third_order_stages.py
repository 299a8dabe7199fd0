"""What the third-order planner's two stages hand each piece's program (planning/third_order.py,
``plan_third_order`` and ``_solve_grid``), on the arguments of ``solve_piece`` recorded.

``solve_piece`` is replaced by a recorder that returns the start as the piece's solution, so no program is
solved: SIGMA's Case 1 under a jerk limit, TOPP-RA on 100 gridpoints, is planned in a few hundredths of a
second. Each call is checked against the documented contract: the piece's rest map; the intervals whose end
is a mark inside the piece (its ramp joints on Case 1, where each limit keeps its end row, as at a
breakpoint); the cap, CAP_MARGIN times TOPP-RA's controllable set (``_cap``, held to that formula in
tests/test_third_order_solve.py); the coarse solve from a quarter of TOPP-RA's speeds with its rows
picked at TOPP-RA's plan (``_topp_point`` at HINT_FRACTION, tests/test_third_order_program.py), the
fine solve from the coarse plan carried to its grid with FINE_SELECT_FRACTION and no hint. Which rows a
solve is given and where it starts change its rounds, not its optimum, so the plans alone (the S-curve
tests) do not see them.

Written for survivors of ``_solve_grid``, ``plan_third_order`` and ``_guess`` (docs/development.md,
"Mutation testing").
"""

from __future__ import annotations

import dataclasses
import inspect
from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact import load_task, plan_contour
from toppra_contact.planning import third_order
from toppra_contact.planning import third_order_program as tp
from toppra_contact.planning.rest_map import RestMap

from .conftest import SIGMA


@pytest.fixture
def recorded(monkeypatch):
    """The arguments of every ``solve_piece`` call (defaults filled in), each answered with its start."""
    calls = []
    signature = inspect.signature(tp.solve_piece)

    def record(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        call = dict(bound.arguments)
        calls.append(call)
        x, u, m = call["start"]
        n = call["xi"].size - 1
        return tp.PieceSolution(call["rest_map"], call["xi"], x, np.zeros(n + 1) if u is None else u,
                                np.zeros(n) if m is None else m, np.zeros(n))

    monkeypatch.setattr(third_order, "solve_piece", record)
    monkeypatch.setattr(third_order, "INNER_GRIDPOINTS", 100)
    monkeypatch.setattr(third_order, "COARSE_GRIDPOINTS", 20)
    return calls


def jerk_task():
    return dataclasses.replace(load_task(SIGMA / "case1.toml"), jerk_limit=np.array([5.0, 5.0]))


def check_call(call, plan, k):
    """The call for piece k: its own rest map, the intervals ending at its ramp joints, its cap."""
    m, xi = call["rest_map"], call["xi"]
    assert m is plan.law.maps[k]
    assert m.joints.size == 2 and np.isin(m.joints, xi).all()  # Case 1's marks inside a piece: its two ramp joints
    assert isinstance(call["breaks"], np.ndarray)
    assert call["breaks"].tolist() == [int(np.flatnonzero(xi == j)[0]) - 1 for j in m.joints]
    np.testing.assert_array_equal(call["x_cap"], third_order._cap(plan.second_order, m, xi))
    assert np.isfinite(call["x_cap"][1:-1]).all() and np.isinf(call["x_cap"][[0, -1]]).all()


def test_the_coarse_and_the_fine_solves_are_given_their_pieces_rows_caps_starts_and_selections(recorded):
    """60 gridpoints: a coarse solve of three gridpoints a mark (30), then the fine one on 60."""
    plan = plan_contour(jerk_task(), 60)
    second = plan.second_order
    assert len(recorded) == 6 and len(plan.law.maps) == 3
    coarse, fine = recorded[:3], recorded[3:]
    assert sum(c["xi"].size - 1 for c in coarse) == 29 and sum(c["xi"].size - 1 for c in fine) == 59
    for k, call in enumerate(coarse):
        check_call(call, plan, k)
        m, xi = call["rest_map"], call["xi"]
        x, u, bump = call["start"]
        np.testing.assert_array_equal(x, third_order._guess(second, m, xi))
        assert u is None and bump is None
        assert call["select"] == tp.SELECT_FRACTION  # the default: its rows come from the hint
        point, fraction = call["hint"]
        np.testing.assert_array_equal(point, third_order._topp_point(second, m, xi))
        assert fraction == third_order.HINT_FRACTION == 0.8
    for k, call in enumerate(fine):
        check_call(call, plan, k)
        carried = third_order._interpolated(plan.coarse_solver[k], call["xi"])
        for got, expected in zip(call["start"], carried):
            np.testing.assert_array_equal(got, expected)
        assert call["select"] == third_order.FINE_SELECT_FRACTION == (0.8, 0.3) and call["hint"] is None


def test_a_start_that_stops_inside_a_piece_is_kept_off_rest():
    """Where TOPP-RA's speed is 0 inside a piece the start's x is not 0 (where the time 1/sqrt(x) is infinite)
    but 1e-2 of its largest, then a quarter, as everywhere: (s' / s_xi)^2 clipped to [1e-2, 1] x its largest at
    the ramp joints."""
    second = SimpleNamespace(gridpoints=np.linspace(0.0, 1.0, 201))
    second.sd = np.abs(np.sin(2.0 * np.pi * second.gridpoints))  # 0 at s = 1/2
    m = RestMap(0.0, 1.0)
    xi = np.linspace(0.0, 1.0, 41)
    s, d1, _, _ = m.derivatives(xi)
    assert s[20] == pytest.approx(0.5, abs=1e-12) and d1[20] > 0.0
    s_j, d1_j, _, _ = m.derivatives(m.joints)
    largest = np.max((np.interp(s_j, second.gridpoints, second.sd) / d1_j) ** 2)
    x = third_order._guess(second, m, xi)
    assert x[20] == pytest.approx(0.25e-2 * largest, rel=1e-9)
    assert x.min() >= 0.25e-2 * largest * (1.0 - 1e-12) and x.max() <= 0.25 * largest * (1.0 + 1e-12)
    assert x[0] == x[-1] == pytest.approx(0.25 * largest, rel=1e-12)  # s_xi = 0 at the ends: the largest
