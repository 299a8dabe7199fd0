r"""The minimum-time plan under jerk and torque-rate limits (beyond the paper's second order).

TOPP-RA (the second-order planner, :mod:`.planner`) is exact for limits of the form (4.14),
:math:`h(s, \dot s) \le \ddot s \le \gamma(s, \dot s)`: its optimum is bang-bang in :math:`\ddot s`,
so joint accelerations and torques jump at every switch, which no robot controller takes. A
jerk or torque-rate limit bounds :math:`\dddot s` too and couples neighbouring grid intervals:
the controllable sets of reachability analysis become two-dimensional (in :math:`\dot s` and
:math:`\ddot s`) and TOPP-RA's stage-wise pass no longer applies (TOPP3, Pham and Pham 2017,
integrates the phase space instead and stalls at singularities). Here, as in Debrouwere et al.
(2013) and Lipp and Boyd (2014), the problem is a program on the grid:

- Theorem 4.1 still splits the path at rest points: where Q' jumps (a non-tangent entry, a
  stop corner) and now also where Q'' jumps (a C^1 blend's touch-down, where the curvature
  jumps: q'' would jump by Q'' sd^2, an infinite jerk unless the tool stops; a curvature-
  continuous approach ``"cubic"`` avoids those stops);
- on each rest-to-rest piece the path is reparameterized by :math:`\xi` (:mod:`.rest_map`), so
  that rest to third order, :math:`\dot s = \ddot s = 0`, holds at both ends by construction;
- the law on each interval, the rows, the cost and the solver are those of
  :mod:`.third_order_program`.

TOPP-RA's plan with the same lower-order limits comes first, on :data:`INNER_GRIDPOINTS`: it
decides whether the task can be planned at all (with its clear errors), its controllable sets
bound the program's speeds, and its plan picks the rows the coarse solve starts with (those near
their bound there, :data:`HINT_FRACTION`). A first solve on :data:`COARSE_GRIDPOINTS` then places the
fine grid evenly in a blend of xi and its time, and starts the fine solve.
"""

from __future__ import annotations

import time

import numpy as np

from ..constraints.forces import law_kinks, law_values
from ..constraints.third_order import NODES, NodeGrid, limit_rows
from ..exceptions import DynamicsError
from ..robot.impact import Transition
from ..robot.kinematics import JointPath
from .grid import make_gridpoints
from .rest_map import RestMap
from .third_order_plan import IntervalLaw, ThirdOrderPlan
from .third_order_program import PieceSolution, solve_piece

#: Gridpoints of a third-order plan when none are asked for (all pieces together): tf within 2e-4 of
#: converged on SIGMA's S-curves and the shipped Franka task (docs/limits.md).
DEFAULT_GRIDPOINTS = 1000
#: Gridpoints of the first, coarse solve, whose times place the fine grid and start it.
COARSE_GRIDPOINTS = 200
#: Even gridpoints of the TOPP-RA plan that comes first (feasibility, an upper bound of x): it need not
#: be converged.
INNER_GRIDPOINTS = 500
#: The fine solve starts with the rows that reach these fractions of their bound on the coarse plan (it is
#: near the fine one): linear rows, third-order rows. The third-order rows' values on the coarse plan, sampled
#: on the fine grid, are a rougher guess (w = u' of the interpolated u): on the shipped Franka task the rows
#: that bind on the fine grid reached 0.47 and more of their bound there, and 0.8 took four solves where 0.3
#: takes one.
FINE_SELECT_FRACTION = (0.8, 0.3)
#: The coarse solve starts from a quarter of TOPP-RA's speeds, where no row is near its bound; its rows are
#: those that reach this fraction of their bound at TOPP-RA's plan itself (:func:`_topp_point`), which the
#: third-order optimum is close to (on the Franka task's coarse grid its x is within 4 % of TOPP-RA's at nine
#: gridpoints in ten, 0.3 % at the median; near the rests it is far off, and there the jerk rows bind).
#: From the start's rows alone (none at SELECT_FRACTION) the first solve broke most rows and the coarse solve
#: took three.
HINT_FRACTION = 0.8
#: Shares of the fine grid's density: uniform in xi, and uniform in the coarse plan's time.
UNIFORM_SHARE = 0.3
TIME_SHARE = 0.7
#: The program's x is bounded by this multiple of TOPP-RA's controllable set (a plan that keeps the
#: third-order limits keeps the second-order ones, so it can always stop by its piece's end): never
#: binding, it keeps a program with few rows bounded.
CAP_MARGIN = 2.0
#: A jump |Bbar(s+) - Bbar(s-)| above this (relative to |Bbar|, or 1) makes a breakpoint a rest point.
CURVATURE_TOLERANCE = 1e-8
#: The holding torque may jump by this fraction of a joint's torque-rate limit times 1 s (rounding)
#: where a torque-rate limit holds: beyond it, the command would step.
STEP_TOLERANCE = 1e-9


def curvature_jumps(joint: JointPath, s: np.ndarray) -> list[float]:
    """The breakpoints among ``s`` where Q'' jumps."""
    out = []
    for b in s:
        left, right = joint.evaluate([b], "left").Bbar[0], joint.evaluate([b], "right").Bbar[0]
        if np.linalg.norm(right - left) > CURVATURE_TOLERANCE * max(1.0, float(np.linalg.norm(left))):
            out.append(float(b))
    return out


def check_continuous_command(second, torque_rate: np.ndarray, gravity_compensated: bool) -> None:
    r"""With a torque-rate limit the command must be continuous: refuse a force that steps on or off.

    At every breakpoint the torque that holds the tool at rest there, :math:`c = g - J^T (n - \mu t) f`,
    must be the same from both sides (and at the path's ends that of the free robot, g(q): the
    command before the first sample); a normal force that starts or stops without a ramp makes it jump.
    """
    joint = second.joint_path
    cartesian = joint.cartesian
    constraint = second.subproblems[0].constraints[0]
    scale = np.asarray(torque_rate, dtype=float)
    pieces = cartesian.contact_intervals
    for k, (s_in, s_out) in enumerate(pieces):
        for s, side, what in ((s_in, "right", "starts"), (s_out, "left", "stops")):
            f = float(law_values(cartesian, second.laws, np.array([s]), side)[0][0])
            if f > STEP_TOLERANCE * float(scale.min()):
                label = "[contact]" if len(pieces) == 1 else f"contact piece {k + 1}"
                raise DynamicsError(
                    f"{label}: the normal force {what} at {f:.6g} N at s = {s:.6g} m, so the commanded torque would "
                    "step there, and [limits] torque_rate asks for a continuous command: give the contact a force "
                    "ramp ([contact] ramp = a length in m, over which the force rises from 0 and falls back to 0)"
                )
    for b in cartesian.breakpoints[1:-1]:
        terms = [constraint.terms(joint, joint.evaluate([b], side), side) for side in ("left", "right")]
        c = [(0.0 if gravity_compensated else 1.0) * t.g[0] - t.w[0] * t.f_lo[0] for t in terms]
        if np.any(np.abs(c[1] - c[0]) > STEP_TOLERANCE * scale):
            raise DynamicsError(
                f"at s = {b:.6g} m the torque that holds the tool steps by {np.abs(c[1] - c[0]).max():.3g} N m "
                "(the contact force or its friction changes direction there), and [limits] torque_rate asks for a "
                "continuous command: ramp the force to 0 there, or round the corner"
            )


def _marks(maps: list[RestMap], breaks_s: np.ndarray) -> np.ndarray:
    """Where every grid has a gridpoint, in xi: the pieces' ends, breakpoints and kinks, ramp joints."""
    marks = []
    for m in maps:
        inside = breaks_s[(breaks_s > m.s_a) & (breaks_s < m.s_b)]
        marks.append(np.concatenate([[m.s_a], m.inverse(inside), m.joints, [m.s_b]]))
    return np.unique(np.concatenate(marks))


def _snap(s: np.ndarray, breaks_s: np.ndarray) -> np.ndarray:
    """s(xi) at the gridpoints with every breakpoint exactly itself (the inverse map is exact to rounding only)."""
    s = s.copy()
    for b in breaks_s:
        k = int(np.argmin(np.abs(s - b)))
        if abs(s[k] - b) <= 1e-9 * max(1.0, abs(b)):
            s[k] = b
    return s


def _split(maps: list[RestMap], grid: np.ndarray) -> list[np.ndarray]:
    return [grid[(grid >= m.s_a) & (grid <= m.s_b)] for m in maps]


def _guess(second, m: RestMap, xi: np.ndarray) -> np.ndarray:
    """x = xi'^2 from TOPP-RA's speeds (a quarter of them), capped near the ends (where s'(xi) vanishes)."""
    s, d1, _, _ = m.derivatives(xi)
    sd = np.interp(s, second.gridpoints, second.sd)
    s_cap, d1_cap, _, _ = m.derivatives(m.joints)
    cap = float(np.max((np.interp(s_cap, second.gridpoints, second.sd) / d1_cap) ** 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(d1 > 0.0, (sd / d1) ** 2, cap)
    return np.clip(x, 1e-2 * cap, cap) * 0.25


def _topp_point(second, m: RestMap, xi: np.ndarray) -> np.ndarray:
    r"""TOPP-RA's plan as the program's variables z = (x, u, m) at the gridpoints: :math:`x = \dot s^2 / s'^2`,
    u = x'/2 (x' = 2u in xi), m = 0.

    :math:`\dot s^2` is interpolated linearly in s (TOPP-RA's model: linear on its intervals), so that near a
    rest, where :math:`s - s_a \propto \xi^3`, x follows TOPP-RA's constant acceleration (x grows like 1/xi: the
    jerk rows there are far beyond their bound, as they should be); where s' = 0, x is its neighbours'.
    """
    s, d1, _, _ = m.derivatives(xi)
    sd2 = np.interp(s, second.gridpoints, second.sd**2)
    moving = d1 > 0.0
    x = np.empty_like(xi)
    x[moving] = sd2[moving] / d1[moving] ** 2
    x[~moving] = np.interp(xi[~moving], xi[moving], x[moving])
    return np.concatenate([x, 0.5 * np.gradient(x, xi), np.zeros(xi.size - 1)])


def _cap(second, m: RestMap, xi: np.ndarray) -> np.ndarray:
    """An upper bound of x = xi'^2 at the gridpoints: CAP_MARGIN times TOPP-RA's controllable set, in xi."""
    bound = np.concatenate([second.subproblems[0].controllable[:, 1]] + [sub.controllable[1:, 1] for sub in second.subproblems[1:]])
    s, d1, _, _ = m.derivatives(xi)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = CAP_MARGIN * np.interp(s, second.gridpoints, bound) / d1**2
    return np.where(np.isfinite(cap) & (d1 > 0.0), np.maximum(cap, 1e-9), np.inf)


def _solve_grid(second, maps, grids, marks, breaks_s, jerk, torque_rate, gravity_compensated, starts=None, select=None):
    """Every piece solved on its grid (``starts``: (x, u, m) per piece to begin from; else TOPP-RA's speeds, its
    rows chosen at TOPP-RA's plan)."""
    joint = second.joint_path
    constraints = second.subproblems[0].constraints
    out = []
    for k, (m, xi) in enumerate(zip(maps, grids)):
        th = xi[:-1, None] + NODES[None, :] * np.diff(xi)[:, None]
        nodes = NodeGrid(xi, *m.derivatives(th))
        s_grid = _snap(m.derivatives(xi)[0], breaks_s)
        nodes.s[:, 0], nodes.s[:, -1] = s_grid[:-1], s_grid[1:]  # the ends exactly the gridpoints
        linear, cubic = limit_rows(constraints, joint.restrict(m.s_a, m.s_b), nodes, jerk, torque_rate, gravity_compensated)
        breaks = np.flatnonzero(np.isin(xi[1:-1], marks))
        start = (_guess(second, m, xi), None, None) if starts is None else starts[k]
        kwargs = {} if select is None else {"select": select}
        if starts is None:
            kwargs["hint"] = (_topp_point(second, m, xi), HINT_FRACTION)
        out.append(solve_piece(m, xi, linear, cubic, start, breaks, _cap(second, m, xi), **kwargs))
    return out


def _interpolated(piece: PieceSolution, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A solved piece's (x, u, m) on another grid: x and u linearly, m (a per-interval bump) at the midpoints."""
    mid = 0.5 * (piece.xi[:-1] + piece.xi[1:])
    step_ratio = np.interp(0.5 * (xi[:-1] + xi[1:]), mid, np.diff(piece.xi)) / np.diff(xi)
    # the bump scales with the square of the interval's length (u's bend over it): a shorter interval bends less
    m = np.interp(0.5 * (xi[:-1] + xi[1:]), mid, piece.bump) / step_ratio**2
    return np.interp(xi, piece.xi, piece.x), np.interp(xi, piece.xi, piece.u), m


def plan_third_order(
    second,
    jerk: np.ndarray | None,
    torque_rate: np.ndarray | None,
    gravity_compensated: bool = False,
    gridpoints: int | None = None,
) -> ThirdOrderPlan:
    """The minimum-time plan of ``second``'s path and limits that also keeps the jerk and torque-rate limits.

    ``second``: TOPP-RA's plan (:func:`~toppra_contact.planning.planner.plan_path`) with the same
    lower-order limits. ``gridpoints``: of all pieces together (default :data:`DEFAULT_GRIDPOINTS`).
    """

    started = time.perf_counter()
    if torque_rate is not None:
        check_continuous_command(second, torque_rate, gravity_compensated)
    joint = second.joint_path
    ik_before = joint.ik_seconds  # the fine samples' IK is IK's time, not this stage's
    cartesian = joint.cartesian
    breakpoints = cartesian.breakpoints
    rests = sorted({tr.s for tr in second.transitions if tr.rest} | set(curvature_jumps(joint, breakpoints[1:-1])))
    cuts = [float(second.gridpoints[0])] + rests + [float(second.gridpoints[-1])]
    maps = [RestMap(a, b) for a, b in zip(cuts[:-1], cuts[1:])]
    breaks_s = np.union1d(breakpoints, law_kinks(second.laws))
    marks = _marks(maps, breaks_s)
    count = DEFAULT_GRIDPOINTS if gridpoints is None else gridpoints
    coarse = min(count, max(COARSE_GRIDPOINTS, 3 * marks.size))
    grids = _split(maps, make_gridpoints(marks, coarse))
    pieces = _solve_grid(second, maps, grids, marks, breaks_s, jerk, torque_rate, gravity_compensated)
    coarse_pieces = []
    if coarse < count:
        coarse_pieces = pieces
        # the fine grid: evenly in a blend of xi and the coarse plan's time, started from the coarse plan
        xi_all = np.concatenate([grids[0]] + [g[1:] for g in grids[1:]])
        dt = np.concatenate([p.law().durations() for p in pieces])
        density = UNIFORM_SHARE / (xi_all[-1] - xi_all[0]) + TIME_SHARE * (dt / np.diff(xi_all)) / dt.sum()
        fine = _split(maps, make_gridpoints(marks, count, (xi_all, density)))
        starts = [_interpolated(p, f) for f, p in zip(fine, pieces)]
        pieces = _solve_grid(second, maps, fine, marks, breaks_s, jerk, torque_rate, gravity_compensated, starts,
                             FINE_SELECT_FRACTION)
        grids = fine
    laws = [p.law(k) for k, p in enumerate(pieces)]
    law = IntervalLaw(
        *(np.concatenate([getattr(l, f) for l in laws]) for f in ("piece", "xi", "step", "x0", "u0", "u1", "bump", "shape")),
        maps=maps,
    )
    s_all = [maps[0].derivatives(grids[0])[0]] + [m.derivatives(g)[0][1:] for m, g in zip(maps[1:], grids[1:])]
    sd_all = [maps[0].derivatives(grids[0])[1] * np.sqrt(pieces[0].x)] + [
        m.derivatives(g)[1][1:] * np.sqrt(p.x[1:]) for m, g, p in zip(maps[1:], grids[1:], pieces[1:])
    ]
    grid = _snap(np.concatenate(s_all), breaks_s)
    grid[0], grid[-1] = second.gridpoints[0], second.gridpoints[-1]
    # the plan stops where Q'' jumps too: those entries and exits are rest points now
    transitions = [Transition(tr.s, tr.tangent, tr.rest or tr.s in rests, tr.impulse) for tr in second.transitions]
    plan = ThirdOrderPlan(
        joint, second.laws, second.torque_limit, grid, np.concatenate(sd_all), transitions, second.subproblems,
        gravity_compensated=gravity_compensated, jerk_limit=jerk, torque_rate_limit=torque_rate,
    )
    plan.law = law
    plan._t_grid = np.concatenate([[0.0], np.cumsum(law.durations())])
    plan.second_order = second
    plan.solver = pieces
    plan.coarse_solver = coarse_pieces
    plan.solve_seconds = sum(p.seconds + p.setup_seconds for p in pieces)
    ik = joint.ik_seconds - ik_before
    plan.timings = {
        **second.timings,
        "inverse_kinematics": second.timings["inverse_kinematics"] + ik,
        "third_order": time.perf_counter() - started - ik,
    }
    return plan
