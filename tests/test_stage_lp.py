"""planning/passes.py's Python side: the stage LPs it assembles, and its wrappers of the compiled passes.

References: toppra's own seidel solver wrapper on the same constraint objects (each stage's LP
solved by ``seidelWrapper.solve_stagewise_optim`` against SciPy's HiGHS on the rows
``stage_rows`` assembled), and toppra's own ``TOPPRA.compute_parameterization`` and
``compute_controllable_sets`` (as :class:`~toppra_contact.planning.passes.SeidelTOPPRA` runs
them) for the passes; plus the closed form of the simplest problem, |u| <= 1 from rest to rest
on [0, 1]: x = 2 min(s, 1 - s). Small grids and rows written by hand: a second or so in all
(tests/test_passes.py compares the passes on every shipped task, outside the fast subset).
"""

from __future__ import annotations

import numpy as np
import pytest
import toppra
from scipy.optimize import linprog
from toppra.algorithm.algorithm import ParameterizationReturnCode
from toppra.constraint import ConstraintType

from toppra_contact.exceptions import SolverError
from toppra_contact.planning import passes

from .conftest import GivenRows


class Interval:
    """The smallest toppra path: the passes read only its interval."""

    def __init__(self, grid: np.ndarray) -> None:
        self.path_interval = np.array([grid[0], grid[-1]])


def unit_box(n: int) -> GivenRows:
    """|u| <= 1 at every one of n stages (a = 1, b = c = 0, F = (1, -1), h = 1)."""
    one, zero = np.ones((n, 1)), np.zeros((n, 1))
    return GivenRows(one, zero, zero, np.array([[1.0], [-1.0]]), np.ones(2))


def mixed_constraints(n: int, seed: int = 0) -> list[GivenRows]:
    """Three kinds at once: identical boxes |a u + b x + c| <= 1 of two joints; rows with their own F and h at each
    stage (identical = False, three rows of a joint); bounds alone (no rows) on u and on x that bind somewhere."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 2))
    b = rng.uniform(0.2, 1.5, (n, 2))
    c = rng.uniform(-0.4, 0.4, (n, 2))
    box = GivenRows(a, b, c, np.vstack([np.eye(2), -np.eye(2)]), np.ones(4))
    F = rng.normal(size=(n, 3, 1))
    h = rng.uniform(0.5, 2.0, (n, 3))
    own = GivenRows(rng.normal(size=(n, 1)), rng.uniform(0.1, 1.0, (n, 1)), rng.uniform(-0.2, 0.2, (n, 1)), F, h,
                   identical=False)
    ubound = np.stack([-rng.uniform(0.2, 0.6, n), rng.uniform(0.2, 0.6, n)], axis=1)
    xbound = np.stack([np.zeros(n), rng.uniform(0.3, 0.8, n)], axis=1)
    bounds = GivenRows(None, None, None, None, None, ubound=ubound, xbound=xbound)
    return [box, own, bounds]


def _stage_lp(rows: passes.StageRows, i: int, g: np.ndarray, x_lo: float, x_hi: float, xn_lo: float, xn_hi: float):
    """min g . (u, x) over stage i's rows (from column 2 on) and bounds, and x_i+1 = x + 2 delta u in [xn_lo, xn_hi]."""
    A = np.column_stack([rows.a[i, 2:], rows.b[i, 2:]])
    rhs = -rows.c[i, 2:]
    if i < rows.deltas.size:
        d = 2.0 * rows.deltas[i]
        A, rhs = np.vstack([A, [d, 1.0], [-d, -1.0]]), np.concatenate([rhs, [xn_hi, -xn_lo]])
    bounds = [(rows.low[i, 0], rows.high[i, 0]), (max(rows.low[i, 1], x_lo), min(rows.high[i, 1], x_hi))]
    return linprog(g, A_ub=A, b_ub=rhs, bounds=bounds, method="highs")


def test_stage_rows_pose_toppras_stage_lps() -> None:
    """At every stage, the LP of stage_rows' rows and bounds (solved by HiGHS) has the optimum of toppra's seidel
    wrapper on the same constraints, for four directions and two windows of x and x_i+1; rows 0 and 1 are left
    blank for the passes, and the steps are the grid's."""
    n = 12
    grid = np.linspace(0.0, 1.0, n) ** 1.3
    constraints = mixed_constraints(n)
    rows = passes.stage_rows(constraints, Interval(grid), grid)
    assert rows.a.shape == rows.b.shape == rows.c.shape == (n, 2 + 4 + 3) and rows.low.shape == rows.high.shape == (n, 2)
    np.testing.assert_array_equal(rows.a[:, :2], 0.0)
    np.testing.assert_array_equal(rows.c[:, :2], 0.0)
    np.testing.assert_allclose(rows.deltas, np.diff(grid), rtol=0.0, atol=0.0)
    wrapper = toppra.solverwrapper.seidelWrapper(constraints, Interval(grid), grid, solve_lp1d=True)
    wrapper.setup_solver()
    solved = 0
    for i in range(n):
        for g in ([1.0, 0.0], [-1.0, 0.0], [0.0, -1.0], [0.3, 1.0]):
            for window in ((0.0, 5.0, 0.0, 5.0), (0.05, 0.3, 0.1, 0.2)):
                g = np.array(g)
                theirs = wrapper.solve_stagewise_optim(i, None, g, *window)
                ours = _stage_lp(rows, i, g, *window)
                if np.isnan(theirs[0]):
                    assert ours.status == 2, (i, g, window)  # infeasible for both
                    continue
                assert ours.status == 0, (i, g, window)
                assert ours.fun == pytest.approx(g @ theirs[:2], rel=1e-7, abs=1e-9), (i, g, window)
                solved += 1
    assert solved > 4 * n  # most stages are feasible in both windows


def test_bounds_keep_the_tighter_of_the_box_and_the_constraints() -> None:
    """u and x bounds: each constraint's bound where it is strictly inside the running box (1e8 to start with);
    two constraints' bounds, the tighter wins either way round."""
    n = 4
    grid = np.linspace(0.0, 1.0, n)
    wide = np.array([[-2.0, 3.0]] * n)
    narrow = np.array([[-1.0, 1.0], [-0.5, 4.0], [-3.0, 0.5], [-1.0, 2.0]])
    for order in ((wide, narrow), (narrow, wide)):
        constraints = [GivenRows(None, None, None, None, None, ubound=u, xbound=u + 3.0) for u in order]
        rows = passes.stage_rows(constraints, Interval(grid), grid)
        np.testing.assert_array_equal(rows.low[:, 0], [-1.0, -0.5, -2.0, -1.0])
        np.testing.assert_array_equal(rows.high[:, 0], [1.0, 3.0, 0.5, 2.0])
        np.testing.assert_array_equal(rows.low[:, 1], [2.0, 2.5, 1.0, 2.0])
        np.testing.assert_array_equal(rows.high[:, 1], [4.0, 6.0, 3.5, 5.0])
        assert rows.a.shape == (n, 2)  # bounds alone add no rows
    rows = passes.stage_rows([unit_box(n)], Interval(grid), grid)
    np.testing.assert_array_equal(rows.low, -passes.VARIABLE_BOUND)
    np.testing.assert_array_equal(rows.high, passes.VARIABLE_BOUND)
    np.testing.assert_array_equal(rows.a[:, 2:], [[1.0, -1.0]] * n)
    np.testing.assert_array_equal(rows.c[:, 2:], -1.0)


def test_only_canonical_linear_constraints_are_taken() -> None:
    grid = np.linspace(0.0, 1.0, 3)
    other = unit_box(3)
    other.constraint_type = ConstraintType.CanonicalConic
    with pytest.raises(SolverError, match="^the compiled TOPP-RA pass takes canonical linear constraints only, not "):
        passes.stage_rows([unit_box(3), other], Interval(grid), grid)


def _both(constraints, grid):
    path = Interval(grid)
    return passes.SeidelTOPPRA(constraints, path, grid), passes.CompiledTOPPRA(constraints, path, grid)


@pytest.mark.parametrize("sd_start, sd_end", [(0.0, 0.0), (0.3, 0.5), (0.6, 0.0)])
def test_the_passes_are_toppras_from_and_to_any_speed(sd_start: float, sd_end: float) -> None:
    """compute_parameterization on the mixed rows and on |u| <= 1: sdd, sd, K and the return code as toppra's;
    |u| <= 1 from rest to rest is also x = 2 min(s, 1 - s) (to toppra's margins, 1e-4 of x)."""
    for constraints, grid in ((mixed_constraints(15, 2), np.linspace(0.0, 2.0, 15)), ([unit_box(41)], np.linspace(0.0, 1.0, 41))):
        reference, compiled = _both(constraints, grid)
        expected = reference.compute_parameterization(sd_start, sd_end, return_data=True)
        got = compiled.compute_parameterization(sd_start, sd_end, return_data=True)
        assert compiled.problem_data.return_code == reference.problem_data.return_code == ParameterizationReturnCode.Ok
        for name, x, y in zip(("sdd", "sd", "v", "K"), expected, got):
            assert x.shape == y.shape, name
            np.testing.assert_allclose(y, x, rtol=0.0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(compiled.problem_data.K, got[3], rtol=0.0, atol=0.0)
        np.testing.assert_array_equal(compiled.problem_data.sd_vec, got[1])
        np.testing.assert_array_equal(compiled.problem_data.sdd_vec, got[0])
        assert got[1][0] == pytest.approx(sd_start, abs=1e-6) and got[1][-1] == pytest.approx(sd_end, abs=1e-6)
        short = compiled.compute_parameterization(sd_start, sd_end)
        assert len(short) == 3 and np.array_equal(short[1], got[1])
    reference, compiled = _both([unit_box(41)], np.linspace(0.0, 1.0, 41))
    sd = compiled.compute_parameterization(0.0, 0.0)[1]
    s = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(sd**2, 2.0 * np.minimum(s, 1.0 - s), rtol=1e-3, atol=1e-6)


def test_controllable_sets_are_toppras() -> None:
    """The backward pass alone, from K_N = [0.04, 0.25] (sd_N in [0.2, 0.5]): toppra's compute_controllable_sets."""
    grid = np.linspace(0.0, 2.0, 15)
    constraints = mixed_constraints(15, 2)
    reference, compiled = _both(constraints, grid)
    expected = reference.compute_controllable_sets(0.2, 0.5)
    got = passes.controllable_sets(compiled.rows, 0.04, 0.25)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)
    assert got[-1].tolist() == [0.04, 0.25]


def test_uncontrollable_paths_fail_as_toppras() -> None:
    """Rows with no rest at stage 0 (x >= 0.5 there): from rest the start is uncontrollable, K kept in the data;
    rows that shut stage 5 (x <= -1): uncontrollable, K with NaN and none kept. toppra's codes and tuples both."""
    n = 11
    grid = np.linspace(0.0, 1.0, n)
    a, b, c = np.ones((n, 1)), np.zeros((n, 1)), np.zeros((n, 1))
    box = GivenRows(a, b, c, np.array([[1.0], [-1.0]]), np.ones(2))
    floor = np.stack([np.zeros(n), np.full(n, 10.0)], axis=1)
    floor[0, 0] = 0.5
    shut = floor.copy()
    shut[0, 0], shut[5] = 0.0, [-2.0, -1.0]
    for xbound, kept in ((floor, True), (shut, False)):
        constraints = [box, GivenRows(None, None, None, None, None, xbound=xbound)]
        reference, compiled = _both(constraints, grid)
        expected = reference.compute_parameterization(0.0, 0.0, return_data=True)
        got = compiled.compute_parameterization(0.0, 0.0, return_data=True)
        assert compiled.problem_data.return_code == reference.problem_data.return_code
        assert compiled.problem_data.return_code == ParameterizationReturnCode.FailUncontrollable
        assert got[:3] == (None, None, None) == expected[:3]
        np.testing.assert_array_equal(np.isnan(got[3]), np.isnan(expected[3]))
        finite = ~np.isnan(expected[3])
        np.testing.assert_allclose(got[3][finite], expected[3][finite], rtol=0.0, atol=1e-12)
        assert compiled.compute_parameterization(0.0, 0.0) == (None, None, None)
        if kept:
            assert got[3][0, 0] == pytest.approx(0.5)
            np.testing.assert_array_equal(compiled.problem_data.K, got[3])
        else:
            assert np.isnan(got[3][5]).all() and np.isnan(got[3]).sum() == 2  # the first empty set, going back
            assert getattr(compiled.problem_data, "K", None) is None


def test_a_forward_failure_is_toppras_unknown_error(monkeypatch) -> None:
    """The kernels' FORWARD_FAILED (x NaN from where it failed): sd with NaN there and toppra's ErrUnknown."""
    grid = np.linspace(0.0, 1.0, 5)
    _, compiled = _both([unit_box(5)], grid)
    K = np.array([[0.0, 1.0]] * 5)
    x = np.array([0.0, 0.5, np.nan, np.nan, np.nan])
    monkeypatch.setattr(passes, "solve_passes", lambda rows, a, b: passes.PassResult(K, x, np.zeros(4), passes.FORWARD_FAILED))
    sdd, sd, v, got_K = compiled.compute_parameterization(0.0, 0.0, return_data=True)
    assert compiled.problem_data.return_code == ParameterizationReturnCode.ErrUnknown
    np.testing.assert_array_equal(sd, np.sqrt(x))
    assert v.shape == (4, 0) and got_K is K


def test_negative_speeds_are_refused() -> None:
    grid = np.linspace(0.0, 1.0, 5)
    _, compiled = _both([unit_box(5)], grid)
    for start, end in ((-0.1, 0.0), (0.0, -0.1)):
        with pytest.raises(toppra.exceptions.BadInputVelocities, match=r"^Negative path velocities: .*\(" + f"{start}, {end}"):
            compiled.compute_parameterization(start, end)
        with pytest.raises(SolverError, match=f"^path velocities must not be negative: sd_start = {start}, sd_end = {end}$"):
            passes.solve_passes(compiled.rows, start, end)


def test_the_compiled_instance_takes_only_a_grid_over_the_whole_path() -> None:
    """Increasing gridpoints from the path's start to its end: others are refused; the instance keeps copies."""
    grid = np.linspace(0.0, 1.0, 5)
    for bad in (grid[::-1], np.array([0.0, 0.5, 0.5, 1.0]), np.linspace(0.1, 1.0, 5), np.linspace(0.0, 0.9, 5)):
        with pytest.raises(SolverError, match="^the gridpoints must increase and span the path's interval$"):
            passes.CompiledTOPPRA([unit_box(bad.size)], Interval(grid), bad)
    mine = grid.copy()
    instance = passes.CompiledTOPPRA([unit_box(5)], Interval(grid), mine)
    mine[2] = 7.0
    assert instance.gridpoints[2] == 0.5 and instance.problem_data.gridpoints[2] == 0.5
    assert instance._N == 4 and instance.parametrizer is toppra.parametrizer.ParametrizeSpline


def test_toppras_wrapper_is_built_when_asked_for() -> None:
    """CompiledTOPPRA.solver_wrapper: toppra's seidel wrapper on the same constraints, built once; settable."""
    grid = np.linspace(0.0, 1.0, 5)
    _, compiled = _both([unit_box(5)], grid)
    wrapper = compiled.solver_wrapper
    assert isinstance(wrapper, toppra.solverwrapper.seidelWrapper) and compiled.solver_wrapper is wrapper
    assert wrapper.get_no_stages() == 4
    compiled.solver_wrapper = None
    assert compiled.solver_wrapper is not wrapper


class PathRows(GivenRows):
    """|u| <= the path's ``reach`` at every stage: rows read from the path they are given."""

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        n = len(gridpoints)
        return np.ones((n, 1)), np.zeros((n, 1)), np.zeros((n, 1)), np.array([[1.0], [-1.0]]), np.full(2, path.reach), None, None


def test_seidel_toppra_is_toppras_own() -> None:
    """SeidelTOPPRA: toppra's TOPPRA with solver_wrapper="seidel", the same numbers (rows that read the path too)."""
    grid = np.linspace(0.0, 2.0, 15)
    path = Interval(grid)
    path.reach = 0.7
    constraints = mixed_constraints(15, 3) + [PathRows(None, None, None, None, None)]
    ours = passes.SeidelTOPPRA(constraints, path, grid)
    theirs = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel")
    for x, y in zip(ours.compute_parameterization(0.2, 0.1, return_data=True), theirs.compute_parameterization(0.2, 0.1, return_data=True)):
        np.testing.assert_array_equal(x, y)
    assert isinstance(ours.solver_wrapper, toppra.solverwrapper.seidelWrapper)


def test_the_instance_is_compiled_once_it_pays(monkeypatch) -> None:
    """toppra's pass until COMPILE_AFTER_STAGES stages have been solved in the process (these included), or
    once the kernels are loaded; use_compiled(True / False) overrides, None gives the choice back."""
    monkeypatch.setattr(passes, "_KERNELS", None)
    monkeypatch.setattr(passes, "_stages_by_toppra", 0)
    monkeypatch.setattr(passes, "_policy", None)
    limit = passes.COMPILE_AFTER_STAGES
    assert not passes.compiled_pays(limit - 10) and passes._stages_by_toppra == limit - 10
    assert not passes.compiled_pays(9) and passes._stages_by_toppra == limit - 1
    assert passes.compiled_pays(1) and passes._stages_by_toppra == limit - 1
    monkeypatch.setattr(passes, "_stages_by_toppra", 0)
    assert passes.compiled_pays(limit)
    grid = np.linspace(0.0, 1.0, 5)
    assert isinstance(passes.toppra_instance([unit_box(5)], Interval(grid), grid), passes.SeidelTOPPRA)
    assert passes._stages_by_toppra == 4  # len(gridpoints) - 1 stages counted
    passes.use_compiled(True)
    assert isinstance(passes.toppra_instance([unit_box(5)], Interval(grid), grid), passes.CompiledTOPPRA)
    passes.use_compiled(False)
    monkeypatch.setattr(passes, "_stages_by_toppra", limit)
    assert not passes.compiled_pays(1)
    passes.use_compiled(None)
    assert passes.compiled_pays(1)
    monkeypatch.setattr(passes, "_stages_by_toppra", 0)
    kernels = passes.load_kernels()
    assert passes._KERNELS is kernels and passes.load_kernels() is kernels
    assert passes.compiled_pays(1) and passes._stages_by_toppra == 0


def test_the_passes_go_from_rest_to_rest_by_default() -> None:
    """solve_passes(rows) with no speeds given: |u| <= 1 on [0, 1] from rest to rest, x = 2 min(s, 1 - s) (to
    toppra's margins), x_0 = x_N = 0 and the outcome OK."""
    s = np.linspace(0.0, 1.0, 41)
    result = passes.solve_passes(passes.stage_rows([unit_box(41)], Interval(s), s))
    assert result.code == passes.OK and result.x[0] == 0.0 and result.x[-1] == 0.0
    np.testing.assert_allclose(result.x, 2.0 * np.minimum(s, 1.0 - s), rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(result.K[-1], [0.0, 0.0], atol=0.0)


def test_only_the_identity_is_taken_as_it_is() -> None:
    """stage_rows takes a constraint's rows as they are where F = I (the speed caps': I v - h is v - h), and by
    their product with F otherwise: the test says yes to I of any size, and no to a permutation, a scaled I, a
    box selector (I over -I, the torque rows'), a non-square F or a vector."""
    assert all(passes._is_identity(np.eye(m)) for m in (1, 3, 30))
    for F in (np.eye(3)[::-1], 2.0 * np.eye(3), np.vstack([np.eye(2), -np.eye(2)]), np.eye(3)[:2], np.eye(3)[:, :2],
              np.ones(1), np.ones((1, 1)) * -1.0):
        assert not passes._is_identity(F), F
