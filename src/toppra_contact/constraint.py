r"""The joint-torque constraint with the contact term, as a toppra constraint (4.10)-(4.13).

Along the joint path, (4.10) reads

.. math::

    T = \underbrace{M B}_{a(s)} \ddot s
      + \underbrace{(M \bar B + C(Q, B) B)}_{b(s)} \dot s^2
      + \underbrace{g(Q) - J^T D^T \Lambda(s) u(s)}_{c(s)},

and the torque box (4.12) :math:`T^{min} \le T \le T^{max}` makes it a
canonical linear constraint of toppra: :math:`a u + b x + c = v`,
:math:`F v \le g` with :math:`u = \ddot s`, :math:`x = \dot s^2`.

At a breakpoint s1 or s2 the curvature and the contact term jump (the cusps
and jumps of the paper's Fig. 8). The constraint row of gridpoint i governs
the interval [s_i, s_i+1]: its start is evaluated as a right-hand limit and,
with the interpolation scheme, its end as a left-hand limit, so each side of a
breakpoint sees its own piece of the path.

Beyond the paper, the contact enters as :math:`-w(s) f` with :math:`w = J^T(n - \mu t)`
(Coulomb friction, :mod:`.forces`), and the normal force f may be a decision
variable in a band :math:`[f^{min}, f^{max}]`. Since f enters linearly, it is
eliminated exactly by Fourier-Motzkin (:func:`eliminate_force`): the result is
again a canonical linear constraint in (u, x), which toppra's seidel solver
handles, and the torque limits stay exact.

Between two gridpoints toppra's interpolation scheme holds u constant and
x linear, but T(s) is not linear in s: checked only at the interval's ends,
a torque can overshoot its limit inside by O(delta^2) (1e-5 of the limit at 50
gridpoints on the paper's arc, 5e-3 at 10). For a requested force each
interval therefore also gets its midpoint m: with e = T_m - (T_0 + T_1)/2 the
bulge of the quadratic through the three values, that quadratic stays in the
box iff T_0 + e and T_1 + e do too (its extremum exceeds max(T_0, T_1) by at
most max(e, 0), and falls below min(T_0, T_1) by at most max(-e, 0)). These
rows are linear in (u, x); what is left inside an interval is the cubic
remainder, O(delta^3). (A force band's eliminated rows pair joints by the sign
of w, which may change inside an interval; they keep the two-block rows.)

The rows handed to toppra are normalized, v = (T - T_mid)/T_half with |v| <= 1
(a band's rows divided by the largest T_half), so that its solver's absolute
tolerances mean the same for any torque scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from toppra.constraint import DiscretizationType, LinearConstraint

from .dynamics import ForceProfile, contact_directions, free_torques, generalized_directions
from .exceptions import DynamicsError
from .forces import ContactLaw, contact_laws, force_band, friction_at
from .kinematics import JointPath, JointSamples
from .path import Side


@dataclass
class ContactTerms:
    r"""T = a u + b x + g - w f with f in [f_lo, f_hi], at N samples.

    Attributes:
        a, b, g, w: Shape (N, nq): M B, M Bbar + C B, gravity, and J^T (n - mu t).
        f_lo, f_hi: Shape (N,): the normal force band (equal for a requested force, 0 when free).
    """

    a: np.ndarray
    b: np.ndarray
    g: np.ndarray
    w: np.ndarray
    f_lo: np.ndarray
    f_hi: np.ndarray

    def stack(self, other: "ContactTerms") -> "ContactTerms":
        return ContactTerms(*(np.concatenate([x, y]) for x, y in zip(self.fields(), other.fields())))

    def fields(self) -> tuple[np.ndarray, ...]:
        return self.a, self.b, self.g, self.w, self.f_lo, self.f_hi

    def replace(self, index: np.ndarray, other: "ContactTerms") -> None:
        """Overwrite samples ``index`` with those of ``other``."""
        for mine, theirs in zip(self.fields(), other.fields()):
            mine[index] = theirs


def eliminate_force(terms: ContactTerms, torque_limit: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Rows :math:`\alpha u + \beta x + \gamma \le 0` equivalent to: some f in the band keeps T in its box.

    Each inequality is :math:`\alpha u + \beta x + \gamma + \kappa f \le 0`: the
    torque rows :math:`T_i \le T^{max}_i` (:math:`\kappa = -w_i`) and
    :math:`T_i \ge T^{min}_i` (:math:`\kappa = w_i`), and the band
    :math:`f \le f^{hi}` (:math:`\kappa = 1`), :math:`f \ge f^{lo}` (:math:`\kappa = -1`).
    Of each joint's pair one row bounds f from above (:math:`\kappa \ge 0`) and
    the other from below. Fourier-Motzkin: f exists iff every upper bound is
    above every lower bound, i.e. for each pair (p above, q below) the row
    :math:`\kappa_p \,\mathrm{row}_q + |\kappa_q| \,\mathrm{row}_p \le 0`
    (divided by :math:`\max(\kappa_p, |\kappa_q|)` to keep torque scale). A row
    with :math:`\kappa = 0` (w_i = 0) pairs with the band's opposite bound into
    itself. The pairs band-band and a joint with itself give constants
    (:math:`f^{lo} \le f^{hi}`, :math:`T^{min} \le T^{max}`) and are left out:
    n^2 + n rows for n joints. Returns alpha, beta, gamma of shape (N, n^2 + n).
    """
    lo, hi = torque_limit[:, 0], torque_limit[:, 1]
    n = terms.a.shape[1]
    one = np.ones_like(terms.f_lo)[:, None]
    zero = np.zeros_like(one)
    # (alpha, beta, gamma, kappa) of T <= hi and of T >= lo, shape (N, n) each
    upper_torque = np.stack([terms.a, terms.b, terms.g - hi, -terms.w], axis=-1)
    lower_torque = np.stack([-terms.a, -terms.b, lo - terms.g, terms.w], axis=-1)
    bounds_above = (terms.w <= 0.0)[..., None]  # T <= hi bounds f from above where w <= 0
    above = np.where(bounds_above, upper_torque, lower_torque)
    below = np.where(bounds_above, lower_torque, upper_torque)
    band_above = np.stack([zero, zero, -terms.f_hi[:, None], one], axis=-1)  # f - f_hi <= 0
    band_below = np.stack([zero, zero, terms.f_lo[:, None], -one], axis=-1)  # f_lo - f <= 0
    above = np.concatenate([band_above, above], axis=1)  # (N, n + 1, 4), band first
    below = np.concatenate([band_below, below], axis=1)
    pairs = [(p, q) for p in range(n + 1) for q in range(n + 1) if p != q]
    rows = []
    for p, q in pairs:
        kp, kq = above[:, p, 3:], -below[:, q, 3:]
        scale = np.maximum(kp, kq)
        combined = (kp * below[:, q, :3] + kq * above[:, p, :3]) / np.where(scale > 0.0, scale, 1.0)
        # two joints with w = 0: no f to eliminate; their rows come from the band pairs, so
        # repeat one of them here rather than writing 0 <= 0
        rows.append(np.where(scale > 0.0, combined, above[:, p, :3]))
    alpha, beta, gamma = np.moveaxis(np.stack(rows, axis=1), -1, 0)
    return alpha, beta, gamma


class ContactTorqueConstraint(LinearConstraint):
    """Torque limits (4.12) on a unilaterally constrained robot pressing on a surface.

    Args:
        torque_limit: Shape (nq,) for |T_i| <= limit_i, or (nq, 2) for [lower, upper].
        force: The requested normal force f_n(s) in newtons on every contact piece, or
            one :class:`~toppra_contact.forces.ContactLaw` for all of them, or one per
            contact piece (a band, friction).
        discretization_scheme: toppra's Collocation or Interpolation (default).
        midpoints: With interpolation and a requested force, also constrain each interval's
            midpoint so that the torques stay within their limits inside it (the default);
            without, the rows are toppra's two-block interpolation rows.
    """

    def __init__(
        self,
        torque_limit: Sequence[float] | np.ndarray,
        force: ForceProfile | ContactLaw | Sequence[ContactLaw],
        discretization_scheme: DiscretizationType = DiscretizationType.Interpolation,
        midpoints: bool = True,
    ) -> None:
        super().__init__()
        limit = np.asarray(torque_limit, dtype=float)
        if limit.ndim == 1:
            limit = np.stack([-limit, limit], axis=1)
        if (
            limit.ndim != 2
            or limit.shape[1] != 2
            or not np.all(np.isfinite(limit))
            or not np.all(limit[:, 0] < limit[:, 1])
        ):
            raise DynamicsError(
                f"torque limits must be a finite, increasing [lower, upper] pair per joint "
                f"(or a positive bound |T_i| <= limit_i), got {np.asarray(torque_limit).tolist()}"
            )
        self.torque_limit = limit
        self.midpoints = bool(midpoints)
        #: The rows are of v = (T - torque_center) / torque_half, |v| <= 1.
        self.torque_center = limit.mean(axis=1)
        self.torque_half = 0.5 * (limit[:, 1] - limit[:, 0])
        self._memo: tuple[JointPath, np.ndarray, GridTerms] | None = None
        self.force = force
        self.dof = limit.shape[0]
        self.identical = True
        self.set_discretization_type(discretization_scheme)
        self._format_string = f"    Torque limit: {limit.tolist()}\n"

    def laws(self, path: JointPath) -> list[ContactLaw]:
        """The contact law of each contact piece of the path."""
        return contact_laws(self.force, path.cartesian)

    def terms(self, path: JointPath, samples: JointSamples, side: Side) -> ContactTerms:
        """a, b, g, w and the force band at the samples (4.10 with friction)."""
        robot = path.robot
        laws = self.laws(path)
        f_lo, f_hi = force_band(path.cartesian, laws, samples.s, side)
        mu = friction_at(path.cartesian, laws, samples.s, side)
        directions = contact_directions(path.cartesian, samples.s, side, mu)
        # one RNEA per quantity and sample, all in one batched call: g = RNEA(q, 0, 0),
        # M B = RNEA(q, 0, B) - g and M Bbar + C(q, B) B = RNEA(q, B, Bbar) - g (C quadratic in the velocity)
        q, B, zero = samples.q, samples.B, np.zeros_like(samples.q)
        g, a, b = np.split(free_torques(robot, np.vstack([q, q, q]), np.vstack([zero, zero, B]),
                                        np.vstack([zero, B, samples.Bbar])), 3)
        a, b = a - g, b - g
        w = generalized_directions(robot, samples.q, directions, samples.J)
        return ContactTerms(a, b, g, w, f_lo, f_hi)

    def coefficients(self, path: JointPath, samples: JointSamples, side: Side) -> tuple[np.ndarray, ...]:
        """a(s), b(s), c(s) = g - w f of (4.10) at the samples, shape (N, nq) each.

        For a band, c is that of its lower end.
        """
        terms = self.terms(path, samples, side)
        return terms.a, terms.b, terms.g - terms.w * terms.f_lo[:, None]

    def chooses_force(self, path: JointPath, gridpoints: np.ndarray) -> bool:
        """Whether a force band of non-zero width leaves the normal force to the planner on this grid.

        A band {min = f, max = f} is the requested force f: the same rows.
        """
        if not any(law.chosen for law in self.laws(path)):
            return False
        t = self.grid_terms(path, gridpoints)
        return any(np.any(x.f_hi > x.f_lo) for x in (t.start, t.end, t.mid))

    def box_rows(self, path: JointPath, gridpoints: np.ndarray) -> bool:
        """Whether the rows on this grid are the normalized box |v| <= 1 (a requested force everywhere)."""
        return not self.chooses_force(path, gridpoints)

    def normalized(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Rows:
        """Rows of v = (T - T_mid) / T_half, so that the box is |v_i| <= 1."""
        return Rows(a / self.torque_half, b / self.torque_half, (c - self.torque_center) / self.torque_half)

    def box(self, terms: ContactTerms) -> Rows:
        """The normalized torque rows of a requested force (the band's lower end)."""
        return self.normalized(terms.a, terms.b, terms.g - terms.w * terms.f_lo[:, None])

    def _rows(self, terms: ContactTerms, chosen: bool):
        """(a, b, c, F, h) of toppra's canonical form for one evaluation per sample."""
        if chosen:
            alpha, beta, gamma = eliminate_force(terms, self.torque_limit)
            m = alpha.shape[1]
            scale = float(self.torque_half.max())
            return alpha / scale, beta / scale, gamma / scale, np.eye(m), np.zeros(m)
        rows = self.box(terms)
        return rows.a, rows.b, rows.c, np.vstack([np.eye(self.dof), -np.eye(self.dof)]), np.ones(2 * self.dof)

    def grid_terms(self, path: JointPath, gridpoints: np.ndarray) -> GridTerms:
        """The terms at every gridpoint (both sides of breakpoints) and interval midpoint.

        The last result is kept: the planner inspects the rows of a sub-problem
        before toppra asks for them.
        """
        if path.dof != self.dof:
            raise DynamicsError(f"{self.dof} torque limits given for a robot with {path.dof} joints")
        gridpoints = np.asarray(gridpoints, dtype=float)
        if self._memo is not None and self._memo[0] is path and np.array_equal(self._memo[1], gridpoints):
            return self._memo[2]
        # start of each interval (and the last gridpoint) from inside the path's interval; interval
        # ends as left-hand limits, which differ from the starts only at breakpoints. One pass per side.
        inner = np.flatnonzero(np.isin(gridpoints[1:-1], path.cartesian.breakpoints))
        left_s = np.concatenate([gridpoints[1:-1][inner], gridpoints[-1:]])
        left_samples = path.evaluate(left_s, "left")
        left = self.terms(path, left_samples, "left")
        last = ContactTerms(*(x[-1:] for x in left.fields()))
        right = path.evaluate(gridpoints[:-1], "right")
        start = self.terms(path, right, "right").stack(last)
        end = ContactTerms(*(x[1:].copy() for x in start.fields()))
        if inner.size:
            end.replace(inner, ContactTerms(*(x[:-1] for x in left.fields())))
        # midpoints lie inside their interval, never on a breakpoint
        mid_samples = path.evaluate(0.5 * (gridpoints[:-1] + gridpoints[1:]), "right")
        terms = GridTerms(
            gridpoints,
            start,
            end,
            self.terms(path, mid_samples, "right"),
            np.vstack([right.q, left_samples.q[-1:]]),
            mid_samples.q,
        )
        self._memo = (path, gridpoints.copy(), terms)
        return terms

    def grid_rows(self, path: JointPath, gridpoints: np.ndarray) -> GridRows:
        """The normalized box rows on the grid (a requested force; a band's lower end otherwise)."""
        t = self.grid_terms(path, gridpoints)
        return GridRows(t.gridpoints, self.box(t.start), self.box(t.end), self.box(t.mid), t.q_start, t.q_mid)

    def compute_constraint_params(self, path: JointPath, gridpoints: np.ndarray, *args, **kwargs):
        terms = self.grid_terms(path, gridpoints)
        chosen = self.chooses_force(path, gridpoints)
        if self.discretization_type == DiscretizationType.Collocation:
            return (*self._rows(terms.start, chosen), None, None)
        if not chosen and self.midpoints:
            a, b, c = self.grid_rows(path, gridpoints).interpolation()
            blocks = a.shape[1] // self.dof
            F = np.kron(np.eye(blocks), np.vstack([np.eye(self.dof), -np.eye(self.dof)]))
            return a, b, c, F, np.ones(2 * self.dof * blocks), None, None
        # toppra's two-block interpolation rows (a band's, or without midpoints): constraint at
        # s_i+1 with x_i+1 = x_i + 2 delta u_i
        end = ContactTerms(*(x.copy() for x in terms.end.fields()))
        end.a = end.a + 2.0 * np.diff(terms.gridpoints)[:, None] * end.b
        end = end.stack(ContactTerms(*(x[-1:] for x in terms.start.fields())))
        a, b, c, F, h = self._rows(terms.start, chosen)
        a_end, b_end, c_end, _, _ = self._rows(end, chosen)
        zeros = np.zeros_like(F)
        F_int = np.block([[F, zeros], [zeros, F]])
        return (
            np.hstack([a, a_end]),
            np.hstack([b, b_end]),
            np.hstack([c, c_end]),
            F_int,
            np.concatenate([h, h]),
            None,
            None,
        )


@dataclass
class GridTerms:
    """The :class:`ContactTerms` of a grid s_0 < ... < s_N.

    Attributes:
        start: At s_i as the start of interval i (a right-hand limit), and at s_N
            as a left-hand limit; N + 1 samples.
        end: At s_i+1 as the end of interval i (a left-hand limit); N samples.
        mid: At (s_i + s_i+1) / 2; N samples.
        q_start, q_mid: Joint positions at the start and mid samples.
    """

    gridpoints: np.ndarray
    start: ContactTerms
    end: ContactTerms
    mid: ContactTerms
    q_start: np.ndarray
    q_mid: np.ndarray


@dataclass
class Rows:
    """v = a u + b x + c at N samples, each of shape (N, nq)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def __call__(self, u: np.ndarray, x: np.ndarray) -> np.ndarray:
        """v for u, x of shape (N,)."""
        return self.a * u[:, None] + self.b * x[:, None] + self.c


@dataclass
class GridRows:
    """Normalized torque rows (|v| <= 1) of a grid s_0 < ... < s_N.

    Attributes:
        gridpoints: s_0 ... s_N.
        start: At s_i as the start of interval i (a right-hand limit), and at s_N
            as a left-hand limit; N + 1 samples.
        end: At s_i+1 as the end of interval i (a left-hand limit); N samples.
        mid: At (s_i + s_i+1) / 2; N samples.
        q_start, q_mid: Joint positions at the start and mid samples.
    """

    gridpoints: np.ndarray
    start: Rows
    end: Rows
    mid: Rows
    q_start: np.ndarray
    q_mid: np.ndarray

    def interpolation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """toppra's interpolation rows in (u_i, x_i), four blocks per interval, shape (N + 1, 4 nq).

        Blocks: T_0 at s_i; T_1 at s_i+1 with x_i+1 = x_i + 2 delta u; and T_0 + e,
        T_1 + e with the midpoint's T_m (x_m = x_i + delta u), e = T_m - (T_0 + T_1)/2.
        The last row (no interval) repeats T_0 at s_N.
        """
        delta = np.diff(self.gridpoints)[:, None]
        s, e, m = self.start, self.end, self.mid
        first = (s.a[:-1], s.b[:-1], s.c[:-1])
        second = (e.a + 2.0 * delta * e.b, e.b, e.c)
        middle = (m.a + delta * m.b, m.b, m.c)
        bulge_0 = tuple(mi + 0.5 * (fi - si) for mi, fi, si in zip(middle, first, second))
        bulge_1 = tuple(mi + 0.5 * (si - fi) for mi, fi, si in zip(middle, first, second))
        last = (s.a[-1:], s.b[-1:], s.c[-1:])
        return tuple(
            np.vstack([np.hstack(blocks), np.hstack([end] * 4)])
            for blocks, end in zip(zip(first, second, bulge_0, bulge_1), last)
        )

    def rest_margin(self) -> np.ndarray:
        """:func:`rest_margin` at the start samples, then at the end samples, then at the midpoints."""
        a = np.vstack([self.start.a, self.end.a, self.mid.a])
        c = np.vstack([self.start.c, self.end.c, self.mid.c])
        return rest_margin(a, c)


def rest_margin(a: np.ndarray, c: np.ndarray, sign: int = 0) -> np.ndarray:
    r"""How far inside the box the torques can be at rest: :math:`\max_u \min_i (1 - |a_i u + c_i|)`.

    For normalized rows (|v| <= 1) at x = 0, per sample (shape (N, nq) each);
    ``sign`` = -1 or +1 restricts u to u <= 0 or u >= 0 (the deceleration that
    ends at a rest point, the acceleration that leaves one). 1 is the centre
    of the box; 0 means a single u (or only u = 0) keeps the torques in it, so
    no speed (or no stop, no start) is possible; below 0 the limits cannot
    hold the tool at all. Each joint's set of admissible u at level t is an
    interval, and intervals on a line share a point iff every two of them do
    (Helly in 1-D), the half-line of the sign included: so the margin is the
    least over joints with a_i = 0 of 1 - |c_i|, over pairs of
    1 - |c_i a_j - c_j a_i| / (|a_i| + |a_j|) (where their intervals, centres
    -c/a and radii (1 - t)/|a|, just touch), and with a sign over joints of
    1 - sign c_i sgn(a_i) (where an interval's end reaches u = 0).
    """
    margin = np.ones(a.shape[0])
    fixed = a == 0.0
    margin = np.minimum(margin, np.where(fixed, 1.0 - np.abs(c), 1.0).min(axis=1, initial=1.0))
    n = a.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            den = np.abs(a[:, i]) + np.abs(a[:, j])
            num = np.abs(c[:, i] * a[:, j] - c[:, j] * a[:, i])
            pair = np.where(den > 0.0, 1.0 - num / np.where(den > 0.0, den, 1.0), 1.0)
            margin = np.minimum(margin, pair)
    if sign:
        reach = np.where(fixed, 1.0, 1.0 - sign * c * np.sign(a))
        margin = np.minimum(margin, reach.min(axis=1, initial=1.0))
    return margin
