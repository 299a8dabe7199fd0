"""The kernels of planning/_seidel.py one at a time: Seidel's LPs against an independent solver, the passes against toppra's.

tests/test_passes.py holds the whole compiled pass to toppra's on tasks and generated rows; here
each kernel is checked on its own, on small problems, so that the file also runs in pure Python
(``NUMBA_DISABLE_JIT=1``: ``make mutants-seidel``, docs/development.md) in a few seconds:

- ``lp1d`` against the LP's closed form (the tightest row on each side; rows of |a| <= 1e-10
  ignored) and against SciPy's HiGHS (``linprog``), feasibility included;
- ``lp2d`` against HiGHS on random two-variable LPs: the same feasibility and optimum, a point
  inside every row and the box, and the two constraints it names tight there, from any warm
  start; the rows taken in toppra's order (the warm pair first, ``index_map``); its tolerances
  and its degenerate boxes;
- ``_set_next``, ``backward``, ``forward`` and ``parameterize`` against toppra's own pass
  (``SeidelTOPPRA``, its Cython seidel LP) on small random stage rows: to the last bit, as
  the module promises, every outcome code included.

No assertion depends on which of two equally good answers a tie gives: the random problems have a
unique optimum (or the check is on its value), and where the named constraints are checked it is
only that they hold with equality.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from toppra.algorithm.algorithm import ParameterizationReturnCode

from toppra_contact.planning import _seidel as kernels
from toppra_contact.planning import passes

from .conftest import GivenRows

TINY = 1e-10  # _seidel.LP_TINY, written out: the tests state the tolerances themselves


class Interval:
    """The smallest toppra path: only its interval is used by the passes."""

    def __init__(self, grid: np.ndarray) -> None:
        self.path_interval = np.array([grid[0], grid[-1]])


# ---------------------------------------------------------------- lp1d


def closed_form_1d(v0, nrows, a, b, low, high):
    """max (or min) x over a[k] x + b[k] <= 0 and the bounds: the tightest limit on each side."""
    upper, upper_row = high, -2
    lower, lower_row = low, -1
    for k in range(nrows):
        if abs(a[k]) <= TINY:
            continue
        limit = -b[k] / a[k]
        if a[k] > 0 and limit < upper:
            upper, upper_row = limit, k
        elif a[k] < 0 and limit > lower:
            lower, lower_row = limit, k
    if lower > upper:
        return False, None, None
    return (True, upper, upper_row) if v0 >= TINY else (True, lower, lower_row)


def test_lp1d_is_the_tightest_row_and_highs_agrees():
    rng = np.random.default_rng(1)
    directions = [1.0, 2.5e-3, -1.0, 0.0, 5e-11, -5e-11]
    outcomes = set()
    for trial in range(150):
        m = int(rng.integers(0, 6))
        nrows = int(rng.integers(0, m + 1))
        a = rng.normal(size=m) * rng.choice([1.0, 1e-3], size=m)
        b = rng.normal(size=m)
        low, high = -rng.uniform(0.5, 4.0), rng.uniform(0.5, 4.0)
        v0 = directions[trial % len(directions)]
        feasible, x, active = kernels.lp1d(v0, nrows, a, b, low, high)
        expected = closed_form_1d(v0, nrows, a, b, low, high)
        assert bool(feasible) == expected[0], trial
        outcomes.add(expected[0])
        sense = 1.0 if v0 >= TINY else -1.0
        reference = linprog([-sense], A_ub=a[:nrows, None], b_ub=-b[:nrows], bounds=[(low, high)], method="highs")
        assert reference.status == (0 if expected[0] else 2), trial
        if not feasible:
            assert np.isnan(x), trial
            continue
        assert (x, active) == expected[1:], trial
        assert x == pytest.approx(reference.x[0], abs=1e-9), trial
    assert outcomes == {True, False}


def test_lp1d_tolerances_and_rows_beyond_nrows():
    """|a| <= 1e-10 is no row; a direction below 1e-10 (or negative) minimises; a single point is feasible."""
    a = np.array([TINY, -TINY, 2e-10, 1.0, -1.0])
    b = np.array([1.0, 1.0, -1e-10, -3.0, 1.0])  # rows 0, 1 ignored; row 2: x <= 0.5; row 3: x <= 3; row 4: x >= 1
    assert kernels.lp1d(1.0, 3, a, b, -5.0, 5.0) == (True, 0.5, 2)
    assert kernels.lp1d(-1.0, 3, a, b, -5.0, 5.0) == (True, -5.0, -1)
    assert kernels.lp1d(1.0, 2, a, b, -5.0, 5.0) == (True, 5.0, -2)  # rows from nrows on are not read
    assert kernels.lp1d(TINY, 2, a, b, -5.0, 5.0) == (True, 5.0, -2)  # 1e-10 maximises
    assert kernels.lp1d(0.99e-10, 2, a, b, -5.0, 5.0) == (True, -5.0, -1)  # below it minimises
    assert kernels.lp1d(0.0, 2, a, b, -5.0, 5.0) == (True, -5.0, -1)
    assert kernels.lp1d(1.0, 0, a, b, -5.0, 5.0) == (True, 5.0, -2)
    assert kernels.lp1d(1.0, 5, a, b, -5.0, 5.0)[0] is False  # x <= 0.5 and x >= 1
    assert kernels.lp1d(-1.0, 5, a, b, -5.0, 5.0)[0] is False
    only = np.array([1.0, -1.0]), np.array([-1.0, 1.0])  # x <= 1 and x >= 1: one point
    assert kernels.lp1d(1.0, 2, *only, -5.0, 5.0) == (True, 1.0, 0)
    assert kernels.lp1d(-1.0, 2, *only, -5.0, 5.0) == (True, 1.0, 1)
    assert kernels.lp1d(1.0, 0, a, b, 2.0, 2.0) == (True, 2.0, -2)
    feasible, x, _ = kernels.lp1d(1.0, 0, a, b, 2.0, 1.0)
    assert feasible is False and np.isnan(x)


# ---------------------------------------------------------------- lp2d


def work(m):
    """lp2d's work arrays: the index map (m) and the 1-D rows (m + 4)."""
    return np.zeros(m, dtype=np.int64), np.zeros(m + 4), np.zeros(m + 4)


def solve_2d(v, a, b, c, low, high, warm):
    return kernels.lp2d(v[0], v[1], a, b, c, low[0], low[1], high[0], high[1], np.array(warm, dtype=np.int64), *work(a.size))


def named_is_tight(active, u, x, a, b, c, low, high):
    """Row ``active`` (or bound -1..-4: low u, high u, low x, high x) holds with equality at (u, x)."""
    if active >= 0:
        return abs(a[active] * u + b[active] * x + c[active]) <= 1e-9
    value, bound = ((u, low[0]), (u, high[0]), (x, low[1]), (x, high[1]))[-1 - active]
    return abs(value - bound) <= 1e-9


def random_lp2d(rng):
    m = int(rng.integers(1, 7))
    a = rng.normal(size=m)
    b = rng.normal(size=m)
    c = rng.uniform(-1.5, 0.8, size=m)
    low = -rng.uniform(0.2, 3.0, size=2)
    high = rng.uniform(0.2, 3.0, size=2)
    kind = int(rng.integers(0, 4))
    if kind == 0:
        v = rng.normal(size=2)
    elif kind == 1:
        v = np.array([rng.choice([-1e-9, 1e-9]), rng.choice([-1.0, 1.0])])  # the backward pass's objectives
    elif kind == 2:
        v = np.array([rng.choice([-1.0, 1.0]), rng.choice([0.0, 5e-11, -5e-11])])  # x's weight counts as zero
    else:
        v = np.array([rng.choice([0.0, -5e-11]), rng.normal()])
    return v, a, b, c, low, high


def warm_starts(m, rng):
    """Warm starts of every kind: a valid pair (either order), out-of-range or equal entries."""
    pairs = [(-1, -1), (m, 0), (0, m), (-2, 0), (0, -3), (0, 0)]
    if m >= 2:
        w0, w1 = rng.choice(m, size=2, replace=False)
        pairs += [(int(w0), int(w1)), (int(w1), int(w0)), (m - 1, m - 2)]
    return pairs


def test_lp2d_is_highs_optimum_from_any_warm_start():
    rng = np.random.default_rng(2)
    outcomes = set()
    for trial in range(120):
        v, a, b, c, low, high = random_lp2d(rng)
        reference = linprog(-v, A_ub=np.stack([a, b], axis=1), b_ub=-c, bounds=list(zip(low, high)), method="highs")
        assert reference.status in (0, 2), trial
        outcomes.add(reference.status)
        for warm in warm_starts(a.size, rng):
            feasible, u, x, act0, act1 = solve_2d(v, a, b, c, low, high, warm)
            assert bool(feasible) == (reference.status == 0), (trial, warm)
            if not feasible:
                assert np.isnan(u) and np.isnan(x), (trial, warm)
                continue
            assert v[0] * u + v[1] * x == pytest.approx(-reference.fun, abs=1e-8), (trial, warm)
            assert np.all(a * u + b * x + c <= 1e-9), (trial, warm)
            assert low[0] - 1e-12 <= u <= high[0] + 1e-12 and low[1] - 1e-12 <= x <= high[1] + 1e-12, (trial, warm)
            assert act0 != act1, (trial, warm)
            for active in (act0, act1):
                assert -4 <= active < a.size, (trial, warm)
                assert named_is_tight(active, u, x, a, b, c, low, high), (trial, warm, active)
    assert outcomes == {0, 2}


def test_lp2d_takes_the_warm_pair_first():
    """The previous optimum's two rows first (second one first, as toppra), then the others in order."""
    a, b, c = np.ones(5), np.ones(5), -np.ones(5)
    cases = {
        (3, 1): [1, 3, 0, 2, 4], (1, 3): [3, 1, 0, 2, 4], (0, 4): [4, 0, 1, 2, 3], (4, 0): [0, 4, 1, 2, 3],
        (-1, 2): list(range(5)), (2, -1): list(range(5)), (5, 2): list(range(5)), (2, 5): list(range(5)),
        (2, 2): list(range(5)), (-1, -1): list(range(5)),
    }
    for warm, order in cases.items():
        index_map, a_1d, b_1d = work(5)
        kernels.lp2d(1.0, 1.0, a, b, c, -2.0, -2.0, 2.0, 2.0, np.array(warm, dtype=np.int64), index_map, a_1d, b_1d)
        assert index_map.tolist() == order, warm


def test_lp2d_box_corners_and_infeasible_boxes():
    """No row in the way: the corner the objective points to (a weight of 1e-10 or less: the low side)."""
    none = np.zeros(0)
    box = (np.array([-1.0, -2.0]), np.array([3.0, 4.0]))
    assert solve_2d((1.0, 1.0), none, none, none, *box, (0, 1)) == (True, 3.0, 4.0, -2, -4)
    assert solve_2d((-1.0, -1.0), none, none, none, *box, (0, 1)) == (True, -1.0, -2.0, -1, -3)
    assert solve_2d((TINY, 2 * TINY), none, none, none, *box, (0, 1)) == (True, -1.0, 4.0, -1, -4)
    assert solve_2d((1.0, TINY), none, none, none, *box, (0, 1)) == (True, 3.0, -2.0, -2, -3)
    a, b, c = np.array([1.0]), np.array([1.0]), np.array([-100.0])  # a row that holds throughout
    assert solve_2d((1.0, 1.0), a, b, c, *box, (0, 1)) == (True, 3.0, 4.0, -2, -4)
    assert solve_2d((1.0, 1.0), a, b, c, np.array([3.0, 4.0]), np.array([3.0, 4.0]), (0, 1)) == (True, 3.0, 4.0, -2, -4)
    for low, high in (((1.0, 0.0), (0.5, 1.0)), ((0.0, 1.0), (1.0, 0.5))):
        result = solve_2d((1.0, 1.0), a, b, c, np.array(low), np.array(high), (0, 1))
        assert result[0] is False and np.isnan(result[1]) and np.isnan(result[2])


def test_lp2d_tolerances():
    """A row violated by less than 1e-10 is not taken; parallel rows more than 1e-8 apart are infeasible."""
    low, high = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    # u + x <= 2 - d at the corner (1, 1): violated by d
    for d, taken in ((0.5e-10, False), (1e-6, True)):
        result = solve_2d((1.0, 2.0), np.array([1.0]), np.array([1.0]), np.array([-2.0 + d]), low, high, (-1, -1))
        assert result[0] is True and (result[1:3] != (1.0, 1.0)) == taken, d
        if taken:
            assert result[1:] == pytest.approx((1.0 - d, 1.0, 0, -4), abs=1e-15)
    # x <= 0.5 and x >= 0.5 + d: the second is parallel to the first
    for d, feasible in ((5e-9, True), (2e-8, False), (-0.25, True)):
        a, b, c = np.zeros(2), np.array([1.0, -1.0]), np.array([-0.5, 0.5 + d])
        for v in ((1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)):
            result = solve_2d(v, a, b, c, low, high, (-1, -1))
            assert result[0] is feasible, (d, v)
            if feasible and v[1] > 0:
                assert result[2] == pytest.approx(max(0.5, 0.5 + d), abs=1e-15), (d, v)


def test_lp2d_tolerances_at_their_edges():
    """Exactly at each tolerance (numbers whose sums are exact): a row violated by 1e-10 is taken, a row whose
    normal makes 1e-10 (either sign) with the line is parallel to it, parallel rows 1e-8 apart are feasible."""
    box = (np.array([-1.0, -1.0]), np.array([0.0, 1.0]))
    # u + 1e-10 <= 0 at the corner (0, 1): violated by exactly 1e-10
    assert solve_2d((1.0, 1.0), np.array([1.0]), np.zeros(1), np.array([TINY]), *box, (-1, -1)) == (True, -TINY, 1.0, 0, -4)
    box = (np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    # row 0: +-1e-10 x - 3e-11 <= 0, x <= 0.3 or x >= -0.3 scaled down to a normal of 1e-10 across the line
    # u = 0.5 (row 1), which the corner violates: not a limit on that line
    for sign in (1.0, -1.0):
        a, b, c = np.array([0.0, 1.0]), np.array([sign * TINY, 0.0]), np.array([-3e-11, -0.5])
        assert solve_2d((1.0, sign), a, b, c, *box, (-1, -1)) == (True, 0.5, sign, 1, -4 if sign > 0 else -3), sign
    # x <= 0 (row 0), then x >= 1e-8 (row 1): parallel, exactly 1e-8 apart
    a, b, c = np.zeros(2), np.array([1.0, -1.0]), np.array([0.0, 1e-8])
    assert solve_2d((1.0, 1.0), a, b, c, *box, (-1, -1)) == (True, 1.0, 1e-8, 1, -2)


def test_lp2d_fails_where_toppra_s_fails_on_its_one_dimensional_bounds():
    """A box wider than 1e10: the 1-D problem on a row's line ends at its own bounds of +-1e10, which
    toppra's LP reports as infeasible (its signed active row compared with an unsigned k)."""
    a, b, c = np.array([1.0]), np.array([1.0]), np.array([-1.0])
    wide_low, wide_high = np.full(2, -1e12), np.full(2, 1e12)
    assert solve_2d((1.0, 1.0 + 1e-3), a, b, c, wide_low, wide_high, (-1, -1))[0] is False
    assert solve_2d((1.0, 1.0 + 1e-3), a, b, c, wide_low / 1e3, wide_high / 1e3, (-1, -1))[0] is True


# ---------------------------------------------------------------- the passes


def test_set_next_writes_the_stage_s_first_two_rows():
    a, b, c = np.full((3, 4), 7.0), np.full((3, 4), 7.0), np.full((3, 4), 7.0)
    kernels._set_next(a, b, c, 1, 0.25, 0.5, 2.0)
    assert a[1, :2].tolist() == [-0.5, 0.5] and b[1, :2].tolist() == [-1.0, 1.0] and c[1, :2].tolist() == [0.5, -2.0]
    a[1, :2] = b[1, :2] = c[1, :2] = 7.0
    assert (a == 7.0).all() and (b == 7.0).all() and (c == 7.0).all()  # nothing else written


def random_rows(rng, n, m, scale=1.0):
    """Constraints |a u + b x + c| <= 1 (m rows) on n stages of a random grid, sometimes with u and x bounds;
    u and x of order ``scale``."""
    grid = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 1.0, n))])
    a = rng.normal(size=(n + 1, m)) / scale
    b = (rng.normal(size=(n + 1, m)) + rng.uniform(-0.5, 1.5)) / scale
    c = rng.uniform(-1.2, 1.2, (n + 1, m)) * rng.choice([0.5, 1.0])
    constraints = [GivenRows(a, b, c, np.vstack([np.eye(m), -np.eye(m)]), np.ones(2 * m))]
    if rng.random() < 0.4:
        constraints.append(
            GivenRows(np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.eye(1), np.ones(1),
                      ubound=np.stack([-rng.uniform(0.1, 5.0, n + 1), rng.uniform(0.1, 5.0, n + 1)], axis=1) * scale,
                      xbound=np.stack([np.zeros(n + 1), rng.uniform(0.5, 20.0, n + 1)], axis=1) * scale)
        )
    return constraints, grid


def arrays(rows):
    """The stage rows as the kernels take them, copies (the passes write the first two columns)."""
    return rows.a.copy(), rows.b.copy(), rows.c.copy(), rows.low, rows.high, rows.deltas


def test_backward_is_toppras_controllable_sets():
    rng = np.random.default_rng(3)
    outcomes = set()
    for trial in range(40):
        n, m = int(rng.integers(2, 9)), int(rng.integers(1, 4))
        constraints, grid = random_rows(rng, n, m)
        sd_min = float(rng.choice([0.0, 0.0, 0.3]))
        sd_max = sd_min + float(rng.choice([0.0, 0.5]))
        reference = passes.SeidelTOPPRA(constraints, Interval(grid), grid).compute_controllable_sets(sd_min, sd_max)
        rows = passes.stage_rows(constraints, Interval(grid), grid)
        K, ok = kernels.backward(*arrays(rows), sd_min**2, sd_max**2)
        np.testing.assert_array_equal(K, reference, err_msg=str(trial))
        assert bool(ok) == (not np.isnan(reference).any()), trial
        outcomes.add(bool(ok))
    assert outcomes == {True, False}


def test_backward_breaks_ties_in_x_by_a_1e_9_weight_on_u():
    """x_lower maximises 1e-9 u - x, x_upper x - 1e-9 u: on the edges x = 1 + s u and x = 2 + s u of a slope
    s = 7.5e-10 (below the weight), u in [-1, 1], the ends at u = 1 and u = -1: K_0 = [1 + s, 2 - s]."""
    s = 7.5e-10
    grid = np.array([0.0, 0.1])
    rows = np.array([[s, -1.0, 1.0], [-s, 1.0, -2.0]])  # x >= 1 + s u, x <= 2 + s u
    a, b, c = (np.tile(rows[:, k], (2, 1)) for k in range(3))
    constraints = [GivenRows(a, b, c, np.eye(2), np.zeros(2), ubound=np.tile([-1.0, 1.0], (2, 1)))]
    stage = passes.stage_rows(constraints, Interval(grid), grid)
    K, ok = kernels.backward(*arrays(stage), 0.0, 100.0)
    assert ok and K[0] == pytest.approx([1.0 + s, 2.0 - s], rel=0.0, abs=1e-15)
    np.testing.assert_array_equal(K, passes.SeidelTOPPRA(constraints, Interval(grid), grid).compute_controllable_sets(0.0, 10.0))


def test_backward_stops_where_one_end_of_a_set_is_not_found():
    """A row of small norm: on its line the 1-D problem of x_lower reaches its own bound (toppra's failure, see
    above), x_upper's does not: K_1 = [NaN, 1e8], the pass stops there (K_0 untouched) and says so, as toppra's."""
    grid = np.array([0.0, 0.5, 1.0])
    a, b, c = (np.full((3, 1), value) for value in (-3e-5, -4e-5, -2.3e-4))
    constraints = [GivenRows(a, b, c, np.eye(1), np.zeros(1))]
    rows = passes.stage_rows(constraints, Interval(grid), grid)
    K, ok = kernels.backward(*arrays(rows), 0.0, 1e8)
    assert not ok and np.isnan(K[1, 0]) and K[1, 1] == 1e8 and K[0].tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(K, passes.SeidelTOPPRA(constraints, Interval(grid), grid).compute_controllable_sets(0.0, 1e4))


def test_parameterize_is_toppras_pass():
    """K, x = sd^2 and u = sdd to the last bit, and the outcome: planned, uncontrollable, or x_0 outside K_0."""
    rng = np.random.default_rng(4)
    codes = set()
    for trial in range(60):
        n, m = int(rng.integers(2, 9)), int(rng.integers(1, 4))
        constraints, grid = random_rows(rng, n, m)
        sd_start, sd_end = (0.0, 0.0) if trial % 3 else (float(rng.uniform(0.0, 1.5)), float(rng.uniform(0.0, 1.5)))
        reference = passes.SeidelTOPPRA(constraints, Interval(grid), grid)
        sdd, sd, _, K_ref = reference.compute_parameterization(sd_start, sd_end, return_data=True)
        rows = passes.stage_rows(constraints, Interval(grid), grid)
        K, x, u, code = kernels.parameterize(*arrays(rows), sd_start**2, sd_end**2)
        codes.add(int(code))
        np.testing.assert_array_equal(K, K_ref, err_msg=str(trial))
        if sd is None:  # toppra: uncontrollable, or x_0 outside K_0
            assert code in (kernels.UNCONTROLLABLE, kernels.START_UNCONTROLLABLE), trial
            assert (code == kernels.UNCONTROLLABLE) == bool(np.isnan(K_ref).any()), trial
            assert np.isnan(x).all() and np.isnan(u).all() and x.shape == (n + 1,) and u.shape == (n,), trial
            continue
        assert code == kernels.OK, trial
        np.testing.assert_array_equal(np.sqrt(x), sd, err_msg=str(trial))
        np.testing.assert_array_equal(u, sdd, err_msg=str(trial))
    assert codes == {kernels.OK, kernels.UNCONTROLLABLE, kernels.START_UNCONTROLLABLE}


def test_parameterize_starts_within_toppras_tolerance():
    """x_0 may lie up to 1e-5 outside K_0 (toppra's SMALL): the pass starts there; beyond it, it does not. Above
    K_0, the forward pass lowers x_0 by 1e-8 a try, ten tries at most: 5e-8 above it plans, 5e-6 fails."""
    n = 4
    grid = np.linspace(0.0, 1.0, n + 1)
    # |u| <= 1 and 1 <= x <= 4 at every stage, to x_N = 1: K_i = [1, 3 - i / 2]
    constraints = [GivenRows(np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.eye(1), np.ones(1),
                             ubound=np.tile([-1.0, 1.0], (n + 1, 1)), xbound=np.tile([1.0, 4.0], (n + 1, 1)))]
    rows = passes.stage_rows(constraints, Interval(grid), grid)
    cases = ((1.0 - 0.5e-5, kernels.OK), (1.0 - 2e-5, kernels.START_UNCONTROLLABLE), (3.0 + 5e-8, kernels.OK),
             (3.0 + 5e-6, kernels.FORWARD_FAILED), (3.0 + 2e-5, kernels.START_UNCONTROLLABLE))
    for x0, code in cases:
        sd0 = float(np.sqrt(x0))  # toppra squares the speed it is given
        K, x, u, got = kernels.parameterize(*arrays(rows), sd0**2, 1.0)
        np.testing.assert_array_equal(K, np.stack([np.ones(n + 1), 3.0 - grid * 2.0], axis=1))
        assert got == code, x0
        reference = passes.SeidelTOPPRA(constraints, Interval(grid), grid)
        sdd, sd, _ = reference.compute_parameterization(sd0, 1.0)
        if code == kernels.START_UNCONTROLLABLE:
            assert sd is None and np.isnan(x).all() and np.isnan(u).all(), x0
            continue
        with np.errstate(invalid="ignore"):
            np.testing.assert_array_equal(np.sqrt(x), sd, err_msg=str(x0))
        if code == kernels.OK:
            assert reference.problem_data.return_code == ParameterizationReturnCode.Ok
            np.testing.assert_array_equal(u, sdd)
        else:
            assert np.isnan(x[1:]).all() and reference.problem_data.return_code != ParameterizationReturnCode.Ok
    small = 1e-5
    assert (1.0 - small) + small == 1.0  # exactly at the tolerance: still started
    assert kernels.parameterize(*arrays(rows), 1.0 - small, 1.0)[3] == kernels.OK
    assert kernels.parameterize(*arrays(rows), 3.0 + small, 1.0)[3] == kernels.FORWARD_FAILED


def test_forward_retries_as_toppras():
    """K widened at random stages, so that x is out of reach there: both forward passes lower x and retry
    alike (at most ten times), and give up alike (NaN from there on)."""
    rng = np.random.default_rng(5)
    outcomes = set()
    for trial in range(60):
        n, m = int(rng.integers(3, 9)), int(rng.integers(1, 4))
        scale = 1e-6 if trial % 3 == 0 else 1.0  # x below 1e-5: each retry lowers x by 0.1 %, not by 1e-8
        constraints, grid = random_rows(rng, n, m, scale)
        reference = passes.SeidelTOPPRA(constraints, Interval(grid), grid)
        K = reference.compute_controllable_sets(0.0, 0.0)
        if np.isnan(K).any():
            continue
        tampered = K.copy()
        stages = rng.random(n + 1) < 0.4
        widen = float(rng.choice([0.05, 0.5, 3.0]))
        tampered[stages, 1] = tampered[stages, 1] * (1.0 + widen) + widen * scale
        reference.compute_controllable_sets = lambda sdmin, sdmax: tampered.copy()
        sdd, sd, _ = reference.compute_parameterization(0.0, 0.0)
        if sd is None:
            continue
        rows = passes.stage_rows(constraints, Interval(grid), grid)
        x, u, ok = kernels.forward(*arrays(rows), tampered, 0.0)
        assert ok == (reference.problem_data.return_code == ParameterizationReturnCode.Ok), trial
        outcomes.add(bool(ok))
        with np.errstate(invalid="ignore"):
            np.testing.assert_array_equal(np.sqrt(x), sd, err_msg=str(trial))
        if ok:
            np.testing.assert_array_equal(u, sdd, err_msg=str(trial))
    assert outcomes == {True, False}


def test_forward_a_stage_shorter_than_5e_11_minimises_u():
    """The forward LP maximises 2 delta u, a direction toppra's 1-D LP counts as zero below 1e-10: then it
    takes the lowest u (toppra's own pass alike)."""
    grid = np.array([0.0, 4e-11, 1.0])
    zeros = np.zeros((3, 1))
    constraints = [GivenRows(zeros, zeros, zeros, np.eye(1), np.ones(1), ubound=np.tile([-1.0, 1.0], (3, 1)))]
    K = np.array([[0.0, 10.0], [0.0, 10.0], [0.0, 10.0]])
    rows = passes.stage_rows(constraints, Interval(grid), grid)
    x, u, ok = kernels.forward(*arrays(rows), K, 0.25)
    assert ok and u[0] == -1.0 and u[1] == 1.0
    reference = passes.SeidelTOPPRA(constraints, Interval(grid), grid)
    reference.compute_controllable_sets = lambda sdmin, sdmax: K.copy()
    sdd, sd, _ = reference.compute_parameterization(0.5, 0.0)
    np.testing.assert_array_equal(u, sdd)
    np.testing.assert_array_equal(np.sqrt(x), sd)


def test_forward_clamps_x_into_the_next_set():
    """x_i+1 = x_i + 2 delta u, lowered by min(1e-8, 1e-4 x_i+1), then clamped into K_i+1: here u <= -0.5
    lands it on K_1's lower end, which the margin would have pushed below."""
    m = 2
    a, b, c = np.zeros((2, m)), np.zeros((2, m)), np.zeros((2, m))
    low, high = np.array([[-1.0, -1e8], [-1.0, -1e8]]), np.array([[-0.5, 1e8], [-0.5, 1e8]])
    K = np.array([[0.0, 10.0], [0.5, 2.0]])
    x, u, ok = kernels.forward(a, b, c, low, high, np.array([0.5]), K, 1.0)
    assert ok and x.tolist() == [1.0, 0.5] and u.tolist() == [-0.5]
