"""Time-optimal contour following: task -> path -> constraints -> TOPP-RA -> plan (Section 4.2).

Wherever the joint path Q' jumps (a non-tangent entry or exit), the tool must
be at rest (Theorem 3.1, 4.21/4.22) and, by Theorem 4.1, the problem splits
there into independent rest-to-rest sub-problems, each one TOPP-RA instance
(Case 1). Where the path is tangent and C^1 (Case 2), the whole path is one
instance and the speed at entry and exit is free. Splitting, rather than
forcing sd = 0 at an interior gridpoint, also means no instance ever has an
interior zero-velocity point, where toppra's seidel solver can end with an
empty controllable set such as [3e-18, 0].
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from .. import _toppra  # noqa: F401  (first: toppra without its matplotlib.pyplot)
from toppra.constraint import DiscretizationType

from ..constraints.contact_torque import ContactTorqueConstraint
from ..constraints.rows import GridRows
from ..robot.dynamics import ForceProfile
from ..exceptions import DynamicsError, SolverError, TaskError, ToppraContactError
from .feasibility import (
    asked, check_entries, check_holdable, check_solution, largest_force, most_held, rest_acceleration, tightest_spot,
)
from ..constraints.forces import ContactLaw, NormalForce, contact_laws, law_kinks, ramped
from ..robot.impact import ImpactWarning, Transition, entry_impulse, is_tangent
from ..robot.kinematics import JointPath
from ..constraints.limits import joint_limits, limit_constraints, limit_vector
from ..constraints.process import ToolSpeed, Touchdown, process_constraints
from ..geometry.orientation import orientation_path
from ..geometry.path import ContactCurve, ContourPath, multi_contour_path
from .passes import SeidelTOPPRA, toppra_instance  # noqa: F401 (SeidelTOPPRA: toppra's own, the reference)
from .grid import make_gridpoints
from .placement import gridpoint_density
from ..constraints.scaling import TimeScaled, speed_scale, zero_speed_error
from ..task import ContactSegment, Task, check_gridpoints
from .plan_types import SubProblem
from .trajectory import ContourPlan

#: A jump |B(s+) - B(s-)| above this times max(1, |B(s-)|) (relative where |B| > 1) makes a breakpoint a rest point.
KINK_TOLERANCE = 1e-8
#: Gridpoints of a plan when none are asked for, placed by the density of a first plan on
#: COARSE_GRIDPOINTS even ones (:mod:`.placement`): tf within 3e-4 of converged on the shipped tasks.
DEFAULT_GRIDPOINTS = 2000
COARSE_GRIDPOINTS = 200
#: If TOPP-RA fails, it is tried again with rows below this fraction of the largest zeroed.
DROP_TINY_ROWS = 1e-4


def _transitions(joint: JointPath, cartesian: ContourPath) -> list[Transition]:
    """Entry and exit of each contact piece: tangent (4.23/4.24) or rest (4.21/4.22)."""
    out = []
    for s1, s2 in cartesian.contact_intervals:
        for s, free_side in ((s1, "left"), (s2, "right")):
            surface = cartesian.surface_at(s, "left" if free_side == "right" else "right")
            p = cartesian.evaluate([s], 0, free_side)[0]
            dp = cartesian.evaluate([s], 1, free_side)[0]
            B_left = joint.evaluate([s], "left").B[0]
            B_right = joint.evaluate([s], "right").B[0]
            jump = np.linalg.norm(B_right - B_left) > KINK_TOLERANCE * max(1.0, np.linalg.norm(B_left))
            out.append(Transition(s=float(s), tangent=is_tangent(surface, p, dp), rest=bool(jump)))
    return out


def _empty_sets(sub: SubProblem) -> np.ndarray:
    """The gridpoints whose feasible set of squared speeds is empty."""
    X = sub.feasible_sets()
    return np.flatnonzero(np.isnan(X[:, 1]) | (X[:, 1] < 0))


def _stuck_at(sub: SubProblem, empty: np.ndarray) -> int | None:
    """The grid interval no speed goes on from: the first with an empty feasible set (``empty``), else the
    last whose controllable set is empty; None if neither."""
    uncontrollable = np.flatnonzero(np.isnan(sub.controllable).any(axis=1))
    if not (empty.size or uncontrollable.size):
        return None
    return min(int(empty[0]) if empty.size else int(uncontrollable[-1]), sub.gridpoints.size - 2)


def _interval(path: JointPath, grid: np.ndarray, i: int) -> str:
    """Grid interval i and the tool point at its start, as the errors name them."""
    p = path.cartesian.evaluate([grid[i]], 0, "right")[0]
    return f"grid interval [{grid[i]:.6g}, {grid[i + 1]:.6g}] m (p = {(np.round(p, 6) + 0.0).tolist()} m)"


def _diagnose(
    sub: SubProblem, path: JointPath, constraint: ContactTorqueConstraint, rows: GridRows | None
) -> DynamicsError | SolverError:
    """Turn a failed TOPP-RA instance into a clear error.

    With ``rows`` (a requested force) the tool was checked holdable, able to
    leave and to reach rest before (:func:`~toppra_contact.planning.feasibility.check_holdable`);
    with a force band that is checked here. Then an empty feasible set on an
    interval, or an empty controllable set, means no speed profile on this
    grid keeps the torques within their limits from there to the piece's end
    (e.g. where the force can be held only while accelerating and the tool
    would gather more speed than the path allows further on): a
    :class:`DynamicsError`. Anything else is toppra failing: a :class:`SolverError`.
    """
    grid = sub.gridpoints
    empty = _empty_sets(sub)
    if rows is None:
        if empty.size:
            s = float(grid[empty[0]])
            p = path.cartesian.evaluate([s], 0, "right")[0]
            held = largest_force(constraint, path, s)
            return DynamicsError(
                f"the torque limits cannot hold the path at s = {s:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m, "
                f"even at rest: {asked(constraint.terms(path, path.evaluate([s], 'right'), 'right'))}, "
                f"{most_held(held)}; lower the normal force or raise the torque limits"
            )
        # every sub-problem starts and ends at rest: the tool must be able to set off
        # forwards (sdd > 0) at its start and to brake (sdd < 0) at its end
        for s, side, sense, what in (
            (float(grid[0]), "right", 1.0, "set off forwards from rest"),
            (float(grid[-1]), "left", -1.0, "come to rest"),
        ):
            extreme = rest_acceleration(constraint, path, s, side, sense)
            if extreme is not None and sense * extreme < 1e-9:
                p = path.cartesian.evaluate([s], 0, side)[0]
                return DynamicsError(
                    f"the tool cannot {what} at s = {s:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m: "
                    f"{asked(constraint.terms(path, path.evaluate([s], side), side))} and the torque limits leave "
                    f"no path acceleration of that sign (at best sdd = {extreme:.3g}); lower the normal force or "
                    "the friction, or raise the torque limits"
                )
    tight = ""
    if rows is not None:
        margin, where = tightest_spot(path, rows)
        if margin < 1e-3:
            tight = (
                f" The tightest spot is {where}, with {margin:.2g} of a joint's torque range to spare, "
                "below what toppra's fixed margin (1e-8 on sd^2 per step) resolves."
            )
    i = _stuck_at(sub, empty)
    if i is not None:
        what = "no speed keeps the torques within their limits on" if empty.size else "no speed carries the tool on from"
        return DynamicsError(
            f"{what} the {_interval(path, grid, i)} to the end of its piece at s = {grid[-1]:.6g} m, though the tool can be held at rest everywhere: lower the "
            "normal force or the friction, raise the torque limits or change the path there (or use more "
            "gridpoints)." + tight
        )
    return SolverError(
        f"TOPP-RA found no parameterization of [{grid[0]:.6g}, {grid[-1]:.6g}] m with {grid.size} gridpoints "
        f"({sub.instance.problem_data.return_code.name}): try another gridpoint count." + tight
    )


def _blame_the_other_limits(
    error: DynamicsError | SolverError, sub: SubProblem, constraint: ContactTorqueConstraint, others: list,
    path: JointPath, x_ref: float,
) -> DynamicsError | SolverError:
    """``error``, or where the torque rows alone plan this piece, an error that names the other limits.

    :func:`_diagnose` reads the feasible and controllable sets of all the rows together, and says
    what the torques cannot do; when TOPP-RA plans the same grid with the torque rows alone, it is
    the joint velocity, acceleration or process limits that leave no speed (e.g. a velocity limit
    orders of magnitude below what the torques allow, which its tolerances cannot resolve).
    """
    if not others or not isinstance(error, DynamicsError):
        return error
    grid = sub.gridpoints
    alone = toppra_instance([TimeScaled(constraint, x_ref, 0.0)], path, grid)
    _, sd, _, _ = alone.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None or not np.all(np.isfinite(sd)):
        return error  # the torques' own doing: the diagnosis stands
    i = _stuck_at(sub, _empty_sets(sub))
    where = f"on the {_interval(path, grid, i)}" if i is not None else f"on [{grid[0]:.6g}, {grid[-1]:.6g}] m"
    return DynamicsError(
        f"the torque limits alone leave a plan of [{grid[0]:.6g}, {grid[-1]:.6g}] m, but with the joint velocity, "
        f"acceleration or process limits (tool speed, touch-down speed) TOPP-RA finds no speed {where}: check "
        "those limits (one many orders of magnitude below what the torques allow cannot be resolved)"
    )


#: What a plan's progress reports count: each gridpoint of each grid planned once, split between
#: the torque rows (their IK), the other constraints' rows (the speed caps' IK) and the solve.
PROGRESS_SHARES = (0.5, 0.4, 0.1)
#: ``progress(done, total)``: called as a plan proceeds, ``done`` of ``total`` (gridpoints planned).
Progress = Callable[[float, float], None]


def _solve(
    constraint: ContactTorqueConstraint, others: list, path: JointPath, grid: np.ndarray, timings: dict[str, float],
    progress: Callable[[float], None] | None = None,
) -> SubProblem:
    """One rest-to-rest TOPP-RA instance: checked before, solved in scaled time, checked after.

    For a requested force the rest margin is checked before TOPP-RA runs
    (:mod:`.feasibility`); every constraint is handed to toppra time-scaled
    (:mod:`.scaling`), and the solution is checked against the torque rows.
    ``timings`` gets the constraints' evaluation (without new IK samples), the solves,
    and the two checks (before and after) apart; ``progress(n)`` is told of each share of
    :data:`PROGRESS_SHARES` of the grid's n gridpoints as it is done.
    """
    report = (lambda share: progress(share * grid.size)) if progress is not None else (lambda share: None)
    ik, start = path.ik_seconds, time.perf_counter()
    checked = 0.0  # the rest-margin check's time, without its IK samples
    rows = constraint.grid_rows(path, grid) if constraint.box_rows(path, grid) else None
    if rows is not None:
        ik_check, began = path.ik_seconds, time.perf_counter()
        check_holdable(constraint, path, rows)
        checked = time.perf_counter() - began - (path.ik_seconds - ik_check)
        x_ref = speed_scale(rows.start.a)
    else:
        x_ref = speed_scale(constraint.box(constraint.grid_terms(path, grid).start).a)
    timings["checks"] += checked
    report(PROGRESS_SHARES[0])
    failed = []
    for drop in (0.0, DROP_TINY_ROWS):  # the second try only if the first fails (see scaling._drop_tiny)
        scaled = [TimeScaled(c, x_ref, drop) for c in (constraint, *others)]
        # every constraint's coefficients on the grid, as toppra's seidel wrapper assembles them (the
        # torque rows are kept); the passes run compiled when that pays (.passes), with toppra's results
        instance = toppra_instance(scaled, path, grid)
        built = time.perf_counter()
        if not failed:
            report(PROGRESS_SHARES[1])
        timings["constraints"] += built - start - (path.ik_seconds - ik) - checked  # new samples count as IK
        checked = 0.0
        _, sd, _, K = instance.compute_parameterization(0.0, 0.0, return_data=True)
        start, ik = time.perf_counter(), path.ik_seconds
        timings["solve"] += start - built
        # K comes back even where the passes fail (NaN rows there): toppra's and the compiled one alike
        sub = SubProblem(grid, None if sd is None else sd * np.sqrt(x_ref), K * x_ref, instance, x_ref)
        if sd is not None and np.all(np.isfinite(sd)):
            break
        failed.append(sub)
    else:
        raise _blame_the_other_limits(_diagnose(failed[0], path, constraint, rows), failed[0], constraint, others, path, x_ref)
    check_solution(constraint.compute_constraint_params(path, grid), grid, sub.sd)  # the rows are kept
    timings["checks"] += time.perf_counter() - start
    report(PROGRESS_SHARES[2])
    return sub


def plan_path(
    joint: JointPath,
    torque_limit: np.ndarray,
    force: ForceProfile | ContactLaw | Sequence[ContactLaw],
    gridpoints: int | None = None,
    discretization: DiscretizationType = DiscretizationType.Interpolation,
    rest_at_kinks: bool = True,
    velocity_limit: np.ndarray | None = None,
    acceleration_limit: np.ndarray | None = None,
    tool_speed: ToolSpeed | None = None,
    touchdown: Touchdown | None = None,
    jerk_limit: np.ndarray | None = None,
    torque_rate_limit: np.ndarray | None = None,
    gravity_compensated: bool = False,
    progress: Progress | None = None,
) -> ContourPlan:
    """Time-optimal parameterization of a joint path with contact (Problems 2 and 3).

    ``force`` is the requested normal force on every contact piece, or a
    :class:`~toppra_contact.constraints.forces.ContactLaw` for all of them, or one per
    contact piece (a requested force or a band, and friction). Optional
    symmetric joint velocity and acceleration limits (shape (nq,)) become toppra
    constraints beside the contact torque constraint (4.10)-(4.13), and so do
    the process limits on the contact point's speed, ``tool_speed`` and
    ``touchdown`` (:mod:`~toppra_contact.constraints.process`).

    ``gridpoints``: that many, evenly spaced by arc length (breakpoints, and the
    kinks of force tables, among them); None (the default): :data:`DEFAULT_GRIDPOINTS` placed where they pay,
    by the density (:mod:`.placement`) of a first plan on
    :data:`COARSE_GRIDPOINTS` even ones.

    With ``rest_at_kinks=False`` the plan does not stop where Q' jumps: the
    speed is free there as at a tangent entry. Such a plan violates Theorem 3.1
    (an impact xi of (3.2) at a non-tangent entry, a velocity jump no finite
    torque makes); it is for impact analysis, and an :class:`ImpactWarning` says so.

    ``jerk_limit`` (rad/s^3, m/s^3) and ``torque_rate_limit`` (N m/s, N/s), shape (nq,): the
    third-order limits of a real arm's controller (``[limits] jerk``, ``torque_rate``). With either
    the plan is :func:`~toppra_contact.planning.third_order.plan_third_order`'s, on ``gridpoints``
    of its own (default :data:`~toppra_contact.planning.third_order.DEFAULT_GRIDPOINTS`), after a
    TOPP-RA plan with the same lower-order limits.
    ``gravity_compensated``: the robot adds g(q) itself, so ``torque_limit`` bounds the command
    tau - g(q) (:class:`ContactTorqueConstraint`), and the plan's checks measure that command.
    ``progress(done, total)`` is called as the plan proceeds (:data:`Progress`; a progress bar).
    """
    if gridpoints is not None:
        check_gridpoints(gridpoints)
    # the API's limits as a task file's are checked (a negative velocity limit was squared away, one value
    # broadcast to every joint)
    velocity_limit, acceleration_limit, jerk_limit, torque_rate_limit = (
        None if value is None else limit_vector(value, joint.robot, label)
        for value, label in ((velocity_limit, "velocity_limit"), (acceleration_limit, "acceleration_limit"),
                             (jerk_limit, "jerk_limit"), (torque_rate_limit, "torque_rate_limit"))
    )
    if jerk_limit is not None or torque_rate_limit is not None:
        if not rest_at_kinks:
            raise SolverError(
                "a plan without rest at kinks is for impact analysis only: it cannot keep jerk or torque-rate "
                "limits (the joint velocity jumps there); plan it without [limits] jerk and torque_rate"
            )
        from .third_order import INNER_GRIDPOINTS, plan_third_order  # the third-order stage, on first use

        # TOPP-RA with the same lower-order limits first: its clear errors if the task cannot be planned at
        # all, its speeds to start the program from, its tf a lower bound of the plan's
        second = plan_path(
            joint, torque_limit, force, INNER_GRIDPOINTS, discretization, rest_at_kinks, velocity_limit,
            acceleration_limit, tool_speed, touchdown, gravity_compensated=gravity_compensated, progress=progress,
        )
        return plan_third_order(second, jerk_limit, torque_rate_limit, gravity_compensated, gridpoints)
    ik_before = joint.ik_seconds
    cartesian = joint.cartesian
    laws = contact_laws(force, cartesian)
    transitions, kinks = _planned_transitions(joint, rest_at_kinks)
    constraint = ContactTorqueConstraint(torque_limit, laws, discretization, gravity_compensated=gravity_compensated)
    others = limit_constraints(velocity_limit, acceleration_limit, discretization)
    others += process_constraints(tool_speed, touchdown, cartesian)
    timings = dict.fromkeys(("inverse_kinematics", "constraints", "solve", "checks"), 0.0)
    total = float(gridpoints if gridpoints is not None else COARSE_GRIDPOINTS + DEFAULT_GRIDPOINTS)
    pieces = _Pieces(joint, laws, constraint, others, transitions, timings, progress, total)
    plan = pieces.plan(gridpoints)
    plan.solve_seconds = timings["constraints"] + timings["solve"]
    plan.transitions = _entry_impulses(plan)
    _warn_without_rest(plan, kinks, rest_at_kinks)
    timings["inverse_kinematics"] = joint.ik_seconds - ik_before
    plan.timings = timings
    plan.gravity_compensated = bool(gravity_compensated)
    return plan


def _planned_transitions(joint: JointPath, rest_at_kinks: bool) -> tuple[list[Transition], list[float]]:
    """The path's entries and exits as planned, and the kinks among them (where Q' jumps).

    A transition neither tangent nor kinked cannot be free of impact; without rest at kinks none is a
    rest point. The entries are checked for the A5 condition (:func:`check_entries`).
    """
    transitions = _transitions(joint, joint.cartesian)
    for tr in transitions:
        if not tr.tangent and not tr.rest:
            raise SolverError(f"at s = {tr.s:.6g} m the path is neither tangent nor kinked: impact cannot be avoided")
    kinks = [tr.s for tr in transitions if tr.rest]
    if not rest_at_kinks:
        transitions = [Transition(tr.s, tr.tangent, False) for tr in transitions]
    check_entries(joint, transitions)
    return transitions, kinks


@dataclass
class _Pieces:
    """TOPP-RA on a grid, one instance per piece between rest points (Theorem 4.1), the plan's progress told."""

    joint: JointPath
    laws: list[ContactLaw]
    constraint: ContactTorqueConstraint
    others: list
    transitions: list[Transition]
    timings: dict[str, float]
    progress: Progress | None
    total: float
    done: float = 0.0

    def advance(self, amount: float) -> None:
        """Count ``amount`` of the plan's gridpoints as done, and say so."""
        self.done += amount
        self.progress(min(self.done, self.total), self.total)

    def solve(self, grid: np.ndarray) -> ContourPlan:
        """One TOPP-RA instance per piece between rest points (Theorem 4.1), on ``grid``."""
        joint, transitions = self.joint, self.transitions
        # a corner between two contact pieces is one rest point, the exit of one and the entry of the next
        cuts = [grid[0]] + sorted({tr.s for tr in transitions if tr.rest}) + [grid[-1]]
        subproblems = [
            _solve(self.constraint, self.others, joint.restrict(a, b), grid[(grid >= a) & (grid <= b)], self.timings,
                   None if self.progress is None else self.advance)
            for a, b in zip(cuts[:-1], cuts[1:])
        ]
        sd_all = np.concatenate([subproblems[0].sd] + [sub.sd[1:] for sub in subproblems[1:]])
        plan = ContourPlan(joint, self.laws, self.constraint.torque_limit, grid, sd_all, transitions, subproblems)
        with np.errstate(divide="ignore"):
            finite = np.isfinite(plan.tf)
        if not finite:  # some interval crossed at zero speed: never a plan
            i = int(np.flatnonzero((plan.sd[:-1] == 0.0) & (plan.sd[1:] == 0.0))[0])
            p = joint.cartesian.evaluate([grid[i]], 0, "right")[0]
            raise zero_speed_error(
                grid[i], grid[i + 1], p,
                "; check the velocity and acceleration limits (many orders of magnitude below what the torque "
                "limits allow, its tolerances cannot resolve them), else try another gridpoint count",
            )
        return plan

    def plan(self, gridpoints: int | None) -> ContourPlan:
        """The plan on ``gridpoints`` even ones, or by default placed by the density of a coarse first plan."""
        # the path's breakpoints and the force profiles' kinks are on every grid
        breakpoints = np.union1d(self.joint.cartesian.breakpoints, law_kinks(self.laws))
        if gridpoints is not None:
            return self.solve(make_gridpoints(breakpoints, gridpoints))
        try:
            density = gridpoint_density(self.solve(make_gridpoints(breakpoints, COARSE_GRIDPOINTS)))
        except ToppraContactError:  # too coarse to plan: even spacing, and its error if any
            density = None
        self.done = float(COARSE_GRIDPOINTS)  # a failed first plan counts as done
        return self.solve(make_gridpoints(breakpoints, DEFAULT_GRIDPOINTS, density))


def _entry_impulses(plan: ContourPlan) -> list[Transition]:
    """The plan's transitions with the impulse (3.2) of the planned speed at each entry."""
    joint, cartesian, grid = plan.joint_path, plan.joint_path.cartesian, plan.gridpoints
    entries = []
    for i, tr in enumerate(plan.transitions):
        if i % 2 == 0:
            q = joint.evaluate([tr.s], "left").q[0]
            p_dot = cartesian.evaluate([tr.s], 1, "left")[0] * plan.sd[int(np.argmin(np.abs(grid - tr.s)))]
            surface = cartesian.surface_at(tr.s, "right")
            tr = Transition(tr.s, tr.tangent, tr.rest, entry_impulse(joint.robot, surface, q, p_dot))
        entries.append(tr)
    return entries


def _warn_without_rest(plan: ContourPlan, kinks: list[float], rest_at_kinks: bool) -> None:
    """An :class:`ImpactWarning` at every kink the plan crosses at speed (Theorem 3.1), for plan_path's caller."""
    for i, tr in enumerate(plan.transitions):
        if tr.s in kinks and not rest_at_kinks:
            impact = f", an impact with impulse xi = {tr.impulse:.4g} (3.2)" if i % 2 == 0 else ""
            warnings.warn(
                f"planned without rest at the kink s = {tr.s:.6g} m: sd = {_speed(plan, tr.s):.4g} m/s there, so "
                f"the joint velocity B sd jumps, which no finite torque does{impact} (Theorem 3.1); "
                "use this plan for impact analysis only",
                ImpactWarning,
                stacklevel=3,  # plan_path's caller, as when this was inline
            )


def _speed(plan: ContourPlan, s: float) -> float:
    """Planned path speed sd at the gridpoint s."""
    return float(plan.sd[int(np.argmin(np.abs(plan.gridpoints - s)))])


#: A ramp this much (relative) longer than half its contact curve is half of it: the curve's arc length is
#: a sum of floating-point pieces (a 0.35 m stroke measured 0.35 - 6e-17 m), and exactly half is allowed.
RAMP_ROUNDING = 1e-9


def _rounded_down(x: float, digits: int = 6) -> str:
    """x to ``digits`` significant digits, rounded towards 0 (advice that, followed, holds)."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return f"{math.floor(x / scale) * scale:.{digits}g}"


def _ramped(task: Task, k: int, contact: ContactSegment, length: float) -> NormalForce:
    """The contact's force with its ramp (:func:`~toppra_contact.constraints.forces.ramped`), if it has one."""
    if contact.ramp == 0.0:
        return contact.normal_force
    where = f"{task.source or 'task'}: " + ("[contact]" if len(task.contacts) == 1 else f"[[contact_segment]] {k + 1}")
    if 2.0 * contact.ramp > length * (1.0 + RAMP_ROUNDING):
        most = _rounded_down(0.5 * length * (1.0 + RAMP_ROUNDING))
        raise TaskError(
            f"{where} ramp = {contact.ramp:g} m is longer than half the contact curve, which is {length:.12g} m "
            f"long (arc length): give at most {most} m, the force must rise and fall within the curve"
        )
    try:
        # half the curve to rounding is half the curve (the arc length is a sum of floating-point pieces)
        return ramped(contact.normal_force, min(contact.ramp / length, 0.5))
    except TaskError as exc:
        raise TaskError(f"{where} ramp = {contact.ramp:g} m: {exc}") from None


def plan_contour(
    task: Task, gridpoints: int | None = None, rest_at_kinks: bool = True, progress: Progress | None = None
) -> ContourPlan:
    """Plan a task end to end: the paper's Problems 1-3 for any robot and surface.

    ``gridpoints``: as in :func:`plan_path`; None takes the task's ``[solver]
    gridpoints``, and a task without one gets the default placement.
    ``rest_at_kinks=False``: see :func:`plan_path` (impact analysis only).
    ``progress``: see :func:`plan_path`.
    """
    if not isinstance(task, Task):  # e.g. the task file's path, given for the task it holds
        raise TaskError(f"plan_contour takes a Task, got {type(task).__name__} {task!r}: read one with load_task(path)")
    started = time.perf_counter()
    robot = task.load_robot()
    limits = joint_limits(
        robot, task.torque_limit, task.velocity_limit, task.acceleration_limit, task.jerk_limit,
        task.torque_rate_limit, task.preset,
    )
    if task.margin is not None:  # the plan keeps m_k x each limit; the rest is the controller's
        limits = task.margin.scaled(limits)
    q_guess = robot.q_reference if task.q0 is None else task.q0
    if q_guess.shape != (robot.nq,):
        locked = f" ({', '.join(robot.locked_joints)} locked)" if robot.locked_joints else ""
        raise TaskError(
            f"[robot] q0 has {q_guess.size} values for a robot with {robot.nq} joints{locked}: give one per joint"
        )
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    outside = np.flatnonzero((q_guess < lower) | (q_guess > upper))
    if outside.size:  # the guess, the posture target and the start orientation would be of an impossible pose
        k = int(outside[0])
        if task.q0 is None:  # the SRDF's posture (example-robot-data's Kinova has one outside its URDF's limits)
            raise TaskError(
                f"[robot] q0 is not given and the model's reference configuration has {robot.model.names[k + 1]} "
                f"at {q_guess[k]:g}, outside its position limits [{lower[k]:g}, {upper[k]:g}]: give [robot] q0 "
                "within them"
            )
        raise TaskError(
            f"[robot] q0[{k}] = {q_guess[k]:g} is outside joint {robot.model.names[k + 1]}'s position limits "
            f"[{lower[k]:g}, {upper[k]:g}]: give a configuration within them"
        )
    curves = [
        ContactCurve(c.surface, c.entry, c.exit, c.direction, c.points, c.normals, c.corner_radius) for c in task.contacts
    ]
    cartesian = multi_contour_path(task.start, curves, task.end, task.approach)
    orientation = None
    if task.orientation is not None:
        orientation = orientation_path(
            cartesian, task.orientation, robot.frame_rotation(q_guess), task.tilt, smooth=task.approach == "cubic"
        )
    # one law per contact piece; a curve split at corners keeps its contact's force from first entry to last exit
    intervals = cartesian.contact_intervals
    spans = {
        k: (min(a for (a, _), g in zip(intervals, cartesian.groups) if g == k),
            max(b for (_, b), g in zip(intervals, cartesian.groups) if g == k))
        for k in set(cartesian.groups)
    }
    laws = [
        ContactLaw.along(_ramped(task, k, task.contacts[k], spans[k][1] - spans[k][0]), *spans[k], task.contacts[k].friction)
        for k in cartesian.groups
    ]
    joint = JointPath(robot, cartesian, q_guess, orientation=orientation)
    path_seconds = time.perf_counter() - started
    plan = plan_path(
        joint,
        limits.torque,
        laws,
        gridpoints if gridpoints is not None else task.gridpoints,
        rest_at_kinks=rest_at_kinks,
        velocity_limit=limits.velocity,
        acceleration_limit=limits.acceleration,
        tool_speed=task.tool_speed,
        touchdown=task.touchdown,
        jerk_limit=limits.jerk,
        torque_rate_limit=limits.torque_rate,
        gravity_compensated=limits.gravity_compensated,
        progress=progress,
    )
    plan.margin = task.margin
    ik_path = joint.ik_seconds - plan.timings["inverse_kinematics"]  # the continuation nodes
    plan.timings = {
        "path": path_seconds - ik_path,
        "inverse_kinematics": joint.ik_seconds,
        **{k: v for k, v in plan.timings.items() if k != "inverse_kinematics"},
        "plan": time.perf_counter() - started,
    }
    return plan
