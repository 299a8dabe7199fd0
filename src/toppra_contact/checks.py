r"""Dense checks of a plan: every limit and the contact on samples between the gridpoints.

On the plan's dense samples (:meth:`ContourPlan.sample`):

- ``max_torque_ratio``: the largest :math:`T_i / T_i^{max}` (for :math:`T_i \ge 0`) or
  :math:`T_i / T_i^{min}` (for :math:`T_i < 0`), i.e. :math:`|T_i| / \text{limit}_i`
  for a symmetric box (4.12); at most 1 for a plan within its limits;
- ``max_contact_error``: the largest :math:`|\phi(H(q))|` on contact samples (the
  surface's own units, m^2 for the cylinder's :math:`\phi`), with
  ``max_contact_distance`` the largest distance to the surface in m;
- ``contact_force_error``: the largest relative error between the requested normal
  force and the one the planned torques produce at the planned state, from
  Pinocchio's constrained forward dynamics (:mod:`.constrained`), independent of
  the contact term the planner put into the torques.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .constrained import constrained_acceleration
from .trajectory import ContourPlan


def held_normal_force(plan: ContourPlan, samples: dict[str, np.ndarray]) -> np.ndarray:
    """Normal force (N) the planned torques produce at each planned state, 0 on free samples.

    From Pinocchio's constrained forward dynamics with the state (q, qd) and
    torque tau of each sample (:func:`.constrained.constrained_acceleration`).
    """
    robot = plan.joint_path.robot
    cartesian = plan.joint_path.cartesian
    out = np.zeros(samples["t"].size)
    for k in np.flatnonzero(samples["in_contact"]):
        surface = _surface(cartesian, float(samples["s"][k]))
        _, lam, row = constrained_acceleration(robot, surface, samples["q"][k], samples["qd"][k], samples["tau"][k])
        out[k] = lam * row.gradient_norm
    return out


def _surface(cartesian, s: float):
    """The surface of the contact piece holding s (its entry is a right-, its exit a left-hand limit)."""
    return cartesian.surface_at(s, "right") or cartesian.surface_at(s, "left")


def check_plan(plan: ContourPlan, samples: dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """The dense checks above, as plain JSON-able values."""
    out = plan.sample() if samples is None else samples
    robot = plan.joint_path.robot
    cartesian = plan.joint_path.cartesian
    lo, hi = plan.torque_limit[:, 0], plan.torque_limit[:, 1]
    tau = out["tau"]
    ratio = np.where(tau >= 0.0, tau / hi, tau / lo)
    worst = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    contact = np.flatnonzero(out["in_contact"])
    phi, distance = np.zeros(contact.size), np.zeros(contact.size)
    for j, k in enumerate(contact):
        surface = _surface(cartesian, float(out["s"][k]))
        p = robot.frame_position(out["q"][k])
        phi[j], distance[j] = abs(float(surface.phi(p))), surface.distance(p)
    held = held_normal_force(plan, out)[contact]
    requested = out["normal_force"][contact]
    pressing = requested > 0.0
    force_error = np.abs(held[pressing] - requested[pressing]) / requested[pressing]
    return {
        "max_torque_ratio": float(ratio[worst]),
        "max_torque_ratio_at": {"t": float(out["t"][worst[0]]), "joint": int(worst[1])},
        "max_contact_error": float(phi.max(initial=0.0)),
        "contact_error_measure": "phi",
        "max_contact_distance": float(distance.max(initial=0.0)),
        "contact_force_error": float(force_error.max(initial=0.0)),
        "dense_samples": int(out["t"].size),
    }
