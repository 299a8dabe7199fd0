"""``verify --robustness`` as a batch: the grid's runs on the batch stage's worker pool, a progress bar on stderr.

Each run (:class:`RobustnessJob`) plans its task in the worker (a plan does not pickle,
:mod:`.worker`; each worker plans each task once and keeps it) and simulates it under its
controller and model error, at ``refine`` (1 unless ``--refine``) and, where it breaks the process
criteria, again with twice the steps (:func:`~toppra_contact.analysis.verdict.step_check`, in the
worker: the rows are the same on any number of them); the row it returns is plain data
(:func:`~toppra_contact.analysis.robustness.robustness_row`). On one worker the runs are taken in
this process, on the plan already made.
"""

from __future__ import annotations

import logging
import sys
import warnings
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ..analysis.controller import Controller
from ..analysis.robustness import ROBUSTNESS_CASES, RobustnessCase, process_criteria, robustness_row
from .runner import default_jobs, worker_pool

if TYPE_CHECKING:
    from ..planning.trajectory import ContourPlan

#: Each worker's plans, by (task file, gridpoints, rest_at_kinks): planned once per worker.
_PLANS: dict[tuple, tuple[Any, "ContourPlan"]] = {}


@dataclass(frozen=True)
class RobustnessJob:
    """One run of the grid: the task file and how to plan and simulate it, the controller, the model error."""

    task: str
    options: dict[str, Any]
    controller: Controller
    case: RobustnessCase
    criteria: dict[str, float] = field(default_factory=dict)

    @property
    def key(self) -> tuple:
        return self.task, self.options.get("gridpoints"), self.options.get("rest_at_kinks", True)

    @classmethod
    def grid(cls, task: str, options: dict[str, Any], controllers: list[Controller],
             criteria: dict[str, float]) -> list[RobustnessJob]:
        """Every case of :data:`ROBUSTNESS_CASES` under every controller, case by case."""
        return [cls(task, dict(options), controller, case, dict(criteria))
                for case in ROBUSTNESS_CASES for controller in controllers]


def _planned(job: RobustnessJob):
    """The job's task and plan, planned in this process once."""
    if job.key not in _PLANS:
        from ..planning.planner import plan_contour
        from ..task import load_task

        logging.getLogger("toppra").setLevel(logging.ERROR)
        task = load_task(job.task)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the client printed them when it planned
            plan = plan_contour(task, job.options.get("gridpoints"), rest_at_kinks=job.options.get("rest_at_kinks", True))
        _PLANS[job.key] = (task, plan)
    return _PLANS[job.key]


def _simulated(job: RobustnessJob, setting: dict[str, int]) -> tuple[Any, dict[str, Any]]:
    """The job's simulation at ``setting`` (``{"refine": K}``: every interval's steps times K) and its report."""
    from ..analysis.perturbation import Perturbation

    task, plan = _planned(job)
    perturbation = Perturbation(**job.case.error)
    if job.options.get("engine") == "mujoco":
        from ..analysis.mujoco_engine import simulate_mujoco

        simulation = simulate_mujoco(task, plan, perturbation, controller=job.controller, refine=setting["refine"])
    else:
        from ..analysis.simulate import simulate_plan

        simulation = simulate_plan(plan, job.options.get("substeps", 4), job.options.get("baumgarte", 5.0),
                                   perturbation, job.controller, refine=setting["refine"])
    return simulation, simulation.report()


def run_robustness_job(job: RobustnessJob) -> dict[str, Any]:
    """Simulate one run of the grid, re-run it with more steps where it fails (step_check under the process
    criteria; a run that diverges is one that fails), and return its row: of the run chosen, the controller's
    JSON and the check's account with it."""
    from ..analysis.verdict import diverging, refined, step_check

    reports: list[dict[str, Any]] = []
    simulated = diverging(_simulated)  # a divergence: a run that failed, its row the grid's like any other

    def run(setting: dict[str, int]) -> tuple[Any, dict[str, Any]]:
        simulation, report = simulated(job, setting)
        reports.append(report)
        return None, report  # the simulation itself is not kept: a row is plain data

    first = {"refine": job.options.get("refine", 1)}
    check = step_check((*run(first), first), run, refined, criteria=process_criteria(job.criteria))
    report = reports[check.chosen]
    row = robustness_row(job.case, job.controller.label(), report, job.criteria, check)
    row["controller_settings"] = report.get("controller")
    return row


def run_grid(jobs: list[RobustnessJob], workers: int | None = None, plan: ContourPlan | None = None,
             progress: bool | None = None) -> list[dict[str, Any]]:
    """Every job's row, in the order given, on ``workers`` processes (default: one per core).

    ``plan``: the plan of the jobs' task, already made (used where the runs are taken in this
    process). ``progress``: a tqdm bar on stderr (None: where stderr is a terminal).
    """
    from tqdm import tqdm

    workers = default_jobs() if workers is None else workers
    workers = max(1, min(workers, len(jobs)))
    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc="robustness", unit="run", file=sys.stderr,
               disable=None if progress is None else not progress)
    try:
        if workers == 1:
            if plan is not None and jobs:
                from ..task import load_task

                _PLANS.setdefault(jobs[0].key, (load_task(jobs[0].task), plan))
            for k, job in enumerate(jobs):
                rows[k] = run_robustness_job(job)
                bar.update()
        else:
            with worker_pool(workers) as pool:
                futures = {pool.submit(run_robustness_job, job): k for k, job in enumerate(jobs)}
                for future in as_completed(futures):
                    rows[futures[future]] = future.result()
                    bar.update()
    finally:
        bar.close()
    return rows  # type: ignore[return-value]  # every index was filled
