r"""Whether a plan can exist, checked before TOPP-RA runs, and whether its result keeps the limits.

TOPP-RA answers "no parameterization" without saying why, and where the
limits hold the tool only at rest at one point (the maximum velocity curve
touches zero, e.g. a force exactly at what the torques can hold) its
discretized solution crawls there and the plan's duration depends wildly on
the grid (90 s instead of 5 s). Both are decided here from the torque rows at
rest (x = 0): the *rest margin* :math:`m(s) = \max_u \min_i (1 - |v_i|)` of
:func:`~toppra_contact.constraints.rows.rest_margin` is negative where the tool
cannot be held even at rest and zero where it can be held only at rest. It is
computed at every gridpoint (both sides of breakpoints) and interval midpoint,
and wherever it could dip to zero between them it is refined by a bounded
scalar minimization. At the ends of a rest-to-rest piece the margin over
u >= 0 (leaving rest) and u <= 0 (stopping) must be positive too: a joint that
the force alone drives to its limit there leaves nothing to start or stop with.

Also here: assumption A5 at every entry, and the check of TOPP-RA's solution
against every row it was given. (Joint position limits are checked by the
inverse kinematics, :mod:`~toppra_contact.robot.ik`.)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog, minimize_scalar

from ..constraints.contact_torque import ContactTorqueConstraint
from ..constraints.rows import GridRows, rest_margin
from ..exceptions import DynamicsError, SolverError
from ..robot.impact import Transition, impact_gain
from ..robot.kinematics import JointPath
from ..geometry.path import Side

#: A rest margin (a fraction of each joint's torque half-range) at or below this counts as zero.
ZERO_MARGIN = 1e-9
#: The returned plan may exceed its normalized torque rows (|v| <= 1) by at most this.
ROW_TOLERANCE = 1e-6
#: A(q) at or below this fraction of |D|^2 |J M^-1 J^T| violates assumption A5.
A5_TOLERANCE = 1e-10


def at_rest(constraint: ContactTorqueConstraint, path: JointPath, s: float, side: Side, cost, force_bounds=None):
    """The LP over (sdd, f) at rest at s: minimise cost . (sdd, f) with T = a sdd + g - w f in its box.

    ``force_bounds`` defaults to the force band at s.
    """
    terms = constraint.terms(path, path.evaluate([s], side), side)
    a, g, w = terms.a[0], terms.g[0], terms.w[0]  # w: generalized contact force per newton
    lo, hi = constraint.torque_limit[:, 0], constraint.torque_limit[:, 1]
    A = np.vstack([np.column_stack([a, -w]), np.column_stack([-a, w])])
    b = np.concatenate([hi - g, g - lo])
    band = (float(terms.f_lo[0]), float(terms.f_hi[0])) if force_bounds is None else force_bounds
    return linprog(cost, A_ub=A, b_ub=b, bounds=[(None, None), band], method="highs")


def largest_force(constraint: ContactTorqueConstraint, path: JointPath, s: float, side: Side = "right") -> float:
    """Largest normal force the torque limits can hold at rest at s; -1 if not even none."""
    res = at_rest(constraint, path, s, side, [0.0, -1.0], (0.0, None))
    return float(res.x[1]) if res.status == 0 else -1.0


def most_held(held: float, when: str = "") -> str:
    """What :func:`largest_force` found, in words: "at most ... N can be held there" (then ``when``), or not even 0 N."""
    if held >= 0.0:
        return f"at most {held + 0.0:.6g} N can be held there{when}"  # + 0.0: never "-0 N"
    return "and not even 0 N can be held there (the robot's weight alone exceeds the limits)"


def rest_acceleration(constraint: ContactTorqueConstraint, path: JointPath, s: float, side: Side, sense: float):
    """Largest (sense = 1) or smallest (-1) path acceleration at rest at s, f in its band; None if none."""
    res = at_rest(constraint, path, s, side, [-sense, 0.0])
    return float(res.x[0]) if res.status == 0 else None


def asked(terms) -> str:
    """What the task asks of the normal force at the first sample of ``terms``."""
    least, most = float(terms.f_lo[0]), float(terms.f_hi[0])
    return f"{least:.6g} N is asked" if least == most else f"at least {least:.6g} N (the band's min) is asked"


def _margin_at(constraint: ContactTorqueConstraint, path: JointPath, s: float, side: Side) -> float:
    rows = constraint.box(constraint.terms(path, path.evaluate([s], side), side))
    return float(rest_margin(rows.a, rows.c)[0])


def _samples(rows: GridRows) -> tuple[np.ndarray, np.ndarray, list[Side]]:
    """The rest margin along the grid in path order: start, midpoint and end of each interval."""
    grid = rows.gridpoints
    n = grid.size - 1
    margin = rows.rest_margin()
    start, end, mid = margin[:n], margin[n + 1 : 2 * n + 1], margin[2 * n + 1 :]
    values = np.column_stack([start, mid, end]).ravel()
    s = np.column_stack([grid[:-1], 0.5 * (grid[:-1] + grid[1:]), grid[1:]]).ravel()
    sides: list[Side] = ["right", "right", "left"] * n
    return s, values, sides


def check_holdable(constraint: ContactTorqueConstraint, path: JointPath, rows: GridRows) -> None:
    """Raise a :class:`DynamicsError` where the limits cannot hold the tool at rest, or hold it only at rest."""
    s, m, sides = _samples(rows)
    found = [(float(s[j]), float(m[j]), sides[j]) for j in np.flatnonzero(m <= ZERO_MARGIN)]
    if not found:
        # a dip between samples: on each stretch between two samples the margin stays
        # above their mean minus (slope x length) / 2; with the slope bounded by twice the
        # steepest nearby stretch, refine every stretch where that bound reaches zero
        ds = np.diff(s)
        slope = np.where(ds > 0.0, np.abs(np.diff(m)) / np.where(ds > 0.0, ds, 1.0), 0.0)
        # the largest slope within 3 stretches either side (edges repeated): scipy.ndimage's
        # maximum_filter1d(size=7, mode="nearest"), by NumPy, as importing scipy.ndimage costs 0.1 s
        steepest = slope.copy()
        if slope.size:
            steepest = 2.0 * np.lib.stride_tricks.sliding_window_view(np.pad(slope, 3, mode="edge"), 7).max(axis=1)
        bound = 0.5 * (m[:-1] + m[1:] - steepest * ds)
        for k in np.flatnonzero((ds > 0.0) & (bound <= ZERO_MARGIN)):
            # in the offset from s[k], so that the search resolves far below sqrt(eps) * s
            res = minimize_scalar(
                lambda t: _margin_at(constraint, path, s[k] + t, "right"),
                bounds=(0.0, ds[k]),
                method="bounded",
                options={"xatol": 1e-10 * ds[k]},
            )
            if res.fun <= ZERO_MARGIN:
                found.append((float(s[k] + res.x), float(res.fun), "right"))
    if found:
        # report the worst place the tool cannot be held, else the first it can be held only at rest
        infeasible = [f for f in found if f[1] < -ZERO_MARGIN]
        _raise_not_holdable(constraint, path, *(min(infeasible, key=lambda f: f[1]) if infeasible else found[0]))
    # the piece starts and ends at rest: it must be able to accelerate away and to decelerate into rest
    n = rows.gridpoints.size - 1
    for k, sign, side, verb, need in (
        (0, 1, "right", "set off forwards from rest", "accelerate"),
        (n, -1, "left", "come to rest", "decelerate"),
    ):
        a, c = rows.start.a[k : k + 1], rows.start.c[k : k + 1]
        if rest_margin(a, c, sign)[0] > ZERO_MARGIN:
            continue
        # the pairs were fine (the margin without a sign is positive here): one joint's interval ends at u = 0
        reach = np.where(a[0] == 0.0, np.inf, 1.0 - sign * c[0] * np.sign(a[0]))
        joint = _joint_name(path.robot.model, int(np.argmin(reach)))
        s_rest = float(rows.gridpoints[k])
        p = path.cartesian.evaluate([s_rest], 0, side)[0]
        raise DynamicsError(
            f"the tool cannot {verb} at s = {s_rest:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m: holding it there "
            f"takes joint '{joint}' to its torque limit, with none left to {need}; lower the normal force or the "
            "friction, raise the torque limits, or make the path tangent to the surface there "
            "(approach = 'quadratic') so that the tool need not stop"
        )


def tightest_spot(path: JointPath, rows: GridRows) -> tuple[float, str]:
    """The smallest rest margin on the grid (holding, starting, stopping) and a phrase saying where."""
    s, m, sides = _samples(rows)
    n = rows.gridpoints.size - 1
    spots = [(float(m.min()), "holding the tool at rest", float(s[np.argmin(m)]), sides[int(np.argmin(m))])]
    for k, sign, side, what in ((0, 1, "right", "starting from rest"), (n, -1, "left", "coming to rest")):
        margin = float(rest_margin(rows.start.a[k : k + 1], rows.start.c[k : k + 1], sign)[0])
        spots.append((margin, what, float(rows.gridpoints[k]), side))
    margin, what, at, side = min(spots)
    p = path.cartesian.evaluate([at], 0, side)[0]
    return margin, f"{what} at s = {at:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m"


def _joint_name(model, index: int) -> str:
    """The name of the joint that owns configuration index ``index`` (nq == nv models)."""
    return next(
        model.names[j] for j in range(1, model.njoints) if model.idx_qs[j] <= index < model.idx_qs[j] + model.nqs[j]
    )


def _raise_not_holdable(
    constraint: ContactTorqueConstraint, path: JointPath, s_worst: float, m_worst: float, side_worst: Side
) -> None:
    p = path.cartesian.evaluate([s_worst], 0, side_worst)[0]
    where = f"at s = {s_worst:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m"
    if path.cartesian.in_contact([s_worst], side_worst)[0]:
        held = largest_force(constraint, path, s_worst, side_worst)
        what = asked(constraint.terms(path, path.evaluate([s_worst], side_worst), side_worst)) + ", " + most_held(
            held, " at rest"
        )
        fix = "lower the normal force or raise the torque limits"
    else:
        what = "no contact force acts there: the robot's own weight alone needs more torque than the limits give"
        fix = "raise the torque limits"
    if m_worst < -ZERO_MARGIN:
        raise DynamicsError(f"the torque limits cannot hold the path {where}, even at rest: {what}; {fix}")
    raise DynamicsError(
        f"the path is not traversable {where}: the torque limits hold the tool there only at rest, "
        f"so the speed limit is zero ({what}); {fix}"
    )


def check_entries(joint: JointPath, transitions: list[Transition]) -> None:
    """Assumption A5 at every entry: A(q) = D J M^-1 J^T D^T > 0, else the impact law (3.2) is undefined."""
    robot, cartesian = joint.robot, joint.cartesian
    for tr in transitions[::2]:
        q = joint.evaluate([tr.s], "left").q[0]
        surface = cartesian.surface_at(tr.s, "right")
        p = robot.frame_position(q)
        J = robot.frame_jacobian(q)
        M = pin.crba(robot.model, robot.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        scale = float(surface.gradient(p) @ surface.gradient(p)) * np.linalg.norm(J @ np.linalg.solve(M, J.T), 2)
        gain = impact_gain(robot, surface, q)
        if not gain > A5_TOLERANCE * scale:
            raise DynamicsError(
                f"at the entry s = {tr.s:.6g} m, p = {(np.round(p, 6) + 0.0).tolist()} m, A(q) = D J M^-1 J^T D^T = {gain:.3g} "
                "violates assumption A5: the robot cannot move its contact point along the surface normal "
                "there; choose another entry point or surface"
            )


def check_solution(params: tuple, gridpoints: np.ndarray, sd: np.ndarray) -> None:
    """The plan (x = sd^2, u = dx / 2 delta) against the rows (a, b, c, F, h) toppra was given.

    The rows are normalized (the box |v| <= 1, or a band's rows in units of the
    largest torque half-range), so the excess is a fraction of a torque range.
    """
    a, b, c, F, h = params[:5]
    x = sd**2
    u = np.diff(x) / (2.0 * np.diff(gridpoints))
    v = a[:-1] * u[:, None] + b[:-1] * x[:-1, None] + c[:-1]
    excess = v @ np.asarray(F).T
    excess -= h
    if excess.max() > ROW_TOLERANCE:
        i = int(np.argmax(excess.max(axis=1)))
        raise SolverError(
            f"TOPP-RA's solution exceeds the torque limits by {excess[i].max():.3g} of their range on "
            f"[{gridpoints[i]:.6g}, {gridpoints[i + 1]:.6g}] m (a numerical failure); "
            "try another gridpoint count"
        )
