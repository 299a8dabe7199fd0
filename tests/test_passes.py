"""The compiled TOPP-RA passes (planning/passes.py) give toppra's own results on the same rows.

Reference: toppra's ``TOPPRA.compute_parameterization`` with its Cython seidel solver
(``SeidelTOPPRA``), on the very constraint objects, path and grid the planner handed to the
compiled pass: the controllable sets K, sd and sdd must agree to 1e-12 (relative to 1, the
scaled instance's units: planning/scaling.py makes the speeds of order 1), and so must the
return codes, on

- every instance of every shipped task (robots/*/*.toml, as shipped: the coarse first plan of
  the default placement included), and of the task files the tests keep (tests/data/);
- the instances of random SIGMA tasks (tests/test_properties.py's scenarios: any outcome,
  infeasible ones included, whose instances fail in the backward or the forward pass);
- random stage rows straight into both (boxes of random rows and bounds, with and without a
  feasible path through them): the LP's corners that no task reaches.

What was seen: bit-for-bit equality everywhere (the assertion allows 1e-12).
"""

from __future__ import annotations

import dataclasses

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from toppra.algorithm.algorithm import ParameterizationReturnCode

from toppra_contact import ToppraContactError, load_task, plan_contour
from toppra_contact.planning import passes, planner

from .conftest import GivenRows
from .test_properties import SETTINGS, scenarios

ROOT = Path(__file__).resolve().parents[1]
TASK_FILES = sorted(ROOT.glob("robots/*/*.toml")) + sorted((ROOT / "tests" / "data").glob("*.toml"))
TOLERANCE = 1e-12


def assert_same(reference, compiled) -> None:
    """Both instances' compute_parameterization: sdd, sd, K and the return code agree to TOLERANCE."""
    expected = reference.compute_parameterization(0.0, 0.0, return_data=True)
    got = compiled.compute_parameterization(0.0, 0.0, return_data=True)
    assert compiled.problem_data.return_code == reference.problem_data.return_code
    for name, x, y in zip(("sdd", "sd", "v", "K"), expected, got):
        if x is None:
            assert y is None, name
            continue
        assert y is not None and x.shape == y.shape, name
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        finite = ~np.isnan(x)
        np.testing.assert_allclose(y[finite], x[finite], rtol=0.0, atol=TOLERANCE * max(1.0, np.abs(x[finite]).max(initial=0.0)), err_msg=name)


@pytest.fixture
def recorded(monkeypatch):
    """Every instance the planner builds, run compiled, kept for the comparison."""
    instances = []

    def record(constraints, path, gridpoints):
        instance = passes.CompiledTOPPRA(constraints, path, gridpoints)
        instances.append(instance)
        return instance

    monkeypatch.setattr(planner, "toppra_instance", record)
    return instances


def compare_all(instances) -> None:
    assert instances
    for instance in instances:
        reference = passes.SeidelTOPPRA(instance.constraints, instance.path, instance.gridpoints)
        assert_same(reference, passes.CompiledTOPPRA(instance.constraints, instance.path, instance.gridpoints))


@pytest.mark.parametrize("task_file", TASK_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_compiled_pass_is_toppras_on_every_shipped_task(task_file, recorded):
    task = load_task(task_file)
    # a third-order task's TOPP-RA instances are those of the same task without jerk and torque rate (its
    # inner plan, planning/third_order.py): planned so, without the program, which builds none
    task = dataclasses.replace(task, jerk_limit=None, torque_rate_limit=None)
    try:
        plan_contour(task)
    except ToppraContactError:
        pass  # a test task meant to fail: its instances are compared all the same
    compare_all(recorded)


@SETTINGS
@given(scenarios())
def test_compiled_pass_is_toppras_on_random_tasks(sc):
    instances = []

    def record(constraints, path, gridpoints):
        instances.append(passes.CompiledTOPPRA(constraints, path, gridpoints))
        return instances[-1]

    original, planner.toppra_instance = planner.toppra_instance, record
    try:
        plan_contour(sc.task, sc.gridpoints)
    except ToppraContactError:
        pass
    finally:
        planner.toppra_instance = original
    if instances:  # a geometry error comes before any instance
        compare_all(instances)


class Interval:
    """The smallest toppra path: only its interval is used by the passes."""

    def __init__(self, grid: np.ndarray) -> None:
        self.path_interval = np.array([grid[0], grid[-1]])


@st.composite
def stage_problems(draw):
    """Random boxes |a u + b x + c| <= 1 on a random grid, some with u or x bounds; seeds drive numpy."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(2, 60))
    m = draw(st.integers(1, 6))
    grid = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 1.0, n))])
    a = rng.normal(size=(n + 1, m)) * draw(st.sampled_from([1e-12, 1e-3, 1.0, 1e3]))
    b = rng.normal(size=(n + 1, m)) + draw(st.floats(-1.0, 2.0))
    c = rng.uniform(-1.2, 1.2, (n + 1, m)) * draw(st.sampled_from([0.0, 0.5, 1.0]))
    if draw(st.booleans()):  # a parallel pair of rows, as the box's two sides are: toppra's parallel case
        a[:, -1] = a[:, 0]
        b[:, -1] = b[:, 0]
    F = np.vstack([np.eye(m), -np.eye(m)])
    constraints = [GivenRows(a, b, c, F, np.ones(2 * m))]
    if draw(st.booleans()):
        lo = -rng.uniform(0.1, 10.0, n + 1)
        constraints.append(
            GivenRows(np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.zeros((n + 1, 1)), np.eye(1), np.ones(1),
                      ubound=np.stack([lo, rng.uniform(0.1, 10.0, n + 1)], axis=1),
                      xbound=np.stack([np.zeros(n + 1), rng.uniform(0.5, 50.0, n + 1)], axis=1))
        )
    return constraints, grid


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(stage_problems())
def test_compiled_pass_is_toppras_on_random_rows(problem):
    constraints, grid = problem
    path = Interval(grid)
    assert_same(passes.SeidelTOPPRA(constraints, path, grid), passes.CompiledTOPPRA(constraints, path, grid))


def test_random_rows_reach_every_outcome():
    """The generator above is no walk in the park: it reaches toppra's failures as well as plans."""
    codes = set()
    for seed in range(300):
        rng = np.random.default_rng(seed)
        n, m = 20, 3
        grid = np.linspace(0.0, 1.0, n + 1)
        a = rng.normal(size=(n + 1, m))
        b = rng.normal(size=(n + 1, m)) + 0.5
        c = rng.uniform(-1.2, 1.2, (n + 1, m))
        constraints = [GivenRows(a, b, c, np.vstack([np.eye(m), -np.eye(m)]), np.ones(2 * m))]
        instance = passes.CompiledTOPPRA(constraints, Interval(grid), grid)
        instance.compute_parameterization(0.0, 0.0)
        codes.add(instance.problem_data.return_code)
    assert {ParameterizationReturnCode.Ok, ParameterizationReturnCode.FailUncontrollable} <= codes


def test_the_planner_switches_to_the_compiled_pass_only_where_it_pays(monkeypatch):
    """toppra's pass until COMPILE_AFTER_STAGES stages are solved (or the kernels are loaded); the same plan either way."""
    monkeypatch.setattr(passes, "_KERNELS", None)
    monkeypatch.setattr(passes, "_stages_by_toppra", 0)
    monkeypatch.setattr(passes, "_policy", None)
    assert not passes.compiled_pays(passes.COMPILE_AFTER_STAGES - 100)
    assert passes.compiled_pays(100)  # the total reaches it
    monkeypatch.setattr(passes, "_stages_by_toppra", 0)
    passes.use_compiled(False)
    task = load_task(ROOT / "robots" / "sigma" / "case2.toml")
    by_toppra = plan_contour(task, 300)
    assert isinstance(by_toppra.subproblems[0].instance, passes.SeidelTOPPRA)
    passes.use_compiled(True)
    compiled = plan_contour(task, 300)
    assert isinstance(compiled.subproblems[0].instance, passes.CompiledTOPPRA)
    np.testing.assert_allclose(compiled.sd, by_toppra.sd, rtol=0.0, atol=TOLERANCE)


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(stage_problems(), st.floats(0.01, 3.0), st.integers(0, 2**32 - 1))
def test_compiled_forward_pass_retries_as_toppras(problem, widen, seed):
    """Controllable sets widened at random stages (x out of reach there): both forward passes retry alike.

    toppra's forward pass lowers x_i and tries again where its LP is infeasible (at most ten
    times, then gives up): no consistent K makes it do so, so both run on the same tampered K.
    """
    constraints, grid = problem
    path = Interval(grid)
    reference = passes.SeidelTOPPRA(constraints, path, grid)
    K = reference.compute_controllable_sets(0.0, 0.0)
    if np.isnan(K).any():
        return
    rng = np.random.default_rng(seed)
    tampered = K.copy()
    stages = rng.random(K.shape[0]) < 0.3
    tampered[stages, 1] = tampered[stages, 1] * (1.0 + widen) + widen
    reference.compute_controllable_sets = lambda sdmin, sdmax: tampered.copy()
    sdd, sd, _ = reference.compute_parameterization(0.0, 0.0)
    if sd is None:  # x_0 = 0 outside K_0 (rows that forbid rest at the start): no forward pass
        assert K[0, 0] > 1e-5
        return
    rows = passes.CompiledTOPPRA(constraints, path, grid).rows
    x, u, ok = passes.load_kernels().forward(rows.a, rows.b, rows.c, rows.low, rows.high, rows.deltas, tampered, 0.0)
    assert ok == (reference.problem_data.return_code == ParameterizationReturnCode.Ok)
    with np.errstate(invalid="ignore"):
        np.testing.assert_allclose(np.sqrt(x), sd, rtol=0.0, atol=TOLERANCE * max(1.0, np.nanmax(sd)))
    if ok:
        np.testing.assert_allclose(u, sdd, rtol=0.0, atol=TOLERANCE * max(1.0, np.abs(sdd).max()))


def test_the_outcome_codes_are_the_kernels():
    """passes.py names the kernels' outcome codes without importing numba: the two must agree."""
    kernels = passes.load_kernels()
    assert (passes.OK, passes.UNCONTROLLABLE, passes.START_UNCONTROLLABLE, passes.FORWARD_FAILED) == (
        kernels.OK, kernels.UNCONTROLLABLE, kernels.START_UNCONTROLLABLE, kernels.FORWARD_FAILED
    )
