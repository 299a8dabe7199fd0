"""Every default of the command line that the docs state, tested without its flag (docs/usage.md, docs/batch.md).

Each test runs a command without the option and checks the documented value from what the
command wrote or printed, not from the constant that implements it (a constant changed in one
place, say the export rate to 500 Hz, must fail here):

- ``plan``: ``--rate`` 1000 Hz (the export's times are k / 1000 s), ``--gridpoints`` the task's
  ``[solver] gridpoints`` or else 2000 placed by a first plan (uneven), rest at kinks (Case 1
  stops at entry and exit), exit status 0 for a plan that passes its checks;
- ``verify``: the rigid engine, RK4 with 4 steps per plan interval, Baumgarte omega = 5 1/s, no
  feedback and no model error, the tolerances 1e-3 m, 0.01, 1e-4 m and 0.01 m/s;
- ``batch`` and ``sweep``: ``--jobs`` one worker per core, ``--out-dir`` the current folder.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from toppra_contact.cli import main

from .conftest import SIGMA


@pytest.fixture(scope="module")
def case1_defaults(tmp_path_factory):
    """``plan case1.toml --export FILE --json``: no --rate, --gridpoints or --no-rest."""
    folder = tmp_path_factory.mktemp("defaults")
    export = folder / "case1.csv"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["plan", str(SIGMA / "case1.toml"), "--export", str(export), "--json"])
    return code, json.loads(out.getvalue()), export


def test_plan_exits_0_for_a_plan_that_passes_its_checks(case1_defaults):
    code, summary, _ = case1_defaults
    assert code == 0 and summary["failed_checks"] == []


def test_the_export_rate_is_1000_hz(case1_defaults):
    """docs/usage.md: "The default rate is 1000 Hz": rows at t = k / 1000 s, the last at ceil(tf * 1000) / 1000
    holding the final state at rest."""
    _, summary, export = case1_defaults
    with open(export, newline="") as stream:
        rows = list(csv.DictReader(stream))
    t = np.array([float(row["t"]) for row in rows])
    tf = summary["tf"]
    k = np.arange(int(np.ceil(tf * 1000.0)) + 1)
    np.testing.assert_array_equal(t, k / 1000.0)
    assert t[-2] < tf < t[-1]  # tf (4.6954 s) is not a multiple of 1 ms
    assert all(float(rows[-1][f"{key}_{j}"]) == 0.0 for key in ("qd", "qdd") for j in ("x", "y"))
    assert summary["export"]["rate"] == 1000.0 and summary["export"]["rows"] == t.size


def test_the_gridpoints_are_2000_placed_by_a_first_plan(case1_defaults, shipped_plan):
    """docs/usage.md, --gridpoints: 2000 gridpoints placed where they pay, not even."""
    _, summary, _ = case1_defaults
    assert summary["gridpoints"] == 2000
    plan = shipped_plan("sigma/case1.toml")  # the library's default: the same plan
    assert plan.gridpoints.size == 2000 and plan.tf == summary["tf"]
    steps = np.diff(plan.gridpoints)
    assert steps.max() > 2.0 * steps.min()  # placed by density, not even


def test_the_plan_rests_at_kinks(case1_defaults):
    """Case 1's lines meet the circle at a kink: without --no-rest the tool stops there (Theorem 3.1)."""
    _, summary, _ = case1_defaults
    assert summary["entry"] == {"tangent": False, "rest": True, "impulse": 0.0}
    assert summary["exit"] == {"tangent": False, "rest": True}


def test_the_tasks_solver_gridpoints_are_the_default(tmp_path, capsys):
    task = tmp_path / "case2.toml"
    task.write_text((SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
                    + "\n[solver]\ngridpoints = 300\n")
    assert main(["plan", str(task), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["gridpoints"] == 300
    s1, s2, sf = (summary["breakpoints"][k] for k in ("s1", "s2", "sf"))
    from toppra_contact import load_task, plan_contour

    plan = plan_contour(load_task(task))
    assert plan.tf == summary["tf"]
    for a, b in ((0.0, s1), (s1, s2), (s2, sf)):  # even on each piece
        steps = np.diff(plan.gridpoints[(plan.gridpoints >= a) & (plan.gridpoints <= b)])
        np.testing.assert_allclose(steps, steps.mean(), rtol=1e-9)


def test_verify_defaults(capsys):
    """docs/usage.md, verify: rigid engine, RK4 with 4 steps per interval, Baumgarte 5 1/s, feed-forward only,
    the tolerances of docs/verification.md."""
    assert main(["verify", str(SIGMA / "case2.toml"), "--gridpoints", "200", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["engine"]["name"] == "rigid"
    assert report["integrator"]["method"] == "RK4" and report["integrator"]["steps_per_interval"] == 4
    assert report["integrator"]["baumgarte_omega"] == 5.0
    perturbation = report["perturbation"]
    assert perturbation["kp"] == perturbation["kd"] == perturbation["payload"] == perturbation["approach_error"] == 0.0
    assert perturbation["mass_scale"] == 1.0
    assert report["tolerances"] == {"path_deviation": 1e-3, "force_error": 0.01, "penetration": 1e-4,
                                    "touchdown_speed": 0.01}


class _RecordingPool(ThreadPoolExecutor):
    """A stand-in for the batch's process pool that records how many workers it was asked for."""

    asked: list[int] = []

    def __init__(self, max_workers=None, mp_context=None, initializer=None, initargs=()):
        type(self).asked.append(max_workers)
        # no initializer: the pool worker's ignores Ctrl-C, which a thread may not (only a main thread sets
        # signal handlers); how the workers start is not what this test checks
        super().__init__(max_workers)


@pytest.mark.parametrize("command", ["batch", "sweep"])
def test_batch_and_sweep_use_a_worker_per_core_and_write_here(command, tmp_path, monkeypatch, capsys):
    """docs/batch.md: --jobs "default: one per core", --out-dir "default ." (threads stand in for the processes)."""
    from toppra_contact.batch import runner

    monkeypatch.setattr(runner, "ProcessPoolExecutor", _RecordingPool)
    _RecordingPool.asked = []
    monkeypatch.chdir(tmp_path)
    task = str(SIGMA / "case2.toml")
    args = [task, str(SIGMA / "case1.toml")] if command == "batch" else [task, "--set", "contact.normal_force=0.5,1"]
    assert main([command, *args, "--gridpoints", "100", "--quiet"]) == 0
    assert _RecordingPool.asked == [len(os.sched_getaffinity(0))]
    with open(tmp_path / "summary.csv", newline="") as stream:
        assert [row["status"] for row in csv.DictReader(stream)] == ["0", "0"]
    names = ["case2.json", "case1.json"] if command == "batch" else ["case2-001.json", "case2-002.json"]
    assert all((tmp_path / name).is_file() for name in names)
    assert capsys.readouterr().out.splitlines()[2] == "summary in summary.csv"


def test_the_apis_export_rate_is_1000_hz(case2_plan, tmp_path):
    """docs/usage.md: ``plan.export(FILE, rate=1000.0)``: without a rate, rows at t = k / 1000 s."""
    written = case2_plan.export(tmp_path / "case2.csv")
    with open(tmp_path / "case2.csv", newline="") as stream:
        t = np.array([float(row["t"]) for row in csv.DictReader(stream)])
    k = np.arange(int(np.floor(case2_plan.tf * 1000.0)) + 1)
    np.testing.assert_array_equal(t[: k.size], k / 1000.0)
    assert written["rate"] == 1000.0 and t.size == k.size + 1
