r"""TOPP-RA's two passes and Seidel's two-variable LP, compiled (numba), on toppra's own rows.

TOPP-RA (Pham and Pham 2018) works in :math:`x = \dot s^2`, :math:`u = \ddot s`: on stage i
the constraints are rows :math:`a_{ik} u + b_{ik} x + c_{ik} \le 0` and bounds on u and x,
and :math:`x_{i+1} = x_i + 2\Delta_i u`. The backward pass computes the controllable sets
:math:`K_i = [\min, \max] \{x : \exists u,\ (u, x) \text{ feasible at } i,\ x + 2\Delta_i u \in K_{i+1}\}`
from :math:`K_N`, two LPs in (u, x) per stage; the forward pass takes, from :math:`x_0`, the
largest u that keeps :math:`x_{i+1}` in :math:`K_{i+1}` (a one-variable LP, x being fixed).

toppra runs both passes as a Python loop around its Cython LP (``seidelWrapper``): about 25 us a
stage for an LP of 1 us. Here the same algorithm runs compiled, with toppra's conventions kept
to the last operation, so that the results are toppra's (tests/test_passes.py compares them on
every shipped task and on generated ones, to 1e-12; they agree bit for bit):

- the rows are assembled as ``seidelWrapper`` assembles them (:func:`stage_rows`): two leading
  rows per stage for :math:`K_{i+1}`, then every constraint's :math:`F (a u + b x + c) - h`,
  u and x boxed in :math:`\pm 10^8` and the constraints' own bounds;
- Seidel's LP (:func:`_lp2d`) takes the rows in toppra's order, with its warm start (the two
  rows active at the previous stage's optimum first, one memory for each optimisation sense),
  its tolerances (a row holds when it is below 1e-10; a direction or a projected row below
  1e-10 counts as zero; parallel rows more than 1e-8 apart are infeasible) and its bounds of
  :math:`\pm 10^{10}` on the one-dimensional sub-problems;
- the backward pass maximises and minimises :math:`x \mp 10^{-9} u`, clamps :math:`K_i`'s lower
  end at 0 and stops at the first empty set; the forward pass solves the one-variable LP
  (toppra's ``solve_lp1d``), lowers each :math:`x_{i+1}` by :math:`\min(10^{-8}, 10^{-4} x_{i+1})`
  and clamps it into :math:`K_{i+1}`, and where its LP is infeasible lowers :math:`x_i` by
  :math:`\max(10^{-8}, 10^{-3} x_i)` and tries again, at most ten times.

:class:`CompiledTOPPRA` is toppra's ``TOPPRA`` with these passes in ``compute_parameterization``
(the planner's instance); its feasible sets and everything else stay toppra's.
:class:`SeidelTOPPRA` is toppra's own, kept as the reference. The compiled functions are cached on
disk (``cache=True``): the first plan after installing compiles them once (a few seconds);
later processes load them (docs/performance.md measures both), and :func:`toppra_instance` runs them only where
that pays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from .. import _toppra  # noqa: F401  (first: toppra without its matplotlib.pyplot)
import toppra
from toppra.algorithm.algorithm import ParameterizationAlgorithm, ParameterizationReturnCode
from toppra.solverwrapper import seidelWrapper

from ..exceptions import SolverError

#: seidelWrapper's box on u and x (toppra/solverwrapper/cy_seidel_solverwrapper.pyx); the LP's own
#: tolerances are in :mod:`._seidel`, which numba compiles (its cache follows that file only).
VARIABLE_BOUND = 1e8
#: compute_parameterization's outcomes, as :mod:`._seidel` returns them (tests/test_passes.py checks they agree).
OK, UNCONTROLLABLE, START_UNCONTROLLABLE, FORWARD_FAILED = 0, 1, 2, 3


@dataclass
class StageRows:
    """The LP of every stage, as seidelWrapper holds it.

    ``a``, ``b``, ``c`` (N+1, m): rows :math:`a u + b x + c \\le 0`, the first two left for
    :math:`K_{i+1}` (written by the passes); ``low``, ``high`` (N+1, 2): bounds on (u, x);
    ``deltas`` (N,): the grid steps.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    low: np.ndarray
    high: np.ndarray
    deltas: np.ndarray


@dataclass
class PassResult:
    """What the two passes give: ``K`` (N+1, 2) controllable sets, ``x`` (N+1,) = sd^2, ``u`` (N,) = sdd.

    ``code`` is one of OK, UNCONTROLLABLE (K has a NaN from the first empty set on; x and u are
    NaN), START_UNCONTROLLABLE (x_0 outside K_0) or FORWARD_FAILED (x NaN from where it failed).
    """

    K: np.ndarray
    x: np.ndarray
    u: np.ndarray
    code: int


def stage_rows(constraints: list, path, gridpoints: np.ndarray) -> StageRows:
    """Every constraint's coefficients on the grid, assembled into one LP per stage as seidelWrapper does.

    Canonical linear constraints only (toppra's seidel solver takes no other). Identical
    constraints (one F for all stages) by one product each, as seidelWrapper computes them, but
    where F = I (the speed caps): :math:`I v - h` is v - h, and for finite rows the same bits
    (the product's only effect is -0.0 to +0.0, which adding 0.0 does too).
    """
    grid = np.array(gridpoints, dtype=float)
    n = grid.size
    params, columns = [], 2
    for constraint in constraints:
        if constraint.get_constraint_type() != toppra.constraint.ConstraintType.CanonicalLinear:
            raise SolverError(f"the compiled TOPP-RA pass takes canonical linear constraints only, not {constraint!r}")
        p = constraint.compute_constraint_params(path, grid)
        if p[0] is not None:
            columns += p[3].shape[0] if constraint.identical else p[3].shape[1]
        params.append((constraint.identical, p))
    a, b, c = np.zeros((3, n, columns))
    low, high = np.full((n, 2), -VARIABLE_BOUND), np.full((n, 2), VARIABLE_BOUND)
    at = 2
    for identical, (a_j, b_j, c_j, F, h, ubound, xbound) in params:
        if a_j is not None:
            if identical and _is_identity(F):
                # F = I (the speed caps' rows): the product is the rows themselves, + 0.0 as the
                # product turns a -0.0 into +0.0 (the same bits for finite rows)
                m = F.shape[0]
                np.add(a_j, 0.0, out=a[:, at : at + m])
                np.add(b_j, 0.0, out=b[:, at : at + m])
                np.add(c_j, 0.0, out=c[:, at : at + m])
                c[:, at : at + m] -= h
            elif identical:
                m = F.shape[0]
                a[:, at : at + m] = a_j.dot(F.T)
                b[:, at : at + m] = b_j.dot(F.T)
                c[:, at : at + m] = c_j.dot(F.T) - h
            else:
                m = F.shape[1]
                for i in range(n):
                    a[i, at : at + m] = np.dot(F[i], a_j[i])
                    b[i, at : at + m] = np.dot(F[i], b_j[i])
                    c[i, at : at + m] = np.dot(F[i], c_j[i]) - h[i]
            at += m
        for k, bound in ((0, ubound), (1, xbound)):
            if bound is not None:  # seidelWrapper's dbl_max / dbl_min: the bound wins unless strictly inside
                low[:, k] = np.where(low[:, k] > bound[:, 0], low[:, k], bound[:, 0])
                high[:, k] = np.where(high[:, k] < bound[:, 1], high[:, k], bound[:, 1])
    return StageRows(a, b, c, low, high, grid[1:] - grid[:-1])


def _is_identity(F: np.ndarray) -> bool:
    """Whether F is the identity matrix (for finite rows a product by it changes nothing but -0.0)."""
    return F.ndim == 2 and F.shape[0] == F.shape[1] and np.array_equal(F, np.eye(F.shape[0]))


def solve_passes(rows: StageRows, sd_start: float = 0.0, sd_end: float = 0.0) -> PassResult:
    """TOPP-RA from ``sd_start`` to ``sd_end`` on ``rows``: toppra's ``compute_parameterization``, compiled.

    The rows' first two columns are overwritten (the passes write K_i+1 there, as toppra does).
    """
    if sd_start < 0 or sd_end < 0:
        raise SolverError(f"path velocities must not be negative: sd_start = {sd_start}, sd_end = {sd_end}")
    kernels = load_kernels()
    K, x, u, code = kernels.parameterize(
        rows.a, rows.b, rows.c, rows.low, rows.high, rows.deltas, float(sd_start) ** 2, float(sd_end) ** 2
    )
    return PassResult(K, x, u, int(code))


def controllable_sets(rows: StageRows, x_end_low: float, x_end_high: float) -> np.ndarray:
    """The backward pass alone: K (N+1, 2) from K_N = [x_end_low, x_end_high]; NaN from the first empty set on."""
    return load_kernels().backward(rows.a, rows.b, rows.c, rows.low, rows.high, rows.deltas, x_end_low, x_end_high)[0]


class SeidelTOPPRA(toppra.algorithm.TOPPRA):
    """toppra's TOPPRA with its seidel solver wrapper, as ``solver_wrapper="seidel"`` builds it: the reference.

    toppra's constructor first probes the import system for its optional
    solvers (qpOASES, cvxpy) on every instance, whichever solver is asked for:
    0.1-0.3 ms, a tenth of a 100-gridpoint solve. Our constraints are all
    canonical linear, so the seidel wrapper is the one toppra would pick;
    nothing else differs (toppra's own set-up and checks run as they are).
    """

    def __init__(self, constraints: list, path, gridpoints: np.ndarray) -> None:
        # as a list: toppra checks that the gridpoints increase one by one in Python, which on
        # NumPy scalars costs 0.4 us each (4 ms at 10000 gridpoints); it keeps them as an array
        ParameterizationAlgorithm.__init__(self, constraints, path, gridpoints=gridpoints.tolist())
        self.solver_wrapper = seidelWrapper(self.constraints, self.path, self.gridpoints, solve_lp1d=True)


class CompiledTOPPRA(toppra.algorithm.TOPPRA):
    """toppra's TOPPRA whose ``compute_parameterization`` runs the compiled passes on :func:`stage_rows`.

    The same results as :class:`SeidelTOPPRA` (toppra's own), return codes and problem data
    included; toppra's seidel wrapper is built only if something else asks for it (the
    feasible sets of a failed instance's diagnosis).
    """

    def __init__(self, constraints: list, path, gridpoints: np.ndarray) -> None:
        grid = np.asarray(gridpoints, dtype=float)
        if not ((grid[1:] > grid[:-1]).all() and grid[0] == path.path_interval[0] and grid[-1] == path.path_interval[1]):
            raise SolverError("the gridpoints must increase and span the path's interval")
        self.constraints = constraints
        self.path = path
        self.gridpoints = grid.copy()
        self._problem_data = toppra.algorithm.algorithm.ParameterizationData()
        self._problem_data.gridpoints = grid.copy()
        self._N = grid.size - 1
        self.parametrizer = toppra.parametrizer.ParametrizeSpline
        self.rows = stage_rows(constraints, path, grid)
        self._wrapper: seidelWrapper | None = None

    @property
    def solver_wrapper(self) -> seidelWrapper:
        """toppra's seidel wrapper on the same constraints, built when first asked for."""
        if self._wrapper is None:
            self._wrapper = seidelWrapper(self.constraints, self.path, self.gridpoints, solve_lp1d=True)
        return self._wrapper

    @solver_wrapper.setter
    def solver_wrapper(self, value) -> None:
        self._wrapper = value

    def compute_parameterization(self, sd_start: float, sd_end: float, return_data: bool = False):
        """As toppra's: (sdd, sd, v, K) with return_data, None for sdd, sd, v where it fails."""
        if sd_end < 0 or sd_start < 0:
            raise toppra.exceptions.BadInputVelocities(
                f"Negative path velocities: path velocities must be positive: ({sd_start}, {sd_end})"
            )
        result = solve_passes(self.rows, sd_start, sd_end)
        data = self._problem_data
        if result.code in (UNCONTROLLABLE, START_UNCONTROLLABLE):
            data.return_code = ParameterizationReturnCode.FailUncontrollable
            if result.code == START_UNCONTROLLABLE:
                data.K = result.K
            return (None, None, None, result.K) if return_data else (None, None, None)
        data.K = result.K
        with np.errstate(invalid="ignore"):
            sd = np.sqrt(result.x)
        data.sd_vec, data.sdd_vec = sd, result.u.copy()
        ok = result.code == OK and not np.isnan(sd).any()
        data.return_code = ParameterizationReturnCode.Ok if ok else ParameterizationReturnCode.ErrUnknown
        v = np.zeros((self._N, 0))
        return (data.sdd_vec, sd, v, result.K) if return_data else (data.sdd_vec, sd, v)


#: toppra's pass is used until this many stages have been solved in the process (see
#: :func:`toppra_instance`): about what loading numba and the compiled kernels costs, in stages
#: of toppra's loop (docs/performance.md).
COMPILE_AFTER_STAGES = 20000
_KERNELS = None
_stages_by_toppra = 0
_policy: bool | None = None


def load_kernels():
    """The compiled functions, ready to run: numba imported and the kernels loaded from its cache (or compiled).

    The first call in a process does it all (numba's own start-up included, by one pass over
    a stage of one row); later calls return at once.
    """
    global _KERNELS
    if _KERNELS is None:
        from . import _seidel

        rows = np.zeros((2, 3))
        _seidel.parameterize(rows, rows.copy(), rows - 1.0, np.full((2, 2), -1.0), np.ones((2, 2)), np.ones(1), 0.0, 0.0)
        _seidel.backward(rows, rows.copy(), rows - 1.0, np.full((2, 2), -1.0), np.ones((2, 2)), np.ones(1), 0.0, 0.0)
        _KERNELS = _seidel
    return _KERNELS


def use_compiled(choice: bool | None) -> None:
    """Always (True), never (False) or when it pays (None, the default) run the compiled passes."""
    global _policy
    _policy = choice


def compiled_pays(stages: int) -> bool:
    """Whether an instance of ``stages`` stages should run compiled (and load the kernels if so).

    Both passes give the same results to the last bit (tests/test_passes.py), so this decides
    time only. Loading numba and the kernels in a fresh process costs about as much as toppra's
    loop over :data:`COMPILE_AFTER_STAGES` stages: a process runs toppra's pass until it has
    solved that many (a single plan on a few thousand gridpoints never pays for the compiler),
    and compiled from then on, or as soon as the kernels are loaded anyway (a batch worker loads
    them when it starts). :func:`use_compiled` overrides this.
    """
    global _stages_by_toppra
    if _policy is not None:
        return _policy
    if _KERNELS is not None or _stages_by_toppra + stages >= COMPILE_AFTER_STAGES:
        return True
    _stages_by_toppra += stages
    return False


def toppra_instance(constraints: list, path, gridpoints: np.ndarray) -> "CompiledTOPPRA | SeidelTOPPRA":
    """The TOPP-RA instance for the planner: :class:`CompiledTOPPRA` when it pays (:func:`compiled_pays`), else toppra's own."""
    if compiled_pays(len(gridpoints) - 1):
        return CompiledTOPPRA(constraints, path, gridpoints)
    return SeidelTOPPRA(constraints, path, gridpoints)


__all__ = [
    "CompiledTOPPRA", "PassResult", "SeidelTOPPRA", "StageRows", "compiled_pays", "controllable_sets", "load_kernels",
    "solve_passes", "stage_rows", "toppra_instance", "use_compiled",
]
