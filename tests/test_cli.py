"""The ``toppra-contact`` command line: JSON, the --out arrays, and bad input (also as JSON).

Each command runs in this process (tests/cli_runner.py), but the one about a closed stdout, which is the
process's.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import toppra_contact
from toppra_contact import ToppraContactError
from toppra_contact.planning.export import OUT_INNER

from .cli_runner import run_cli as run  # in this process, answered as by a real one (tests/cli_runner.py)
from .conftest import SIGMA
from .sigma_dynamics import assert_sigma_torques


def test_json_summary_has_the_promised_keys():
    res = run("plan", SIGMA / "case2.toml", "--json", "--gridpoints", 400)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("tf", "t_entry", "t_exit", "gridpoints", "solve_seconds"):
        assert key in out
    assert set(out["durations"]) == {"approach", "contact", "retract"}
    assert set(out["entry"]) >= {"tangent", "rest", "impulse"} and set(out["exit"]) >= {"tangent", "rest"}
    assert out["gridpoints"] == 400 and out["entry"]["tangent"] is True
    assert sum(out["durations"].values()) == pytest.approx(out["tf"], rel=1e-12)


def test_human_summary():
    res = run("plan", SIGMA / "case1.toml", "--gridpoints", 300)
    assert res.returncode == 0 and "tf =" in res.stdout and "at rest" in res.stdout


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_out_arrays_obey_pinocchio_dynamics(tmp_path, case):
    out = tmp_path / "plan.npz"
    assert run("plan", SIGMA / f"{case}.toml", "--out", out, "--gridpoints", 600).returncode == 0
    d = np.load(out)
    n = d["t"].size
    assert n == (OUT_INNER + 2) * 599  # each interval's two ends and its inner points
    assert d["joint_names"].tolist() == ["x", "y"] and dict(d["units"])["q"] == "m"
    for key in ("s", "sd", "sdd", "normal_force"):
        assert d[key].shape == (n,)
    for key in ("q", "qd", "qdd", "tau"):
        assert d[key].shape == (n, 2)
    assert_sigma_torques(d, stride=7)
    # consistency of the time law: integrate sd over t to get s back
    s_int = d["s"][0] + np.concatenate([[0], np.cumsum(0.5 * (d["sd"][1:] + d["sd"][:-1]) * np.diff(d["t"]))])
    np.testing.assert_allclose(s_int, d["s"], atol=1e-4)
    assert np.abs(d["tau"]).max() <= 1 + 1e-6


def test_zero_normal_force_plan_passes_its_checks(tmp_path):
    """normal_force = 0 exits 0: with nothing to be relative to, the force check is absolute, in N."""
    task = _task(tmp_path, replace={"normal_force = 1.0": "normal_force = 0.0"})
    res = run("plan", task, "--gridpoints", 300, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["contact_force_error_measure"] == "N" and out["contact_force_error"] <= 1e-9
    assert out["failed_checks"] == [] and out["contacts"][0]["normal_force"] == {"min": 0.0, "max": 0.0}
    human = run("plan", task, "--gridpoints", 300)
    assert human.returncode == 0 and human.stdout.rstrip().endswith(" N")


def test_zero_force_check_is_in_newtons(case2_plan):
    """Asking 0 N where the torques hold 1 N is an error of 1 N (was 1 N / 1e-6 N = 1e6)."""
    from toppra_contact.analysis.checks import check_plan, held_normal_force

    samples = case2_plan.sample()
    asked = dict(samples, normal_force=np.zeros_like(samples["normal_force"]))
    checks = check_plan(case2_plan, asked)
    held = held_normal_force(case2_plan, samples)
    assert checks["contact_force_error_measure"] == "N"
    assert checks["contact_force_error"] == pytest.approx(np.abs(held).max(), rel=1e-12)
    assert checks["contact_force_error"] == pytest.approx(1.0, rel=1e-6)
    assert check_plan(case2_plan, samples)["contact_force_error_measure"] == "relative"


def _task(tmp_path, replace=None, drop=None):
    text = (SIGMA / "case1.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    for old, new in (replace or {}).items():
        assert old in text
        text = text.replace(old, new)
    if drop:
        text = "\n".join(line for line in text.splitlines() if not line.startswith(drop))
    path = tmp_path / "task.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(replace={"entry = [0.1303, 1.0173, 0.0]": "entry = [0.1303, 1.05, 0.0]"}), "entry point"),
        (dict(replace={"normal_force = 1.0": "normal_force = 2.0"}), "at most 1.2"),
        (dict(drop="radius"), "missing key 'radius'"),
        (dict(drop="start"), "missing key 'start'"),
        (dict(replace={"normal_force = 1.0": "normal_force = 1.0\n[solver]\ngridpoints = 3"}), "gridpoints"),
        (dict(replace={'kind = "cylinder"': 'kind = "torus"'}), "torus"),
        (dict(replace={"radius = 0.5": "radius = 0.5\ncolour = 3"}), "colour"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, change, message):
    res = run("plan", _task(tmp_path, **change))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in res.stderr


def test_missing_file_and_bad_toml(tmp_path):
    res = run("plan", tmp_path / "nope.toml")
    assert res.returncode == 2 and "cannot read" in res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nurdf = 1")
    res = run("plan", bad)
    assert res.returncode == 2 and "not valid TOML" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_plan_that_fails_its_dense_checks_exits_3_with_a_warning(tmp_path):
    """Torque limits of 1e10 with 1 N of force: the force is 1e-10 of the torques, below what their
    rounding resolves, so the dense check cannot recover it (error ~1e-3 > 1e-6). The plan is
    printed, one warning line on stderr names the check, and the status is 3; the shipped tasks pass
    (their errors: force 1e-12, distance 1e-12 m, torque ratio <= 1)."""
    task = _task(tmp_path, {"torque = [1.0, 1.0]": "torque = [1e10, 1e10]"})
    res = run("plan", task, "--gridpoints", 400)
    assert res.returncode == 3, res.stderr
    assert "tf = 3.24e-05 s" in res.stdout  # the plan, in digits that show: the force barely slows it
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "fails its dense checks" in lines[0] and "contact_force_error" in lines[0]
    as_json = run("plan", task, "--gridpoints", 400, "--json")
    assert as_json.returncode == 3 and as_json.stderr == res.stderr
    out = json.loads(as_json.stdout)  # the plan still, with the failed checks named
    assert out["tf"] == pytest.approx(3.24e-05, rel=1e-3) and out["contact_force_error"] > 1e-6
    assert len(out["failed_checks"]) == 1 and out["failed_checks"][0].startswith("contact_force_error = ")
    assert out["failed_checks"][0] in lines[0]
    for shipped in ("case1", "case2"):
        ok = run("plan", SIGMA / f"{shipped}.toml", "--json", "--gridpoints", 400)
        assert ok.returncode == 0 and ok.stderr == "", ok.stderr
        assert json.loads(ok.stdout)["failed_checks"] == []


def assert_json_error(res, *fragments, kind=None):
    """Status 2, one JSON object on stdout, and the same message as the one line on stderr."""
    assert res.returncode == 2 and "Traceback" not in res.stderr
    out = json.loads(res.stdout)
    assert set(out) == {"error", "type", "status"} and out["status"] == 2
    assert res.stderr == f"toppra-contact: error: {out['error']}\n"
    for fragment in fragments:
        assert fragment in out["error"], (fragment, out["error"])
    if kind is None:  # a ToppraContactError, named as the package exports it
        assert issubclass(getattr(toppra_contact, out["type"]), ToppraContactError), out["type"]
    else:
        assert out["type"] == kind
    return out


@pytest.mark.parametrize("command", ["plan", "verify"])
def test_json_bad_task_gives_an_error_object(tmp_path, command):
    task = _task(tmp_path, {"normal_force = 1.0": "normal_force = 2.0"})
    out = assert_json_error(run(command, task, "--json"), str(task), "at most 1.2")
    assert out["type"] == "DynamicsError"


def test_json_missing_task_file_gives_an_error_object(tmp_path):
    missing = tmp_path / "nope.toml"
    out = assert_json_error(run("plan", missing, "--json"), str(missing), "cannot read")
    assert out["type"] == "TaskError"


@pytest.mark.parametrize(
    "value, fragment, kind",
    [("abc", "must be a whole number of gridpoints, 10 to 50000, got abc", "UsageError"),
     ("3", "gridpoints = 3 is out of range", "TaskError")],
)
def test_json_bad_gridpoints_gives_an_error_object(value, fragment, kind):
    """Rejected by argparse (not an integer) or by the task's rules (out of range): the same answer."""
    res = run("plan", SIGMA / "case1.toml", "--gridpoints", value, "--json")
    assert_json_error(res, "gridpoints", fragment, kind=kind)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["verify", SIGMA / "case1.toml", "--substeps", "0", "--json"], "--substeps: must be a positive integer"),
        (["plan", "--json"], "required: task"),
        (["plan", SIGMA / "case1.toml", "--js", "--colour"], "unrecognized arguments: --colour"),
    ],
    ids=["bad value", "missing task", "abbreviated --json"],
)
def test_json_bad_command_line_gives_an_error_object(args, fragment):
    assert_json_error(run(*args), fragment, "--help", kind="UsageError")


def test_json_unwritable_output_gives_an_error_object(tmp_path):
    out = tmp_path / "no such directory" / "plan.npz"
    res = run("plan", SIGMA / "case1.toml", "--gridpoints", 300, "--out", out, "--json")
    error = assert_json_error(res, "cannot write", str(out), kind="OutputError")  # before planning
    assert "--out" in error["error"]


def test_bad_input_without_json_leaves_stdout_empty(tmp_path):
    for args in (["plan", tmp_path / "nope.toml"], ["plan", SIGMA / "case1.toml", "--gridpoints", "abc"]):
        res = run(*args)
        assert res.returncode == 2 and res.stdout == "" and len(res.stderr.strip().splitlines()) == 1


def test_stdout_closed_early_is_not_reported_as_an_output_file_error():
    """`toppra-contact plan ... | head` with the reader gone: no "cannot write None" error, status 141."""
    read, write = os.pipe()
    os.close(read)  # the reader has gone before anything is written
    try:
        result = subprocess.run(
            [sys.executable, "-m", "toppra_contact.cli", "plan", str(SIGMA / "case2.toml"), "--gridpoints", "50"],
            stdout=write, stderr=subprocess.PIPE, text=True, timeout=120,
        )
    finally:
        os.close(write)
    assert result.returncode == 141, result.stderr
    assert "error" not in result.stderr, result.stderr
