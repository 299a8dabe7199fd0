"""``plan``'s own path in the CLI: its options read and checked before any work, what it writes and prints.

Written for the mutants of ``cli._plan``, ``_read_checked``, ``_plan_task``, ``_figures``, ``_animation`` and
``_ProgressBar`` (docs/development.md, "Score"). The plans are SIGMA's Case 2 on 50 even gridpoints (a tenth
of a second each); the expected values are the options given, the rules of docs/usage.md, and the files
written, read back; the figures, the page and (where a failure is the point) the checks are stubbed.
"""

from __future__ import annotations

import csv
import json
import logging
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact import cli

from .conftest import SIGMA

CASE2 = str(SIGMA / "case2.toml")
FAST = [CASE2, "--gridpoints", "50"]


def _status(argv: list[str]) -> int:
    """``main``'s exit status, returned or raised."""
    try:
        return cli.main(argv)
    except SystemExit as exit_:
        return exit_.code


@pytest.fixture
def planned(monkeypatch) -> list:
    """plan_contour spied on: the (task, gridpoints, rest_at_kinks, progress, plan) of each call."""
    from toppra_contact.planning import planner

    calls, real = [], planner.plan_contour

    def spy(task, gridpoints=None, rest_at_kinks=True, progress=None):
        plan = real(task, gridpoints, rest_at_kinks=rest_at_kinks, progress=progress)
        calls.append(SimpleNamespace(task=task, gridpoints=gridpoints, rest_at_kinks=rest_at_kinks,
                                     progress=progress, plan=plan))
        return plan

    monkeypatch.setattr(planner, "plan_contour", spy)
    return calls


def test_plan_prints_the_summary_and_the_dense_checks_of_the_plan_asked_for(planned, monkeypatch, capsys) -> None:
    """The task's plan on the gridpoints given, its summary under the task's name, then its dense checks (4 points
    inside each of the 49 intervals and the grid's 50: 197 samples), with the torque as the plan checks it."""
    printed = []
    monkeypatch.setattr(cli, "format_summary", lambda plan, name: printed.append((plan, name)) or "SUMMARY")
    monkeypatch.setattr(cli, "format_checks", lambda checks, compensated: printed.append((checks, compensated))
                        or "CHECKS")
    assert cli.main(["plan", *FAST]) == 0
    assert capsys.readouterr() == ("SUMMARY\nCHECKS\n", "")
    call, = planned
    assert call.gridpoints == 50 and call.rest_at_kinks is True and call.plan.gridpoints.size == 50
    (plan, name), (checks, compensated) = printed
    assert plan is call.plan and name == CASE2 and compensated is False
    assert checks["dense_samples"] == 197 and checks["max_torque_ratio"] == pytest.approx(1.0, abs=1e-3)  # saturated


def test_plan_json_is_the_summary_the_checks_and_no_failure(capsys) -> None:
    assert cli.main(["plan", *FAST, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["failed_checks"] == [] and out["dense_samples"] == 197 and out["gridpoints"] == 50
    assert out["tf"] > 0 and {"export", "figures", "animation"}.isdisjoint(out)


def test_out_writes_the_samples_and_says_so(tmp_path, capsys) -> None:
    """--out FILE.npz: the two-sided samples of every interval (docs/usage.md), and a line naming the file."""
    out = tmp_path / "plan.npz"
    assert cli.main(["plan", *FAST, "--out", str(out)]) == 0
    assert f"  samples written to {out}\n" in capsys.readouterr().out
    with np.load(out) as rows:
        assert rows["t"][0] == 0.0 and rows["q"].shape[1] == 2


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("rate", [None, 250.0])
def test_export_writes_the_file_at_its_rate_and_checks_it_as_a_controller(tmp_path, capsys, rate) -> None:
    """--export FILE.csv [--rate HZ]: rows at 1000 Hz by default, k / rate apart; the line names the file, its rows and
    rate and the first row's q (the move before the run), then the controller's check of it."""
    path = tmp_path / "plan.csv"
    argv = ["plan", *FAST, "--export", str(path)] + ([] if rate is None else ["--rate", f"{rate:g}"])
    assert cli.main(argv) == 0
    rows, hz = _rows(path), 1000.0 if rate is None else rate
    assert float(rows[1]["t"]) - float(rows[0]["t"]) == pytest.approx(1.0 / hz)
    q_start = ", ".join(f"{float(rows[0][key]):.6g}" for key in ("q_x", "q_y"))
    lines = capsys.readouterr().out.splitlines()
    assert f"  trajectory exported to {path}: {len(rows)} points at {hz:g} Hz; move the robot to q_start = " \
           f"[{q_start}] first" in lines
    checked, = [line for line in lines if line.startswith("  export checked")]
    assert checked.startswith(f"  export checked as its controller would (differences at {hz:g} Hz from rest): "
                              "largest share of each limit: ")
    assert "torque " in checked


def test_export_json_names_the_file_its_rate_rows_and_its_check(tmp_path, capsys) -> None:
    path = tmp_path / "plan.json"
    assert cli.main(["plan", *FAST, "--export", str(path), "--rate", "200", "--json"]) == 0
    export = json.loads(capsys.readouterr().out)["export"]
    assert {key: export[key] for key in ("path", "format", "rate")} == {"path": str(path), "format": "json",
                                                                        "rate": 200.0}
    assert export["rows"] == len(json.loads(path.read_text())["points"])
    assert export["checks"]["passed"] is True and "max_torque_ratio" in export["checks"]


@pytest.mark.parametrize("options, message", [
    (["--rate", "500"], "--rate 500 is given without --export: add --export FILE, or drop --rate"),
    (["--export-failed"], "--export-failed is given without --export: add --export FILE, or drop --export-failed"),
    (["--out", "plan.json"], "--out plan.json: the suffix '.json' names no format it writes; end the file name in "
                             ".npz or .csv"),
    (["--export", "plan.npz"], "--export plan.npz: the suffix '.npz' names no format it writes; end the file name "
                               "in .csv, .json, .yaml or .yml"),
    (["--animate", "plan.htm"], "--animate plan.htm: the suffix '.htm' names no format it writes; end the file "
                                "name in .html"),
    (["--export", "plan.csv", "--rate", "2e5"], "export rate (--rate) 200000.0 Hz is not in (0, 100000] Hz"),
    (["--out", "same.csv", "--export", "same.csv"], "--out and --export both write same.csv"),
])
def test_output_options_are_checked_before_any_plan(options: list[str], message: str, planned, tmp_path,
                                                    monkeypatch, capsys) -> None:
    """docs/usage.md: a bad output option is bad input (status 2, one line naming it), found before the planning."""
    monkeypatch.chdir(tmp_path)
    assert _status(["plan", *FAST, *options]) == 2
    assert message in capsys.readouterr().err
    assert planned == [] and list(tmp_path.iterdir()) == []


def test_an_output_that_is_a_folder_or_a_plot_folder_that_is_a_file_is_refused(planned, tmp_path, capsys) -> None:
    """--animate naming a folder, --plot naming a file, a figure's file name taken by a folder: status 2."""
    page = tmp_path / "page.html"
    page.mkdir()
    assert _status(["plan", *FAST, "--animate", str(page)]) == 2
    assert f"--animate {page}: cannot write {page}: it is a folder" in capsys.readouterr().err
    taken = tmp_path / "taken"
    taken.write_text("")
    assert _status(["plan", *FAST, "--plot", str(taken)]) == 2
    assert f"--plot {taken}: cannot write {taken}: it is a file, not a folder" in capsys.readouterr().err
    figures = tmp_path / "figures"
    (figures / "phase_plane.png").mkdir(parents=True)
    assert _status(["plan", *FAST, "--plot", str(figures)]) == 2
    assert f"--plot {figures} (phase_plane.png) {figures / 'phase_plane.png'}: cannot write" in capsys.readouterr().err
    assert planned == []


def test_an_output_over_a_file_the_task_reads_is_refused(planned, tmp_path, monkeypatch, capsys) -> None:
    """The outputs are checked against the task's own inputs (here one more, added to what the task reads)."""
    from toppra_contact import inputs
    from toppra_contact.files import Input

    real, curve = inputs.task_inputs, tmp_path / "curve.csv"
    monkeypatch.setattr(inputs, "task_inputs", lambda data, source: [*real(data, source),
                                                                     Input(curve, "the curve it reads")])
    assert _status(["plan", *FAST, "--out", str(curve)]) == 2
    assert f"--out {curve} is the curve it reads" in capsys.readouterr().err
    assert planned == [] and not curve.exists()


@pytest.fixture
def failing(monkeypatch):
    """The dense checks made to fail (stubbed: which checks fail is tests/test_checks.py's)."""
    from toppra_contact.analysis import checks

    seen = []
    monkeypatch.setattr(checks, "failed_checks", lambda found: seen.append(found) or ["max |T|/limit 1.5 > 1"])
    return seen


WARNING = ("toppra-contact: warning: {task}: the plan fails its dense checks ({failed}): do not run it; try more "
           "gridpoints, or limits and forces of less extreme scale{note}\n")


def test_a_plan_failing_its_checks_is_printed_with_a_warning_and_status_3(failing, capsys) -> None:
    assert cli.main(["plan", *FAST, "--json"]) == 3
    out, err = capsys.readouterr()
    assert json.loads(out)["failed_checks"] == ["max |T|/limit 1.5 > 1"]
    assert failing[0]["dense_samples"] == 197
    assert err == WARNING.format(task=CASE2, failed="max |T|/limit 1.5 > 1", note="")


def test_a_failing_plan_is_not_exported_unless_export_failed(failing, tmp_path, capsys) -> None:
    """docs/usage.md: --export is then not written, unless --export-failed (and then the warning says so)."""
    path = tmp_path / "plan.csv"
    assert cli.main(["plan", *FAST, "--export", str(path)]) == 3
    out, err = capsys.readouterr()
    assert not path.exists() and "exported" not in out
    assert err == WARNING.format(task=CASE2, failed="max |T|/limit 1.5 > 1",
                                 note=f"; --export {path} was not written (--export-failed writes it anyway)")
    assert cli.main(["plan", *FAST, "--export", str(path), "--export-failed"]) == 3
    out, err = capsys.readouterr()
    assert path.exists() and f"  trajectory exported to {path}" in out
    assert err == WARNING.format(task=CASE2, failed="max |T|/limit 1.5 > 1",
                                 note=f"; --export {path} was written anyway (--export-failed): do not send it to a "
                                      "robot")


def test_an_export_its_controller_would_refuse_fails_the_plan(planned, tmp_path, monkeypatch, capsys) -> None:
    """The export checked as the robot's controller reads it (the file, the task's limits, the plan's robot); a
    violation fails the plan (status 3, named in failed_checks) and removes the file, unless --export-failed."""
    from toppra_contact.analysis import command_check

    asked = []
    violation = SimpleNamespace(describe=lambda: "t = 0.5 s: jerk of x = 3 m/s^3, limit 2 m/s^3 (1.5 of it)")
    result = SimpleNamespace(passed=False, first_violation=violation, peaks={"jerk": SimpleNamespace(ratio=1.5)})
    monkeypatch.setattr(command_check, "check_trajectory", lambda *given: asked.append(given) or result)
    path = tmp_path / "plan.csv"
    assert cli.main(["plan", *FAST, "--export", str(path), "--json"]) == 3
    out, err = capsys.readouterr()
    failed = "the export at 1000 Hz: t = 0.5 s: jerk of x = 3 m/s^3, limit 2 m/s^3 (1.5 of it)"
    assert json.loads(out)["failed_checks"] == [failed] and "export" not in json.loads(out)
    assert not path.exists()
    assert err == WARNING.format(task=CASE2, failed=failed,
                                 note=f"; --export {path} was not written (--export-failed writes it anyway)")
    (given_path, task, robot), = asked
    assert given_path == path and task is planned[0].task and robot is planned[0].plan.joint_path.robot
    assert cli.main(["plan", *FAST, "--export", str(path), "--export-failed", "--json"]) == 3
    export = json.loads(capsys.readouterr().out)["export"]
    assert path.exists() and export["checks"] == {"passed": False, "max_jerk_ratio": 1.5}


def test_plot_and_animate_draw_the_plan_and_are_named_in_text_and_json(planned, tmp_path, monkeypatch,
                                                                        capsys) -> None:
    """--plot DIR: plot_plan of the plan into DIR (no simulation), a line per figure; --animate FILE.html: the page
    titled with the task and tf; JSON names them under "figures" and "animation" (stubbed: their content is
    tests/test_figures.py's and tests/test_animation.py's)."""
    from toppra_contact.analysis import figures
    from toppra_contact.planning import animation

    drawn = []
    monkeypatch.setattr(figures, "plot_plan", lambda plan, directory, simulation: drawn.append(
        (plan, directory, simulation)) or {name: SimpleNamespace(path=Path(directory) / f"{name}.png")
                                           for name in ("path", "normal_force")})
    monkeypatch.setattr(animation, "animate_plan", lambda plan, path, simulation, title: drawn.append(
        (plan, path, simulation, title)) or Path(path))
    folder, page = tmp_path / "figures", tmp_path / "plan.html"
    assert cli.main(["plan", *FAST, "--plot", str(folder), "--animate", str(page)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-3:] == [f"  figure {folder / 'path.png'}", f"  figure {folder / 'normal_force.png'}",
                          f"  animation {page}"]
    plan = planned[0].plan
    assert drawn == [(plan, folder, None), (plan, page, None, f"{CASE2}: tf = {plan.tf:.4f} s")]
    assert cli.main(["plan", *FAST, "--plot", str(folder), "--animate", str(page), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["figures"] == [str(folder / "path.png"), str(folder / "normal_force.png")]
    assert out["animation"] == str(page)


def test_plan_task_hands_on_the_grid_and_no_rest_and_prints_every_warning(planned, monkeypatch, capsys) -> None:
    """_plan_task (verify's, without a bar): the task file read, --gridpoints and --no-rest handed to the planner,
    no progress; each of the planner's warnings one line on stderr, again on a second plan; toppra's own log
    quiet below errors."""
    from toppra_contact.planning import planner

    spied = planner.plan_contour

    def warns(*args, **kwargs):
        warnings.warn("the kinks are not at rest")
        return spied(*args, **kwargs)

    monkeypatch.setattr(planner, "plan_contour", warns)
    logging.getLogger("toppra").setLevel(logging.NOTSET)
    args = cli._parser().parse_args(["verify", *FAST, "--no-rest"])
    for _ in range(2):
        plan = cli._plan_task(args)
        assert capsys.readouterr().err == "toppra-contact: warning: the kinks are not at rest\n"
    assert logging.getLogger("toppra").level == logging.ERROR
    first, second = planned
    assert first.rest_at_kinks is False and first.gridpoints == 50 and first.progress is None
    assert first.task.source == second.task.source and Path(first.task.source) == Path(CASE2)
    assert plan is second.plan
    task = first.task
    cli._plan_task(args, task)
    assert planned[2].task is task


class _Bar:
    """tqdm's bar as _ProgressBar drives it: its position n, its descriptions, closed or not."""

    made: list = []

    def __init__(self, **options) -> None:
        self.options, self.n, self.log, self.closed = options, 0.0, [], False
        _Bar.made.append(self)

    def set_description_str(self, text: str) -> None:
        self.log.append(text)

    def update(self, step: float) -> None:
        self.n += step
        self.log.append(self.n)

    def close(self) -> None:
        self.closed = True


class _Terminal:
    def isatty(self) -> bool:
        return True

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


@pytest.fixture
def bars(monkeypatch) -> list:
    """tqdm replaced by _Bar, stderr a terminal."""
    import tqdm

    _Bar.made = []
    monkeypatch.setattr(tqdm, "tqdm", _Bar)
    return _Bar.made


def test_the_progress_bar_is_tqdms_on_a_terminal_and_moves_forward_to_100(bars, monkeypatch) -> None:
    """_ProgressBar: a tqdm bar of 100 % on stderr, shown after PROGRESS_DELAY, gone when closed; the planner's
    reports fill 60 %, the samples to 80 % ("checks"), the close to 100; it never moves back."""
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    bar = cli._ProgressBar(SimpleNamespace(json=False))
    made, = bars
    assert made.options == {"total": 100, "desc": "planning", "unit": "%", "file": terminal,
                            "delay": cli.PROGRESS_DELAY, "leave": False, "mininterval": cli._ProgressBar.REFRESH,
                            "dynamic_ncols": True,
                            "bar_format": "{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"}
    bar.planning(1.0, 4.0)
    bar.planning(3.0, 4.0)
    bar.planning(2.0, 8.0)
    bar._to(60.0, "dense samples")
    bar.sampled()
    bar.close()
    assert made.log == [15.0, 45.0, 45.0, "dense samples", 60.0, "checks", 80.0, 100.0] and made.closed
    assert cli._ProgressBar.PLANNING_SHARE == 60.0 and cli._ProgressBar.REFRESH == 0.1 and cli.PROGRESS_DELAY == 2.0


def test_no_bar_with_json_or_off_a_terminal(bars, monkeypatch) -> None:
    monkeypatch.setattr(sys, "stderr", _Terminal())
    for bar in (cli._ProgressBar(SimpleNamespace(json=True)), ):
        bar.planning(1.0, 2.0), bar.sampled(), bar._to(70.0, "x"), bar.close()
        assert bar.bar is None
    assert cli._ProgressBar(SimpleNamespace()).bar is bars[0]  # a namespace without json: a bar
    monkeypatch.setattr(sys, "stderr", SimpleNamespace(isatty=lambda: False))
    assert cli._ProgressBar(SimpleNamespace(json=False)).bar is None and len(bars) == 1


def test_plan_drives_the_bar_through_the_plan_the_samples_and_the_checks(bars, planned, monkeypatch, capsys) -> None:
    """In `plan`: the planner's progress is the bar's, then "dense samples" at 60 %, "checks" at 80 %, closed at 100 %;
    closed too when the planning fails."""
    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert cli.main(["plan", *FAST]) == 0
    made, = bars
    assert planned[0].progress.__self__.bar is made
    assert made.log[-5:] == ["dense samples", 60.0, "checks", 80.0, 100.0] and made.closed
    assert all(isinstance(x, float) and x <= 60.0 for x in made.log[:-5])

    from toppra_contact.exceptions import SolverError
    from toppra_contact.planning import planner

    def fails(*args, **kwargs):
        raise SolverError("no feasible plan")

    monkeypatch.setattr(planner, "plan_contour", fails)
    assert cli.main(["plan", *FAST]) == 2
    assert bars[1].closed and bars[1].log == [100.0]


def test_plan_json_shows_no_bar_on_a_terminal(bars, monkeypatch, capsys) -> None:
    """_ProgressBar's rule: no bar with --json, even on a terminal (the output is for a program)."""
    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert cli.main(["plan", *FAST, "--json"]) == 0
    assert bars == []
