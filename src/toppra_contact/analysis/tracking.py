r"""How a simulated run tracked the plan where a process needs it: figures both engines report alike.

From the samples of a run (either engine):

- ``max_tangential_deviation`` (m): on the plan's contact pieces, the tool's
  distance from the planned point in the surface's tangent plane,
  :math:`|(I - n n^T)(p - P(s))|` with :math:`n` the plan's normal there: a
  part out of place moves the tool along :math:`n` with it, which a process
  tolerates; sideways is the path left;
- ``process_force_error``: the largest :math:`|f - f_{plan}| / \max(f_{plan},
  0.1 f_{max})` from :data:`PROCESS_SETTLE` after each planned entry (a force
  ramp's start) to the planned exit (its end), relative to the request or, where
  the request is smaller (a ramp's ends), to a tenth of the largest (as
  ``contact_force_error``); ``process_contact_lost``: the force at or below 0 in
  that window where the plan asks for at least a tenth of its largest (at a ramp's
  very ends an early lift-off is the force error's business);
- ``max_torque_ratio``: the largest :math:`|T_i| / T_i^{max}` of the torques
  applied, feed-forward and feedback, against the plan's torque limits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: s after each planned entry from which the process force must be held (a ramp's start plus 50 ms).
PROCESS_SETTLE = 0.05
#: The force error is relative to the request or to this fraction of the largest request (as the reports').
FLOOR = 0.1


def planned_windows(planned: np.ndarray) -> list[tuple[int, int]]:
    """(first, end) sample indices of each run of samples on the plan's contact pieces."""
    flags = np.concatenate([[False], np.asarray(planned, dtype=bool), [False]]).astype(int)
    return list(zip(np.flatnonzero(np.diff(flags) == 1), np.flatnonzero(np.diff(flags) == -1)))


def tracking_figures(
    t: np.ndarray, p: np.ndarray, p_planned: np.ndarray, normal: np.ndarray | None, planned: np.ndarray,
    force: np.ndarray, requested: np.ndarray, torque: np.ndarray | None, limit: np.ndarray | None,
    settle: float = PROCESS_SETTLE,
) -> dict[str, Any]:
    """The figures of the module docstring from a run's samples (``force`` 0 where the tool is off the surface)."""
    planned = np.asarray(planned, dtype=bool)
    out: dict[str, Any] = {}
    if normal is not None and planned.any():
        d = (p - p_planned)[planned]
        n = normal[planned]
        sideways = d - n * np.einsum("ij,ij->i", d, n)[:, None]
        out["max_tangential_deviation"] = float(np.linalg.norm(sideways, axis=1).max())
    else:
        out["max_tangential_deviation"] = 0.0
    largest = float(np.max(requested, initial=0.0))
    errors, lost = [0.0], []
    for a, b in planned_windows(planned):
        window = np.arange(a, b)
        window = window[t[window] >= t[a] + settle]
        if not window.size:
            continue
        asked = requested[window]
        scale = np.maximum(asked, FLOOR * largest) if largest > 0.0 else np.ones(window.size)
        errors.append(float(np.max(np.abs(force[window] - asked) / scale)))
        gone = window[(force[window] <= 0.0) & (asked >= FLOOR * largest) & (asked > 0.0)]
        if gone.size:
            lost.append(float(t[gone[0]]))
    out["process_force_error"] = max(errors)
    out["process_contact_lost"] = bool(lost)
    out["process_contact_lost_at"] = min(lost) if lost else None
    out["process_settle"] = settle
    if torque is not None and limit is not None:
        lower, upper = limit[:, 0], limit[:, 1]
        ratio = np.where(torque >= 0.0, torque / upper, torque / lower)
        out["max_torque_ratio"] = float(ratio.max())
    return out
