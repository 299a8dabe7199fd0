"""When a simulated run of a plan fails: the tolerances of ``verify`` and the figures they bound.

A simulation report (either engine) has ``max_path_deviation`` (m, the tool point's
largest distance from the planned P(s(t))), ``contact_force_error`` (the largest
relative error of the normal force in contact; MuJoCo's from ``settle`` after each
touch-down), ``contact_lost`` / ``contact_lost_at``, ``contact_missed_at`` (a planned contact
never touched), ``max_penetration`` (m) and
``touchdown_speed`` (m/s, the largest normal speed towards the surface at a
touch-down). :func:`failed_verification` names those beyond their tolerance.

A run that fails may fail by the simulator's own integration error (steps too long for a light, fast
arm), not the plan's: :func:`step_check` re-runs it with twice the steps and compares (RK4's error falls
16-fold per doubling; a failure the plan makes stays). It judges by verify's tolerances
(:func:`verify_criteria`) or by any other :class:`Criteria` (``verify --robustness``'s process criteria).

A run that diverges (:class:`~toppra_contact.exceptions.SimulationDiverged`: RK4's state overflowed, MuJoCo's
went NaN or huge) is a run that failed, not bad input: :func:`diverging` makes it a report of its own
(:func:`diverged_report`, no figures, ``diverged_at`` the time) that every criteria judge as an event: it
never passes, and never blames the plan either (an overflow is numerical: the finer runs decide, and a run
that diverges to the end has not converged).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

from ..exceptions import SimulationDiverged

#: Defaults of verify's tolerances: path deviation (m), relative force error, penetration (m), touch-down speed (m/s).
VERIFY_TOLERANCES: dict[str, float] = {
    "path_deviation": 1e-3,
    "force_error": 0.01,
    "penetration": 1e-4,
    "touchdown_speed": 0.01,
}

#: The report's figure that each tolerance bounds, its name in a warning, and its unit.
BOUNDED: dict[str, tuple[str, str, str]] = {
    "path_deviation": ("max_path_deviation", "path deviation", "m"),
    "force_error": ("contact_force_error", "force error", ""),
    "penetration": ("max_penetration", "penetration", "m"),
    "touchdown_speed": ("touchdown_speed", "touch-down speed", "m/s"),
}


#: The report's key of a run that diverged: the time (s) of the interval or step it diverged in, else absent.
DIVERGED = "diverged_at"


def diverged_report(error: SimulationDiverged) -> dict[str, Any]:
    """A diverged run's report: no figures (its state overflowed), the time and place, the run's settings."""
    return {**error.settings, "diverged": True, DIVERGED: error.t, "diverged_where": error.where,
            "diverged_message": str(error)}


def diverging(run: Callable[..., tuple[Any, Mapping[str, Any]]]) -> Callable[..., tuple[Any, Mapping[str, Any]]]:
    """``run`` whose divergence is a run that failed, ``(None, diverged_report)``, not an error (only
    :class:`SimulationDiverged` is caught: a setting refused up front stays the caller's error)."""

    def guarded(*args: Any) -> tuple[Any, Mapping[str, Any]]:
        try:
            return run(*args)
        except SimulationDiverged as error:
            return None, diverged_report(error)

    return guarded


def diverged_phrase(report: Mapping[str, Any]) -> list[str]:
    """A diverged run's failure, one phrase (``diverged at t = 1.2340 s, in free flight``); else none."""
    if report.get(DIVERGED) is None:
        return []
    where = report.get("diverged_where")
    return [f"diverged at t = {report[DIVERGED]:.4f} s" + (f", {where}" if where else "")]


def failed_verification(report: Mapping[str, Any], tolerances: Mapping[str, float] | None = None) -> list[str]:
    """What the simulated run breaks, one phrase each (empty if nothing): figures beyond their tolerance, contact lost."""
    limits = {**VERIFY_TOLERANCES, **(tolerances or {})}
    failed = diverged_phrase(report)
    for name, (key, label, unit) in BOUNDED.items():
        value = report.get(key)
        if value is not None and value > limits[name]:
            unit = f" {unit}" if unit else ""
            failed.append(f"{label} {value:.3g}{unit} > {limits[name]:g}{unit}")
    if report.get("contact_lost"):
        at = report.get("contact_lost_at")
        failed.append("contact lost" + (f" from t = {at:.4f} s" if at is not None else ""))
    if report.get("contact_missed_at") is not None:
        failed.append(f"no touch-down on the contact planned from t = {report['contact_missed_at']:.4f} s")
    return failed


#: Times a run that fails its tolerances is re-run with twice the steps in every interval (``refine`` doubled,
#: either engine) to tell the simulator's integration error from the plan's (step_check).
MAX_REFINEMENTS = 3
#: The report's failures that are events, not figures: a run shows them or not.
EVENTS: dict[str, str] = {"contact_lost": "contact lost", "contact_missed_at": "no touch-down", DIVERGED: "diverged"}
#: What step_check concludes: the run passes as asked; it failed by its own integration error and passes with
#: more steps; it fails with the steps converged (the plan's); it still changes with the steps (undecided).
VERDICTS = ("passed", "integration_error", "plan_fails", "not_converged")


@dataclass(frozen=True)
class Criteria:
    """What judges a run: the bounds, the figure each bounds, the events, and the phrases of what breaks them.

    Attributes:
        limits: Each bound's value, by name.
        bounded: By the same names, the report's figure each bounds, its name in a phrase, its unit.
        events: The report's keys a run shows or not (a flag; a time where the key ends in ``_at``).
        breaks: ``breaks(report, limits)``: what the run breaks, one phrase each (empty if nothing).
    """

    limits: Mapping[str, float]
    bounded: Mapping[str, tuple[str, str, str]]
    events: tuple[str, ...]
    breaks: Callable[[Mapping[str, Any], Mapping[str, float]], list[str]]


def verify_criteria(tolerances: Mapping[str, float] | None = None) -> Criteria:
    """verify's: :data:`VERIFY_TOLERANCES` (those given replacing theirs), :data:`BOUNDED`, :data:`EVENTS`."""
    return Criteria({**VERIFY_TOLERANCES, **(tolerances or {})}, BOUNDED, tuple(EVENTS), failed_verification)


@dataclass
class StepCheck:
    """The runs step_check made and what they show.

    Attributes:
        verdict: One of :data:`VERDICTS`.
        runs: Each run's setting (``{"refine": 2}``), its bounded figures,
            events and ``failed``, the run as asked first.
        chosen: The run to report: the one that passes for ``integration_error``, else the one asked for (0).
        simulations: The simulations themselves, in the same order (not in :meth:`as_dict`).
    """

    verdict: str
    runs: list[dict[str, Any]]
    chosen: int = 0
    simulations: list[Any] = field(default_factory=list, repr=False)

    def as_dict(self) -> dict[str, Any]:
        """The JSON-able account (``verify --json``'s ``"step_check"``)."""
        return {"verdict": self.verdict, "runs": self.runs, "chosen": self.runs[self.chosen]["setting"]}


def refined(setting: dict[str, int], report: Mapping[str, Any] | None = None) -> dict[str, int]:
    """Twice the steps of a run in every one of its intervals, either engine: its ``refine`` doubled (doubling
    ``substeps`` would leave the intervals where a stiff controller set the count as they were)."""
    return {"refine": 2 * setting["refine"]}


def _events(criteria: Criteria) -> tuple[str, ...]:
    """The criteria's events and a divergence, which fails any criteria (a run with no figures to bound)."""
    return tuple(dict.fromkeys((*criteria.events, DIVERGED)))


def _breaks(criteria: Criteria, report: Mapping[str, Any], limits: Mapping[str, float]) -> list[str]:
    """What a run breaks of the criteria; a diverged run breaks them whatever their own phrases say."""
    return criteria.breaks(report, limits) or diverged_phrase(report)


def _figures(report: Mapping[str, Any], failed: list[str], setting: dict[str, float],
             criteria: Criteria) -> dict[str, Any]:
    """The figures the criteria bound and the events, of one run."""
    figures: dict[str, Any] = {"setting": setting}
    figures.update({key: report.get(key) for key, _, _ in criteria.bounded.values()})
    figures.update({key: report.get(key) for key in _events(criteria)})
    return {**figures, "failed": failed}


def shows(run: Mapping[str, Any], event: str) -> bool:
    """Whether a run shows the event (a flag true: contact lost; a time, not None: a touch-down missed)."""
    return run.get(event) is not None if event.endswith("_at") else bool(run.get(event))


def compare_steps(coarse: Mapping[str, Any], fine: Mapping[str, Any], tolerances: Mapping[str, float],
                  criteria: Criteria | None = None) -> str | None:
    r"""``"passed"`` or ``"failed"`` where the finer of two runs (twice the steps) settles verify's question, else None.

    For each bounded figure v the change :math:`c = |v_{fine} - v_{coarse}|` bounds the fine run's own
    integration error wherever that error at least halves when the steps double (RK4's falls 16-fold: a
    first-order bound, loose but safe): the converged v lies in :math:`[v_{fine} - c, v_{fine} + c]`.
    Passed: every :math:`v_{fine} + c` within its tolerance and neither run shows an event. Failed:
    some :math:`v_{fine} - c` beyond its tolerance, or an event both runs show, but a divergence: it is an
    event (a diverged run has no figures, so never passes), but never the plan's, in one run or both
    (unsettled: the next, finer pair decides; diverged to the end, not converged). ``criteria``: verify's by
    default (:func:`verify_criteria`), ``tolerances`` replacing their limits.
    """
    criteria = criteria or verify_criteria()
    limits = {**criteria.limits, **tolerances}
    upper, lower = {}, {}
    for name, (key, _, _) in criteria.bounded.items():
        a, b = coarse.get(key), fine.get(key)
        if a is None or b is None:
            continue
        change = abs(b - a)
        upper[name], lower[name] = b + change, b - change
    events = [event for event in _events(criteria) if shows(fine, event) or shows(coarse, event)]
    # a divergence in both runs settles nothing: in free flight a rigid arm under bounded torques has no
    # blow-up in finite time, in contact one says as much about the contact model and the steps as about the
    # plan, and a step far beyond RK4's stability bound stays beyond it when halved (the Kinova as planned at
    # 40 gridpoints diverged at 4 and 8 substeps, passed at 128)
    if any(lower[name] > limits[name] for name in lower) or any(
            shows(fine, event) and shows(coarse, event) for event in events if event != DIVERGED):
        return "failed"
    if not events and all(upper[name] <= limits[name] for name in upper):
        return "passed"
    return None


def step_check(
    first: tuple[Any, Mapping[str, Any], dict[str, float]],
    run: Callable[[dict[str, float]], tuple[Any, Mapping[str, Any]]],
    refine: Callable[[dict[str, float], Mapping[str, Any]], dict[str, float] | None],
    tolerances: Mapping[str, float] | None = None,
    criteria: Criteria | None = None,
) -> StepCheck:
    """Whether a run's failure is its own integration error or the plan's, re-running it with more steps.

    ``first``: the run as asked, (simulation, report, setting); ``run(setting)``: the same run at another
    setting; ``refine(setting, report)``: the setting that takes at least twice the steps in *every*
    interval of that run (not only where ``substeps`` rules: a stiff controller's intervals take more), or
    None where the engine takes no more. A run that passes is not re-run. A failing one is re-run, at most
    :data:`MAX_REFINEMENTS` times, until :func:`compare_steps` settles it: passed (the failure was the
    integrator's; the passing run chosen), failed (the plan's), or, refinements used up, not converged.
    ``criteria``: what judges the runs, verify's tolerances by default (:func:`verify_criteria`);
    ``tolerances`` replace their limits. A run that diverged is given as its :func:`diverged_report`
    (``run`` wrapped in :func:`diverging`): it fails, and is judged with the others (:func:`compare_steps`).
    """
    criteria = criteria or verify_criteria()
    limits = {**criteria.limits, **(tolerances or {})}
    simulation, report, setting = first
    failed = _breaks(criteria, report, limits)
    runs = [_figures(report, failed, setting, criteria)]
    check = StepCheck("passed", runs, 0, [simulation])
    if not failed:
        return check
    for k in range(1, MAX_REFINEMENTS + 1):
        setting = refine(setting, report)
        if setting is None:
            break
        simulation, report = run(setting)
        runs.append(_figures(report, _breaks(criteria, report, limits), setting, criteria))
        check.simulations.append(simulation)
        settled = compare_steps(runs[-2], runs[-1], limits, criteria)
        if settled == "passed":
            check.verdict, check.chosen = "integration_error", k
            return check
        if settled == "failed":
            check.verdict = "plan_fails"
            return check
    check.verdict = "not_converged"
    return check
