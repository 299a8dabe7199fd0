r"""Time scaling of a TOPP-RA instance, so that toppra's absolute tolerances fit any task.

toppra works in :math:`x = \dot s^2` and :math:`u = \ddot s` with a few absolute
constants: its forward pass lowers every :math:`x_{i+1}` by
:math:`\min(10^{-8}, 10^{-4} x_{i+1})` (a safety margin), and its seidel
solver keeps u and x within :math:`\pm 10^8`. For a slow task (x of order
1e-6, small torque limits) the margin of 1e-8 becomes a large change of
:math:`u = (x_{i+1} - x_i) / 2\Delta` and the plan breaks its limits; for a
fast one (x above 1e8) the bounds clip the solution. Solving instead in the
time :math:`\tilde t = t / k` (:math:`\tilde x = x / x_{ref}`,
:math:`\tilde u = u / x_{ref}`, :math:`x_{ref} = k^{-2}`, chosen by
:func:`speed_scale`) changes nothing but the units: a constraint row :math:`a u + b x + c` becomes
:math:`(a x_{ref}) \tilde u + (b x_{ref}) \tilde x + c`.

The margin itself moves the plan's :math:`\tilde u_i = (\tilde x_{i+1} - \tilde x_i)/2\Delta_i`
below the value toppra checked, by up to :math:`10^{-8}/2\Delta_i`, and with it
every row by :math:`|a_i| 10^{-8}/2\Delta_i`. For rows normalized to a box
:math:`|v| \le 1` (a constraint whose ``box_rows(path, gridpoints)`` says so, such as
:class:`~toppra_contact.constraints.contact_torque.ContactTorqueConstraint` for a requested force) that headroom is
reserved on the side the margin moves each row towards, so the plan keeps the
true box. At 1000 gridpoints on a path of length 1 this narrows the box by
5e-6 of its width.
"""

from __future__ import annotations

import numpy as np
from .. import _toppra  # noqa: F401  (first: toppra without its matplotlib.pyplot)
from toppra.constants import TINY
from toppra.constraint import LinearConstraint

from ..exceptions import SolverError


def zero_speed_error(s_a: float, s_b: float, p: np.ndarray, cause: str) -> SolverError:
    """The "would take forever" error: TOPP-RA's speed is zero on [s_a, s_b] (at p); ``cause`` says why."""
    return SolverError(
        f"the plan would take forever: TOPP-RA's speed is zero on [{s_a:.6g}, {s_b:.6g}] m "
        f"(p = {(np.round(p, 6) + 0.0).tolist()} m){cause}"
    )

class TimeScaled(LinearConstraint):
    """Any toppra linear constraint, in the scaled variables u / x_ref and x / x_ref.

    Args:
        constraint: The constraint in physical units.
        x_ref: Squared path speed that becomes 1 in the scaled instance.
    """

    def __init__(self, constraint: LinearConstraint, x_ref: float, drop_below: float = 0.0) -> None:
        super().__init__()
        self.constraint = constraint
        self.x_ref = float(x_ref)
        self.drop_below = float(drop_below)
        self.constraint_type = constraint.constraint_type
        self.discretization_type = constraint.discretization_type
        self.n_extra_vars = constraint.n_extra_vars
        self.identical = constraint.identical
        self.dof = constraint.dof

    @property
    def _format_string(self) -> str:  # toppra's repr, written when asked for
        return f"    Time-scaled (x_ref = {self.x_ref:.3g}):\n" + getattr(self.constraint, "_format_string", "")

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        a, b, c, F, g, ubound, xbound = self.constraint.compute_constraint_params(path, gridpoints, *args, **kwargs)
        k = self.x_ref
        if a is not None:
            box_rows = getattr(self.constraint, "box_rows", None)
            if box_rows is not None and box_rows(path, gridpoints):
                a, b, c = _reserve_margin(a, b, c, k, np.asarray(gridpoints, dtype=float))
            else:
                a, b = a * k, b * k
            if self.drop_below > 0.0:
                a, b = _drop_tiny(a, b, self.drop_below)
        return (
            a,
            b,
            c,
            F,
            g,
            None if ubound is None else ubound / k,
            None if xbound is None else xbound / k,
        )


def _reserve_margin(a: np.ndarray, b: np.ndarray, c: np.ndarray, x_ref: float, gridpoints: np.ndarray):
    r"""Rows |v| <= 1 scaled by ``x_ref`` and narrowed by what toppra's forward-pass margin can move them.

    The margin only ever lowers u (toppra also clamps x_i+1 into K_i+1, which
    lowers it or leaves it), so a row with a > 0 can only fall, one with a < 0
    only rise: only that side of the box is narrowed, by
    :math:`m = |\tilde a| \epsilon / 2\Delta_i` (:math:`\tilde a = a x_{ref}`,
    :math:`\epsilon` = toppra's TINY), to [-1 + m, 1] or [-1, 1 - m], and mapped
    back onto [-1, 1]: :math:`\tilde v \mapsto (\tilde v - \mu) / h` with the
    new centre :math:`\mu = \tilde a \epsilon / 4\Delta_i` and half-width
    :math:`h = 1 - |\mu|`. The last row has no step (m = 0). One pass, no
    intermediate copies of the scaled rows.
    """
    rate = np.zeros((a.shape[0], 1))
    rate[:-1, 0] = (x_ref * TINY / 4.0) / (gridpoints[1:] - gridpoints[:-1])  # mu = a * rate
    centre = a * rate
    half = 1.0 - np.abs(centre)
    worst = 2.0 * float(1.0 - half.min())  # the largest m
    if worst >= 0.5:
        i = int(np.argmin(half.min(axis=1)))
        raise SolverError(
            f"the grid interval [{gridpoints[i]:.6g}, {gridpoints[i + 1]:.6g}] m is too short for toppra's "
            f"fixed margin (it would take {min(worst, 1.0):.0%}{' or more' if worst >= 1.0 else ''} of a limit's "
            "range): use fewer gridpoints, or check the limits (one many orders of magnitude below the others, "
            "e.g. in the wrong units, does this)"
        )
    scale = x_ref / half
    return a * scale, b * scale, (c - centre) / half


def _drop_tiny(a: np.ndarray, b: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero the rows whose u and x coefficients are both below ``ratio`` of the largest at their gridpoint.

    A joint the path barely moves (a straight retract along one axis with a
    1e-6 slant) gives a row whose line in the (u, x) plane lies some 1e6 away;
    seidel projects onto it and leaves its 1e10 bound. Such a row binds only at
    speeds the others forbid; the planner uses this only to retry, and checks
    the result against the exact rows.
    """
    big_a = np.abs(a).max(axis=1, keepdims=True)
    big_b = np.abs(b).max(axis=1, keepdims=True)
    tiny = (np.abs(a) <= ratio * big_a) & (np.abs(b) <= ratio * big_b)
    return np.where(tiny, 0.0, a), np.where(tiny, 0.0, b)


def speed_scale(a: np.ndarray) -> float:
    r"""The time unit for :class:`TimeScaled`: the path acceleration that saturates a joint.

    From normalized torque rows (:math:`|a u + b x + c| \le 1`, ``a`` of shape
    (N, nq)): the median along the path of :math:`1 / \max_i |a_i|`. In the
    scaled instance the rows' u coefficients are then of order 1, and so, for a
    path of unit speed and curvature, are x and the rows' x coefficients, the
    scale toppra's solver tolerances are written for (seidel's 1e-10 and 1e-8).
    1 if a vanishes everywhere.
    """
    if not a.size:
        return 1.0
    largest = np.abs(a).max(axis=1)
    inverse = np.divide(1.0, largest, out=np.full(largest.shape, np.inf), where=largest > 0.0)
    # the median, by one partial sort (np.median's own checks cost more than the sort at small N)
    middle = [(inverse.size - 1) // 2, inverse.size // 2]
    u_star = 0.5 * np.partition(inverse, middle)[middle].sum()
    return float(u_star) if np.isfinite(u_star) and u_star > 0.0 else 1.0
