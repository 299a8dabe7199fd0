r"""``verify --robustness``: a stated grid of the errors every real cell has, and the process criteria a run must meet.

The grid (:data:`ROBUSTNESS_CASES`): the plan as it is; an unmodelled payload of
0.5 kg at the tool; every link's mass and inertia times 1.1 and 0.9; each part
1 mm nearer the tool and 1 mm further, and tilted by 1° (rising ahead of the
entry, :class:`~.perturbation.Perturbation`); a Coulomb coefficient of 0.1 and 0.3
where the plan assumed its own. Each run is judged by :data:`PROCESS_CRITERIA`
(:func:`process_verdict`), what a polishing cell needs:

- the normal force within 5 % of the plan from 50 ms after each planned entry (a
  force ramp's start) to the planned exit (``process_force_error``,
  :mod:`.tracking`);
- contact never lost in that window;
- every touch-down slower than 1 cm/s, and none missed;
- the tool within 1 mm of the path in the surface's tangent plane;
- the joint torques applied, feed-forward and feedback, within the torque limits.

A run that breaks them is re-run with more steps (:func:`~.verdict.step_check` under
:func:`process_criteria`), as ``verify`` does its own: its row is of the run that passes where the
failure was the simulator's integration error, else of the run as asked. A run that diverges fails (its
row has no figures, ``diverged_at`` its time), judged with more steps like any other: the grid goes on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import radians
from typing import Any, Mapping

from .verdict import DIVERGED, Criteria, StepCheck, diverged_phrase

#: The bound of each process criterion: relative force error, m/s, m, torque / limit.
PROCESS_CRITERIA: dict[str, float] = {
    "force_error": 0.05,
    "touchdown_speed": 0.01,
    "tangential_deviation": 1e-3,
    "torque_ratio": 1.0 + 1e-6,  # a time-optimal plan's own torques reach 1, to the dense checks' tolerance
}

#: The report's figure each criterion bounds, its name in a verdict, and its unit.
CRITERIA_FIGURES: dict[str, tuple[str, str, str]] = {
    "force_error": ("process_force_error", "force error", ""),
    "touchdown_speed": ("touchdown_speed", "touch-down", "m/s"),
    "tangential_deviation": ("max_tangential_deviation", "sideways", "m"),
    "torque_ratio": ("max_torque_ratio", "torque/limit", ""),
}

#: The report's events the criteria judge: contact lost in the process window, a touch-down missed, a divergence.
PROCESS_EVENTS = ("process_contact_lost", "contact_missed_at", DIVERGED)


@dataclass(frozen=True)
class RobustnessCase:
    """One model error of the grid: its label and the :class:`~.perturbation.Perturbation` fields it sets."""

    label: str
    error: dict[str, Any] = field(default_factory=dict)


ROBUSTNESS_CASES: tuple[RobustnessCase, ...] = (
    RobustnessCase("as planned"),
    RobustnessCase("payload 0.5 kg", {"payload": 0.5}),
    RobustnessCase("masses x 1.1", {"mass_scale": 1.1}),
    RobustnessCase("masses x 0.9", {"mass_scale": 0.9}),
    RobustnessCase("surface +1 mm", {"approach_error": 1e-3}),
    RobustnessCase("surface -1 mm", {"approach_error": -1e-3}),
    RobustnessCase("tilted 1 deg", {"tilt": radians(1.0)}),
    RobustnessCase("friction 0.1", {"friction": 0.1}),
    RobustnessCase("friction 0.3", {"friction": 0.3}),
)

#: The report's keys a row of the table keeps.
ROW_KEYS = ("max_path_deviation", "max_tangential_deviation", "contact_force_error", "process_force_error",
            "touchdown_speed", "max_torque_ratio", "max_penetration", "contact_lost", "process_contact_lost",
            "contact_missed_at", DIVERGED, "diverged_where")


def process_verdict(report: Mapping[str, Any], criteria: Mapping[str, float] | None = None) -> list[str]:
    """What a run breaks of the process criteria, one phrase each (empty if nothing)."""
    limits = {**PROCESS_CRITERIA, **(criteria or {})}
    failed = diverged_phrase(report)
    for name, (key, label, unit) in CRITERIA_FIGURES.items():
        value = report.get(key)
        if value is not None and value > limits[name]:
            unit = f" {unit}" if unit else ""
            failed.append(f"{label} {value:.3g}{unit} > {limits[name]:g}{unit}")
    if report.get("process_contact_lost"):
        failed.append(f"contact lost from t = {report['process_contact_lost_at']:.4f} s")
    if report.get("contact_missed_at") is not None:
        failed.append(f"no touch-down on the contact planned from t = {report['contact_missed_at']:.4f} s")
    return failed


def process_criteria(criteria: Mapping[str, float] | None = None) -> Criteria:
    """The process criteria as :func:`~.verdict.step_check` judges by them (those given replacing theirs)."""
    return Criteria({**PROCESS_CRITERIA, **(criteria or {})}, CRITERIA_FIGURES, PROCESS_EVENTS, process_verdict)


def robustness_row(case: RobustnessCase, controller: str, report: Mapping[str, Any],
                   criteria: Mapping[str, float] | None = None, check: StepCheck | None = None) -> dict[str, Any]:
    """One row of the table: the case, the controller's label, the figures and the verdict (of ``report``, the
    run ``check`` chose), the integrator's steps, and ``check``'s account (``"step_check"``) where given."""
    row = {"case": case.label, "controller": controller, **{key: report.get(key) for key in ROW_KEYS},
           "failed": process_verdict(report, criteria), "integrator": report.get("integrator")}
    if check is not None:
        row["step_check"] = check.as_dict()
    return row
