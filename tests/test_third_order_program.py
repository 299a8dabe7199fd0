"""The third-order program's row selection (planning/third_order_program.py), on its own.

Each round of the selection solves the program from its start again, so the rows a broken one brings
along decide how many rounds a piece takes: where a limit binds it binds over a stretch of intervals.
"""

from __future__ import annotations

import numpy as np

from toppra_contact.planning.third_order_program import _grow, _pair


def test_a_broken_row_brings_its_limits_rows_within_reach():
    # two limits (groups 0 and 1) on 10 intervals, two Bernstein rows each per interval
    interval = np.tile(np.repeat(np.arange(10), 2), 2)
    group = np.repeat([0, 1], 20)
    broken = np.zeros(40, dtype=bool)
    broken[(group == 0) & (interval == 5)] = [True, False]  # one row of limit 0 at interval 5
    grown = _grow(broken, interval, group, 10, 2)
    assert set(interval[grown]) == {3, 4, 5, 6, 7}  # both rows of each interval within 2 of it
    assert np.all(group[grown] == 0) and grown.sum() == 10  # the other limit's rows stay out
    edge = np.zeros(40, dtype=bool)
    edge[(group == 1) & (interval == 0)] = True
    assert set(interval[_grow(edge, interval, group, 10, 3)]) == {0, 1, 2, 3}  # clipped at the piece's end
    assert not _grow(np.zeros(40, dtype=bool), interval, group, 10, 4).any()
    assert np.array_equal(_grow(broken, interval, group, 10, 0), broken | ((group == 0) & (interval == 5)))


def test_a_selection_fraction_is_one_or_a_pair():
    assert _pair(0.3) == (0.3, 0.3)
    assert _pair((0.8, 0.3)) == (0.8, 0.3)


def test_the_coarse_solves_hint_is_toppras_plan_in_xi_and_sees_the_rest():
    """x = sd^2 / s'^2 with TOPP-RA's sd^2 linear in s: near a rest, where s - s_a ~ xi^3 and TOPP-RA
    accelerates at a constant rate, x grows like 1/(xi - s_a), so the jerk rows there show as broken."""
    from toppra_contact import load_task, plan_contour
    from toppra_contact.planning.rest_map import RestMap
    from toppra_contact.planning.third_order import _topp_point
    from tests.conftest import SIGMA

    second = plan_contour(load_task(SIGMA / "case1.toml"), 500)
    entry = next(tr.s for tr in second.transitions if tr.rest)
    m = RestMap(float(second.gridpoints[0]), entry)  # the approach line, from rest to rest
    xi = np.linspace(m.s_a, m.s_b, 201)
    z = _topp_point(second, m, xi)
    x, u = z[:201], z[201:402]
    s, d1, _, _ = m.derivatives(xi)
    inside = slice(1, -1)
    assert np.allclose(x[inside] * d1[inside] ** 2, np.interp(s, second.gridpoints, second.sd**2)[inside], rtol=1e-12)
    assert np.array_equal(u, 0.5 * np.gradient(x, xi)) and not z[402:].any()
    near = x[1:6]
    assert np.all(np.diff(near) < 0) and near[0] > 3 * near[-1]  # large at the rest, falling like 1/xi
    assert x[0] == x[1] and x[-1] == x[-2]  # s' = 0 at the ends: its neighbour's
