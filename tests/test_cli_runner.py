"""tests/cli_runner.py, the command line in this process, answers as a real process does and leaves nothing behind.

Most tests of the command line run it in-process (tests/cli_runner.py); these compare it with real
``python -m toppra_contact.cli`` processes on the kinds of answer they rely on: a plan's summary
(text and JSON), argparse's rejection and help, a task error as JSON, what C++ code writes on file
descriptor 2 (urdfdom, kept to one line by the CLI), and files written relative to ``cwd``.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import warnings

import pytest

from .cli_runner import masked, run_cli, run_script, same_as_a_process
from .conftest import ROOT, SIGMA


@pytest.mark.parametrize(
    "args",
    [
        ["plan", SIGMA / "case2.toml", "--gridpoints", "50"],
        ["plan", SIGMA / "case2.toml", "--gridpoints", "50", "--json"],
        ["plan", SIGMA / "case1.toml", "--gridpoints", "abc", "--json"],
        ["--help"],
    ],
    ids=["summary", "json", "usage error", "help"],
)
def test_the_same_answer_as_a_process(args):
    same_as_a_process(args)


@pytest.mark.parametrize("args", [["--gridpoints", "50"], ["--gridpoints", "0"]], ids=["plan", "bad value"])
def test_a_script_gives_the_same_answer_as_a_process(args):
    """run_script against ``python scripts/plan_task.py``: the same status, stdout and stderr (timings masked)."""
    script = ROOT / "scripts" / "plan_task.py"
    real = subprocess.run([sys.executable, str(script), str(SIGMA / "case2.toml"), *args], capture_output=True, text=True)
    here = run_script(script, SIGMA / "case2.toml", *args)
    assert (here.returncode, masked(here.stdout), masked(here.stderr)) == (
        real.returncode, masked(real.stdout), masked(real.stderr))
    assert real.stdout if args[1] == "50" else real.returncode == 2


def test_what_cpp_writes_on_stderr_and_files_written_in_cwd(tmp_path):
    (tmp_path / "bad.urdf").write_text("this is not XML <<<")
    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', 'urdf = "bad.urdf"')
    assert "bad.urdf" in text
    (tmp_path / "bad.toml").write_text(text)
    same_as_a_process(["plan", "bad.toml"], cwd=tmp_path)
    same_as_a_process(["plan", SIGMA / "case2.toml", "--gridpoints", "50", "--export", "c2.csv"], cwd=tmp_path)
    assert (tmp_path / "c2.csv").stat().st_size > 0


def test_the_timings_are_all_that_is_masked():
    assert masked('{"tf": 4.09, "solve_seconds": 0.0053, "timings": {"path": 0.1, "plan": 0.2}, "gridpoints": 50}') == (
        '{"tf": 4.09, "solve_seconds": <t>, "timings": <t>, "gridpoints": 50}')
    assert masked("  50 gridpoints, TOPP-RA in 0.063 s, tf = 4.0947 s") == "  50 gridpoints, TOPP-RA in <t> s, tf = 4.0947 s"


def test_nothing_is_left_behind(tmp_path):
    """The working directory, environment, SIGINT handler, logging and warning filters, sys.stdout/stderr."""
    before = (os.getcwd(), dict(os.environ), signal.getsignal(signal.SIGINT), logging.getLogger("toppra").level,
              list(logging.getLogger().handlers), list(warnings.filters), os.sys.stdout, os.sys.stderr)
    res = run_cli("batch", SIGMA / "case2.toml", "--jobs", "0", "--gridpoints", "50", "--out-dir", "out", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "summary.csv").exists()
    after = (os.getcwd(), dict(os.environ), signal.getsignal(signal.SIGINT), logging.getLogger("toppra").level,
             list(logging.getLogger().handlers), list(warnings.filters), os.sys.stdout, os.sys.stderr)
    assert after == before
