"""A long plan's progress bar (cli._ProgressBar): on a terminal only, never with --json.

The bar shows once a plan has taken PROGRESS_DELAY seconds (2 s); here the delay is set to 0 and
stderr made to say it is a terminal, so that a plan of a fraction of a second shows it.
"""

from __future__ import annotations

import io
import sys

import pytest

from toppra_contact import cli

from .conftest import SIGMA


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def terminal(monkeypatch):
    """A terminal for stderr; the test sets it (pytest's capture replaces sys.stderr between set-up and call)."""
    monkeypatch.setattr(cli, "PROGRESS_DELAY", 0.0)
    monkeypatch.setattr(cli._ProgressBar, "REFRESH", 0.0)  # every update drawn
    err = Terminal()
    return lambda: monkeypatch.setattr(sys, "stderr", err) or err


def test_a_plan_on_a_terminal_shows_its_progress_to_the_end(terminal, capsys):
    terminal = terminal()
    assert cli.main(["plan", str(SIGMA / "case2.toml"), "--gridpoints", "200"]) == 0
    frames = terminal.getvalue().replace("\r", "\n")
    assert "planning:" in frames and "dense samples:" in frames and "checks:" in frames
    assert "100%" in frames
    assert "tf =" in capsys.readouterr().out  # the summary, on stdout as without the bar


def test_no_bar_with_json(terminal, capsys):
    terminal = terminal()
    assert cli.main(["plan", str(SIGMA / "case2.toml"), "--gridpoints", "200", "--json"]) == 0
    assert terminal.getvalue() == ""


def test_no_bar_when_stderr_is_not_a_terminal(monkeypatch, capsys):
    monkeypatch.setattr(cli, "PROGRESS_DELAY", 0.0)
    assert cli.main(["plan", str(SIGMA / "case2.toml"), "--gridpoints", "200"]) == 0
    assert capsys.readouterr().err == ""


def test_the_planner_reports_every_gridpoint_of_every_grid():
    """plan_contour's progress: increasing, ending at its total (the coarse and the final grid for the default)."""
    from toppra_contact import load_task, plan_contour
    from toppra_contact.planning.planner import COARSE_GRIDPOINTS, DEFAULT_GRIDPOINTS

    reports = []
    plan_contour(load_task(SIGMA / "case1.toml"), progress=lambda done, total: reports.append((done, total)))
    done = [d for d, _ in reports]
    assert done == sorted(done) and {t for _, t in reports} == {float(COARSE_GRIDPOINTS + DEFAULT_GRIDPOINTS)}
    assert done[-1] == COARSE_GRIDPOINTS + DEFAULT_GRIDPOINTS
