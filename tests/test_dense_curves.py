"""CAM input at any size (issue 26): a 200 000-row curve plans as its 2 000-row version does.

The arc: the circle 0.6 rad from the top of the Panda's ball (centre [0.55, 0, 0.10], radius
0.15 m), 2.8 rad of it, 0.237 m, in 2 000 and in 200 000 rows of x, y, z, nx, ny, nz rounded
to 1e-9 m as CAM exports write them (200 000 rows: 1.19 µm apart, above the 1 µm that counts as
a repeated point). Its closed form is the reference: every point of the planned contact path
lies on that circle to the fit's tolerance. The time and memory against the 2 000-row arc are
measured by ``python scripts/bench.py --cam-rows`` (a benchmark, not a test: docs/performance.md).
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from toppra_contact.geometry.resample import RESAMPLE_ABOVE, RESAMPLE_TOLERANCE
from toppra_contact.task import read_curve

from .cli_runner import run_cli
from .conftest import ROOT, panda_ring_text

CENTRE, RADIUS, POLAR, HALF_SPAN = np.array([0.55, 0.0, 0.10]), 0.15, 0.6, 1.4


def write_arc(folder: Path, rows: int) -> Path:
    """The task and its curve of ``rows`` points on the arc, written as scripts/bench.py writes them."""
    psi = np.linspace(-HALF_SPAN, HALF_SPAN, rows)
    normals = np.column_stack([np.sin(POLAR) * np.cos(psi), np.sin(POLAR) * np.sin(psi), np.full(rows, np.cos(POLAR))])
    with open(folder / f"arc{rows}.csv", "w") as stream:
        stream.write("x,y,z,nx,ny,nz\n")
        np.savetxt(stream, np.column_stack([CENTRE + RADIUS * normals, normals]), fmt="%.9f", delimiter=",")
    task = panda_ring_text(f"arc{rows}.csv")
    (folder / f"arc{rows}.toml").write_text(task)
    return folder / f"arc{rows}.toml"


#: The command line as a process that reports its own peak resident set (VmHWM, kB) on stderr at the end:
#: the process's own memory, where ru_maxrss would count the parent's pages at the fork.
PEAK = (
    "import sys\nfrom toppra_contact.cli import main\ncode = main(sys.argv[1:])\n"
    "print(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')), file=sys.stderr)\nsys.exit(code)"
)


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """plan --json and --out of the arc at 2 000 and at 200 000 rows, and the 200 000-row process's peak memory."""
    folder = tmp_path_factory.mktemp("arc")
    out, peak = {}, 0.0
    for rows in (2000, 200_000):
        task = write_arc(folder, rows)
        res = subprocess.run([sys.executable, "-c", PEAK, "plan", str(task), "--json", "--out",
                              str(folder / f"arc{rows}.npz")], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        out[rows] = (json.loads(res.stdout), np.load(folder / f"arc{rows}.npz"))
        peak = float(res.stderr.split()[-2]) * 1024.0  # "VmHWM:  237000 kB"
    return out, peak


def test_the_200000_row_arc_plans_to_the_same_tf_under_1_gb(plans):
    (small, _), (large, _) = plans[0][2000], plans[0][200_000]
    assert large["tf"] == pytest.approx(small["tf"], rel=1e-6, abs=0.0)
    assert large["failed_checks"] == [] == small["failed_checks"]
    assert plans[1] < 1e9, f"peak resident memory {plans[1] / 1e6:.0f} MB"


def test_the_summary_says_how_the_curve_was_resampled(plans):
    for rows in (2000, 200_000):
        (contact,) = plans[0][rows][0]["contacts"]
        curve = contact["curve"]
        assert curve["points"] == rows and curve["tolerance"] == RESAMPLE_TOLERANCE
        assert 0.0 < curve["max_deviation"] <= RESAMPLE_TOLERANCE
        assert curve["intervals"] >= 48  # knots at most 5 mm apart on the 0.237 m arc


def test_the_planned_contact_path_lies_on_the_arc(plans):
    """Against the closed form, not the fit: in contact, |p - c| = r and (p - c).z = r cos(0.6), to the tolerance."""
    from toppra_contact import load_task
    from toppra_contact.robot.model import Robot

    task = load_task(ROOT / "robots" / "panda" / "polish_ring.toml")
    robot = task.load_robot()
    for rows in (2000, 200_000):
        samples = plans[0][rows][1]
        q = samples["q"][samples["in_contact"].astype(bool)]
        p = np.array([robot.frame_position(x) for x in q[:: max(1, len(q) // 400)]]) - CENTRE
        assert np.max(np.abs(np.linalg.norm(p, axis=1) - RADIUS)) < 1e-9  # on the ball (the fit is put onto it)
        assert np.max(np.abs(p[:, 2] - RADIUS * np.cos(POLAR))) < 2 * RESAMPLE_TOLERANCE  # on the circle


def test_short_curves_are_interpolated_as_before(tmp_path):
    """A stroke of up to RESAMPLE_ABOVE points passes through every point (the shipped curves: 41 and 58)."""
    from toppra_contact import load_task
    from toppra_contact.geometry.fitted import fit_contact

    task = load_task(write_arc(tmp_path, RESAMPLE_ABOVE))
    contact = task.contacts[0]
    (piece, _), = fit_contact(contact.surface, contact.points, contact.normals, 0.0)
    assert piece.resampling is None
    assert np.max(np.abs(piece(piece.knots) - contact.points)) < 1e-12


def test_noise_beyond_the_tolerance_is_an_error_naming_it(tmp_path):
    """Points scattered by 1e-5 m about the arc: no smooth fit holds them within 1e-6 m, and the error says so."""
    task = write_arc(tmp_path, 2000)
    curve = tmp_path / "arc2000.csv"
    data = np.loadtxt(curve, delimiter=",", skiprows=1)
    rng = np.random.default_rng(26)
    data[:, :3] += 1e-5 * rng.standard_normal((len(data), 3)) * np.array([1.0, 1.0, 0.0])
    data[:, :3] = CENTRE + RADIUS * (data[:, :3] - CENTRE) / np.linalg.norm(data[:, :3] - CENTRE, axis=1)[:, None]
    with open(curve, "w") as stream:
        stream.write("x,y,z,nx,ny,nz\n")
        np.savetxt(stream, data, fmt="%.9f", delimiter=",")
    res = run_cli("plan", task)
    (line,) = res.stderr.strip().splitlines()
    assert res.returncode == 2 and "the contact curve's points " in line and "they scatter by up to" in line, line
    assert "more than the 1e-06 m a dense stroke is fitted to" in line, line


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_reading_a_long_curve_shows_progress_on_a_terminal_only(tmp_path, monkeypatch):
    """The bar appears once reading takes READ_PROGRESS_DELAY s: with the delay set to 0 (the test's
    choice, not a clock), a terminal's stderr gets it, a pipe does not; the rows are the same."""
    from toppra_contact import task as task_module

    write_arc(tmp_path, 5000)
    monkeypatch.setattr(task_module, "CURVE_CHUNK", 1000)
    monkeypatch.setattr(task_module, "READ_PROGRESS_DELAY", 0.0)
    shown = Terminal()
    monkeypatch.setattr(sys, "stderr", shown)
    points, normals, rows = read_curve(tmp_path / "arc5000.csv")
    assert "reading arc5000.csv:" in shown.getvalue() and "/5000 [" in shown.getvalue()
    piped = io.StringIO()
    monkeypatch.setattr(sys, "stderr", piped)
    again = read_curve(tmp_path / "arc5000.csv")
    assert piped.getvalue() == ""
    assert np.array_equal(again[0], points) and points.shape == (5000, 3) and rows[4999] == "arc5000.csv line 5001"


def test_blank_lines_keep_their_line_numbers_in_messages(tmp_path):
    lines = ["x,y,z", "0.1,0.2,0.3", "", "0.1,0.2,0.4", "   ", "0.1,0.2,nan"]
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    from toppra_contact.exceptions import TaskError

    with pytest.raises(TaskError, match=r"c.csv line 6: '0.1,0.2,nan' has a value that is not a finite number"):
        read_curve(tmp_path / "c.csv")
