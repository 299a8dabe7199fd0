"""``check``'s and ``verify --robustness``'s paths in the CLI, the arm's own controller, and the console script.

Written for the mutants of ``cli._check``, ``cli._robustness``, ``cli._preset_impedance`` and ``cli.console``
(docs/development.md, "Score"). The check of a file and the robustness grid are stubbed (their results are
tests/test_command_check.py's and tests/test_verify_feedback.py's): what is checked here is what the CLI
hands them (the options, as docs/usage.md and docs/verification.md state them) and what it prints of what
they return; the preset's gains are presets.toml's (libfranka's example, its [franka_panda.sources]).
"""

from __future__ import annotations

import gc
import json
import sys
from types import SimpleNamespace

import pytest

from toppra_contact import cli
from toppra_contact.analysis.command_check import LimitSample, TrajectoryCheck
from toppra_contact.analysis.controller import JointPD

from .conftest import SIGMA

CASE2 = str(SIGMA / "case2.toml")
PASSED = TrajectoryCheck(source="plan.csv", rate=1000.0, rows=11, joints=("x", "y"), gravity_compensated=False)
BROKEN = LimitSample(t=0.25, joint="y", quantity="torque", value=1.5, limit=1.0, ratio=1.5, unit="N")


@pytest.fixture
def checked(monkeypatch) -> SimpleNamespace:
    """check_trajectory stubbed: records (trajectory, limits); returns what ``checked.result`` holds."""
    from toppra_contact.analysis import command_check

    calls = SimpleNamespace(asked=[], result=PASSED)
    monkeypatch.setattr(command_check, "check_trajectory", lambda trajectory, limits: calls.asked.append(
        (trajectory, limits)) or calls.result)
    return calls


def test_check_against_a_preset_prints_the_summary(checked, monkeypatch, capsys) -> None:
    """``check FILE --limits NAME``: the file against the preset named; its summary names the preset; status 0."""
    monkeypatch.setattr(cli, "format_check", lambda result, against: f"{result.source} against {against}")
    assert cli.main(["check", "plan.csv", "--limits", "franka_panda"]) == 0
    assert capsys.readouterr() == ("plan.csv against franka_panda\n", "")
    (trajectory, limits), = checked.asked
    assert str(trajectory) == "plan.csv" and limits == "franka_panda"


def test_check_against_a_task_reads_its_limits_and_json_names_them(checked, capsys) -> None:
    """``check FILE --task TASK --json``: the task file's limits (the task read), the result's object with
    ``limits`` the task file (its torque limits are case2.toml's 1 N)."""
    assert cli.main(["check", "plan.csv", "--task", CASE2, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {**PASSED.to_dict(), "limits": CASE2}
    (trajectory, task), = checked.asked
    assert str(trajectory) == "plan.csv" and str(task.source) == CASE2 and list(task.torque_limit) == [1.0, 1.0]


@pytest.mark.parametrize("against", [["--limits", "franka_panda"], ["--task", CASE2]])
def test_a_file_beyond_its_limits_warns_naming_the_first_violation_and_exits_3(checked, capsys, against) -> None:
    checked.result = TrajectoryCheck(source="plan.csv", rate=1000.0, rows=11, joints=("x", "y"),
                                     gravity_compensated=False, first_violation=BROKEN)
    assert cli.main(["check", "plan.csv", *against]) == 3
    out, err = capsys.readouterr()
    assert "NOT within the limits of " + against[1] in out
    assert err == (f"toppra-contact: warning: plan.csv: breaks the limits of {against[1]} first at t = 0.25 s: "
                   "torque of y = 1.5 N, limit 1 N (1.5 of it): the robot would abort this motion\n")
    assert cli.main(["check", "plan.csv", *against, "--json"]) == 3
    assert json.loads(capsys.readouterr().out)["first_violation"]["ratio"] == 1.5


@pytest.fixture(scope="module")
def plan():
    from toppra_contact import load_task, plan_contour

    return plan_contour(load_task(CASE2), 50)


@pytest.fixture
def grid(monkeypatch) -> SimpleNamespace:
    """RobustnessJob.grid and run_grid stubbed: what they are handed; run_grid returns ``grid.runs``; the table
    stubbed too (``grid.printed``: what format_robustness is given; its lines are test_cli_formatting's)."""
    from toppra_contact.batch import robustness

    seen = SimpleNamespace(runs=[{"case": "as planned", "controller": "PD 100/5", "failed": []}], printed=[])
    monkeypatch.setattr(cli, "format_robustness", lambda *given: seen.printed.append(given) or "TABLE")

    def jobs(task, options, controllers, criteria):
        seen.task, seen.options, seen.controllers, seen.criteria = task, options, controllers, criteria
        return ["job 1", "job 2"]

    def run(jobs, workers, plan):
        seen.jobs, seen.workers, seen.plan = jobs, workers, plan
        return seen.runs

    monkeypatch.setattr(robustness.RobustnessJob, "grid", staticmethod(jobs))
    monkeypatch.setattr(robustness, "run_grid", run)
    return seen


def _robustness(plan, *options: str) -> int:
    return cli._robustness(cli._parser().parse_args(["verify", CASE2, "--gridpoints", "50", "--robustness",
                                                     *options]), plan)


def test_robustness_runs_the_grid_fed_forward_and_with_the_pd_under_the_process_criteria(grid, plan, monkeypatch,
                                                                                       capsys) -> None:
    """docs/verification.md: without --controller each case runs fed forward and with a joint PD of 100 / 5;
    the process criteria by default; the planning and simulation options handed on; the plan made once."""
    assert _robustness(plan) == 0
    assert capsys.readouterr() == ("TABLE\n", "")
    assert grid.task == CASE2 and grid.controllers == [JointPD(), JointPD(100.0, 5.0)]
    assert grid.criteria == {"force_error": 0.05, "touchdown_speed": 0.01, "tangential_deviation": 1e-3,
                             "torque_ratio": 1.0 + 1e-6}
    assert grid.options == {"gridpoints": 50, "rest_at_kinks": True, "engine": "rigid", "substeps": 4,
                            "baumgarte": 5.0, "refine": 1}
    assert grid.jobs == ["job 1", "job 2"] and grid.workers is None and grid.plan is plan
    assert grid.printed == [(grid.runs, CASE2, "rigid", grid.criteria, None)]


def test_robustness_hands_the_plans_margin_to_the_table(grid) -> None:
    """The table's torques are of the real limits where the plan kept a margin: the plan's summary's margin."""
    margin = {"torque": 0.8, "acceleration": 0.9, "jerk": 1.0, "torque_rate": 1.0}
    assert _robustness(SimpleNamespace(summary=lambda: {"margin": margin})) == 0
    assert grid.printed[0][4] == margin


@pytest.mark.parametrize("options, pd", [(["--kp", "10"], JointPD(10.0, 0.0)), (["--kd", "2"], JointPD(0.0, 2.0)),
                                         (["--kp", "10", "--kd", "2"], JointPD(10.0, 2.0))])
def test_robustness_takes_the_pd_given(grid, plan, options, pd) -> None:
    assert _robustness(plan, *options) == 0
    assert grid.controllers == [JointPD(), pd]


def test_robustness_runs_the_controller_asked_for_with_the_criteria_and_options_given(grid, plan) -> None:
    """--controller: that controller alone; --max-force-error, --max-touchdown-speed and --max-deviation (the
    sideways deviation here) replace their criteria, the torque ratio stays; --no-rest, --substeps, --baumgarte,
    --refine (every case starts at it, as a single run does), --jobs handed on."""
    from toppra_contact.analysis.impedance import CartesianImpedance

    assert _robustness(plan, "--controller", "impedance", "--max-force-error", "0.2", "--max-touchdown-speed", "0.03",
                       "--max-deviation", "0.004", "--no-rest", "--substeps", "8", "--baumgarte", "0",
                       "--refine", "2", "--jobs", "3") == 0
    controller, = grid.controllers
    assert isinstance(controller, CartesianImpedance)
    assert grid.criteria == {"force_error": 0.2, "touchdown_speed": 0.03, "tangential_deviation": 0.004,
                             "torque_ratio": 1.0 + 1e-6}
    assert grid.options == {"gridpoints": 50, "rest_at_kinks": False, "engine": "rigid", "substeps": 8,
                            "baumgarte": 0.0, "refine": 2}
    assert grid.workers == 3


def test_a_failed_run_of_the_grid_warns_and_exits_3_and_json_lists_the_failures(grid, plan, capsys) -> None:
    grid.runs = [{"case": "as planned", "controller": "plan only", "failed": []},
                 {"case": "payload 0.5 kg", "controller": "PD 100/5", "failed": ["force error 1", "contact lost"]},
                 {"case": "tilt", "controller": "PD 100/5", "failed": ["sideways 0.01"]}]
    assert _robustness(plan, "--json") == 3
    out, err = capsys.readouterr()
    failed = ["payload 0.5 kg, PD 100/5: force error 1; contact lost", "tilt, PD 100/5: sideways 0.01"]
    assert json.loads(out) == {"engine": "rigid", "robustness": grid.runs, "criteria": grid.criteria,
                               "failed": failed, "not_converged": [], "plan": json.loads(json.dumps(plan.summary()))}
    assert err == (f"toppra-contact: warning: {CASE2}: 2 of 3 runs of the robustness grid break the process criteria "
                   f"(first: {failed[0]}); see docs/verification.md\n")


#: The rigid integrator's report of a feed-forward run at 4 substeps (substeps set every interval's count).
INTEGRATOR = {"method": "RK4", "steps_per_interval": 4, "most_steps_per_interval": 4, "refine": 1}


def _checked(case: str, verdict: str, sideways: list[float], chosen: int = 0) -> dict:
    """A row of the grid with its step_check account: one run per sideways deviation, refine 1, 2, 4, ..."""
    runs = [{"setting": {"refine": 2 ** k}, "max_tangential_deviation": value, "process_force_error": 0.0,
             "touchdown_speed": 0.0, "max_torque_ratio": 0.5, "process_contact_lost": False, "contact_missed_at": None,
             "failed": [f"sideways {value:.3g} m > 0.001 m"] if value > 1e-3 else []} for k, value in enumerate(sideways)]
    return {"case": case, "controller": "feed-forward", "failed": runs[chosen]["failed"],
            "integrator": {**INTEGRATOR, "most_steps_per_interval": 4 * 2 ** chosen, "refine": 2 ** chosen},
            "step_check": {"verdict": verdict, "runs": runs, "chosen": runs[chosen]["setting"]}}


def test_a_run_that_failed_by_its_own_steps_passes_with_a_note_naming_them(grid, plan, capsys) -> None:
    """docs/verification.md: a case decided the integrator's counts as passed with its refined figures: exit 0,
    no warning; a note names the steps that pass and the --refine that gives every case them at once."""
    grid.runs = [_checked("as planned", "integration_error", [5.48e-3, 3.45e-4, 2.15e-5], chosen=2),
                 _checked("payload 0.5 kg", "passed", [1e-4])]
    assert _robustness(plan) == 0
    out, err = capsys.readouterr()
    assert err == (f"toppra-contact: note: {CASE2}: 1 of 2 runs of the robustness grid left the process criteria by "
                   "the simulator's own integration error, not the plan's, and pass with more steps (first: as "
                   "planned, feed-forward: sideways 0.00548 m at --substeps 4, 0.000345 m at --substeps 8, 2.15e-05 m "
                   "at --substeps 16); their rows are of the runs that pass (give --refine 4 to run every case with "
                   "those steps at once); see docs/verification.md\n")
    assert "warning" not in err and "do not run" not in err


def test_a_run_that_has_not_converged_is_not_verified_but_not_blamed_on_the_plan(grid, plan, capsys) -> None:
    """A case whose figures still change after three doublings: exit 3, a warning naming the steps to try, not
    "break the process criteria"; --json lists it under "not_converged", not "failed"."""
    grid.runs = [_checked("as planned", "not_converged", [4e-2, 2e-2, 1e-2, 5e-3]),
                 _checked("payload 0.5 kg", "plan_fails", [0.364, 0.364])]
    assert _robustness(plan, "--json") == 3
    out, err = capsys.readouterr()
    assert json.loads(out)["not_converged"] == ["as planned, feed-forward"]
    assert json.loads(out)["failed"] == ["payload 0.5 kg, feed-forward: sideways 0.364 m > 0.001 m"]
    unsettled, broken = err.splitlines()
    assert unsettled.startswith(f"toppra-contact: warning: {CASE2}: 1 of 2 runs of the robustness grid leave the "
                                "process criteria, but their figures still change with the steps (first: as planned")
    assert "has not converged" in unsettled and "verify again with --substeps 64" in unsettled
    assert broken.startswith(f"toppra-contact: warning: {CASE2}: 1 of 2 runs of the robustness grid break the process "
                             "criteria (first: payload 0.5 kg")
    grid.runs = grid.runs[:1]
    assert _robustness(plan) == 3
    assert "break the process criteria" not in capsys.readouterr().err


def test_the_arms_own_controller_is_its_presets_joint_impedance() -> None:
    """presets.toml's franka_panda gains (libfranka's joint impedance example); None without a task, without a
    preset, or for a preset without gains (the UR5's)."""
    assert cli._preset_impedance(SimpleNamespace(preset="franka_panda")) == JointPD(
        (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0), (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0))
    assert cli._preset_impedance(None) is None
    assert cli._preset_impedance(SimpleNamespace(preset=None)) is None
    assert cli._preset_impedance(SimpleNamespace(preset="universal_robots_ur5")) is None


@pytest.fixture
def collector(monkeypatch):
    """gc's disable, freeze and enable recorded (disable and enable done, freeze not: the objects of the test's
    process stay where tests/conftest.py put them); main stubbed to record the collector's state. The
    collector is left on after."""
    calls = []
    for name in ("disable", "freeze", "enable"):
        real = (lambda: None) if name == "freeze" else getattr(gc, name)
        monkeypatch.setattr(gc, name, lambda real=real, name=name: calls.append(name) or real())
    monkeypatch.setattr(cli, "main", lambda: calls.append(("main", gc.isenabled())) or 7)
    yield calls
    gc.enable()


@pytest.mark.parametrize("argv", [["plan", "x.toml"], ["verify", "x.toml"], ["batch", "a"], ["sweep", "a"],
                                  ["run", "x.toml"]])
def test_a_planning_command_imports_its_stages_with_the_collector_off_then_runs_with_it_on(collector, monkeypatch,
                                                                                         argv) -> None:
    """console (docs/performance.md): for plan, verify, batch, sweep and run, the planner's modules imported with
    Python's cyclic collector off, then frozen, the collector on again for the command; main's status returned."""
    monkeypatch.setattr(sys, "argv", ["toppra-contact", *argv])
    assert cli.console() == 7
    assert collector == ["disable", "freeze", "enable", ("main", True)]
    assert "toppra_contact.analysis.checks" in sys.modules and "toppra_contact.planning.planner" in sys.modules


@pytest.mark.parametrize("argv", [[], ["check", "plan.csv"], ["plan", "--help"], ["verify", "x.toml", "-h"],
                                  ["--version"]])
def test_other_commands_and_help_leave_the_collector_alone(collector, monkeypatch, argv) -> None:
    monkeypatch.setattr(sys, "argv", ["toppra-contact", *argv])
    assert cli.console() == 7
    assert collector == [("main", True)]


def test_a_broken_installation_is_left_to_main(collector, monkeypatch) -> None:
    """An ImportError of the planner's modules is main's to report: the collector is on again all the same."""
    import toppra_contact.analysis

    monkeypatch.delattr(toppra_contact.analysis, "checks", raising=False)  # not imported yet in some orders
    monkeypatch.setitem(sys.modules, "toppra_contact.analysis.checks", None)  # its import raises ImportError
    with pytest.raises(ImportError):
        from toppra_contact.analysis import checks  # noqa: F401
    monkeypatch.setattr(sys, "argv", ["toppra-contact", "plan", "x.toml"])
    assert cli.console() == 7
    assert collector == ["disable", "freeze", "enable", ("main", True)]
