"""Ctrl-C, --resume and one run per folder (issue 26), through the command line as a user meets them.

A batch is a subprocess sent SIGINT once its first result exists (the test polls for the file;
nothing waits on a clock to synchronise): it must stop within 10 s with status 130, one line,
no traceback, no worker left, and a summary.csv of the finished tasks; ``--resume`` then plans
only the rest. The 10 s are a ceiling for a loaded machine, not a measurement: the stop itself
is about a second (docs/usage.md). What is not about a signal or about two processes (--resume, the
folder's lock held by this one, the summary's note) runs the command in this process
(tests/cli_runner.py).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from toppra_contact.batch.folder import LOCK, folder_lock

from .cli_runner import run_cli
from .conftest import SIGMA

CLI = [sys.executable, "-m", "toppra_contact.cli"]
#: How long a stopped batch may take to exit, on a loaded machine.
STOP_WITHIN = 10.0
#: Poll step while waiting for a file to appear (s); the wait ends on the file, not on a time.
POLL = 0.02
#: Longest wait for a batch's first result (workers importing the planner on a loaded machine).
FIRST_RESULT_WITHIN = 300.0


def sigma_task(folder: Path, name: str, gridpoints: int) -> Path:
    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    path = folder / f"{name}.toml"
    path.write_text(text + f"\n[solver]\ngridpoints = {gridpoints}\n")
    return path


@pytest.fixture()
def tasks(tmp_path):
    """A quick task first (its result comes first), then three that take half a second each in a batch,
    plan and checks (two workers: one of them is still queued when the first result is written). At
    4000 gridpoints (a third of a second each) all three once finished between the first result and
    the Ctrl-C, on a loaded machine, probably with the batch's workers at SCHED_FIFO 99 inherited from
    an earlier Franka test (test_franky_sim.py: test_each_run_gives_the_thread_its_scheduling_back)."""
    folder = tmp_path / "tasks"
    folder.mkdir()
    return [sigma_task(folder, "quick", 50)] + [sigma_task(folder, f"slow{k}", 8000) for k in range(3)]


def wait_for(path: Path, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + FIRST_RESULT_WITHIN
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"no {path} after {FIRST_RESULT_WITHIN} s"
        time.sleep(POLL)


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def group_is_gone(group: int) -> bool:
    """Whether no process is left in the process group (the batch and its spawned workers)."""
    for _ in range(int(STOP_WITHIN / POLL)):
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return True
        time.sleep(POLL)
    return False


@pytest.mark.parametrize("to_group", [False, True], ids=["to the batch", "to its process group (a terminal's Ctrl-C)"])
def test_ctrl_c_on_a_two_worker_batch_stops_it_and_resume_completes_it(tasks, tmp_path, to_group):
    out = tmp_path / "out"
    args = CLI + ["batch", *map(str, tasks), "--jobs", "2", "--out-dir", str(out)]
    batch = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for(out / "quick.json", batch)
    sent = time.monotonic()
    if to_group:
        os.killpg(batch.pid, signal.SIGINT)
    else:
        batch.send_signal(signal.SIGINT)
    stdout, stderr = batch.communicate(timeout=STOP_WITHIN)
    took = time.monotonic() - sent
    assert batch.returncode == 130, stderr
    assert took < STOP_WITHIN and "Traceback" not in stderr, stderr
    assert group_is_gone(batch.pid), "a worker process outlived the batch"
    table = rows(out / "summary.csv")
    done = [r["name"] for r in table]
    assert 1 <= len(done) < len(tasks) and done[0] == "quick"  # the queue was not finished behind its back
    assert all((out / f"{name}.json").exists() for name in done)
    assert sorted(p.name for p in out.glob("*.json")) == sorted(f"{name}.json" for name in done)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    (line,) = lines
    assert line == (f"toppra-contact: interrupted: {len(done)} of {len(tasks)} tasks done; results in {out} "
                    "(summary.csv lists them; --resume plans the rest)")
    if to_group:
        return  # what --resume does with the folder does not depend on how the Ctrl-C came: checked for the other
    kept = {name: (out / f"{name}.json").stat() for name in done}
    # in this process (--jobs 0): --jobs is not part of a result's provenance, and a second pool of
    # workers starting would double the test's time (two more interpreters importing the planner)
    again = [str(a) for a in args[len(CLI):]]
    again[again.index("--jobs") + 1] = "0"
    resumed = run_cli(*again, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert resumed.stderr.startswith(f"toppra-contact: resuming: {len(done)} of {len(tasks)} tasks already done in {out}")
    for name, before in kept.items():  # not planned again: the very same files (a rewrite is a new inode)
        after = (out / f"{name}.json").stat()
        assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns), name
    table = rows(out / "summary.csv")
    assert [r["name"] for r in table] == [t.stem for t in tasks] and {r["status"] for r in table} == {"0"}
    quick = json.loads((out / "quick.json").read_text())
    assert float(table[0]["tf"]) == quick["tf"]


def test_ctrl_c_just_after_a_result_is_written_still_lists_it(tmp_path, monkeypatch):
    """A Ctrl-C that lands between a result's NAME.json and its count is answered after the count.

    The signal is sent by the writer itself, the moment NAME.json is whole (the window that the
    two-worker test above hits only under load): summary.csv lists exactly the NAME.json written."""
    import toppra_contact.batch.report as report

    folder = tmp_path / "tasks"
    folder.mkdir()
    tasks = [sigma_task(folder, name, 50) for name in ("a", "b")]
    written = report.write_text

    def write_then_ctrl_c(path, text):
        written(path, text)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(report, "write_text", write_then_ctrl_c)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        res = run_cli("batch", *tasks, "--jobs", "0", "--out-dir", tmp_path / "out")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert res.returncode == 130, res.stderr
    assert [r["name"] for r in rows(tmp_path / "out" / "summary.csv")] == ["a"]
    assert sorted(p.name for p in (tmp_path / "out").glob("*.json")) == ["a.json"]
    assert "interrupted: 1 of 2 tasks done" in res.stderr


def test_resume_replans_what_changed_options_content_or_missing(tmp_path):
    """The provenance decides: another option, an edited task, a lost companion file: planned again."""
    folder = tmp_path / "tasks"
    folder.mkdir()
    a, b = sigma_task(folder, "a", 50), sigma_task(folder, "b", 50)
    out = tmp_path / "out"
    base = ["batch", a, b, "--jobs", "0", "--out-dir", out]
    assert run_cli(*base).returncode == 0
    provenance = json.loads((out / "a.json").read_text())["provenance"]
    assert set(provenance) == {"task_sha256", "options", "version", "status", "files"}
    assert provenance["options"]["gridpoints"] is None and provenance["status"] == 0

    def resumed(*extra) -> str:
        res = run_cli(*base, "--resume", *extra)
        assert res.returncode == 0, res.stderr
        return res.stderr.splitlines()[0]

    assert "resuming: 2 of 2" in resumed()
    assert "resuming: 0 of 2" in resumed("--out")  # another option: both planned again (with their .npz)
    assert "resuming: 2 of 2" in resumed("--out")
    (out / "b.npz").unlink()
    assert "resuming: 1 of 2" in resumed("--out")  # b's files are not all there
    b.write_text(b.read_text().replace("normal_force = 1.0", "normal_force = 0.9"))
    assert "resuming: 1 of 2" in resumed("--out")  # b's content changed
    assert json.loads((out / "b.json").read_text())["provenance"]["task_sha256"] != provenance["task_sha256"]


def test_a_second_run_into_a_held_folder_exits_2_naming_the_holder(tmp_path):
    """Two batches into one folder: the second one is refused while the first holds the lock."""
    task = sigma_task(tmp_path, "a", 50)
    out = tmp_path / "out"
    out.mkdir()
    with folder_lock(out, "toppra-contact batch (the first run)"):
        res = run_cli("batch", task, "--jobs", "0", "--out-dir", out)
    assert res.returncode == 2, res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert f"--out-dir {out}: another run is writing into it (pid {os.getpid()}, toppra-contact batch (the first run)" in line
    assert sorted(p.name for p in out.iterdir()) == [LOCK]  # it wrote nothing
    res = run_cli("batch", task, "--jobs", "0", "--out-dir", out)
    assert res.returncode == 0, res.stderr  # released with the first run


HOLD_LOCK = """
import sys
from pathlib import Path
from toppra_contact.batch.folder import folder_lock
with folder_lock(Path(sys.argv[1]), "toppra-contact batch"):
    print("held", flush=True)
    sys.stdin.read()  # until the test closes it
"""


def test_two_concurrent_batches_one_refused(tmp_path):
    """Two real processes: the one that finds the folder held exits 2, naming the holder's pid. The holder
    takes the lock as batch does (folder_lock) and keeps it until the test lets go: a first batch that
    plans would race the second on a fast machine (it may finish before the second starts)."""
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n", holder.communicate()
        assert (out / LOCK).read_text().startswith(f"pid {holder.pid},")
        second = subprocess.run(CLI + ["batch", str(sigma_task(tmp_path, "b", 50)), "--jobs", "0", "--out-dir", str(out)],
                                capture_output=True, text=True)
    finally:
        holder.communicate(input="", timeout=60)
    assert second.returncode == 2 and f"another run is writing into it (pid {holder.pid}" in second.stderr
    assert not (out / "b.json").exists()


def test_summary_lists_only_this_runs_tasks_and_names_an_earlier_runs(tmp_path):
    a, b = sigma_task(tmp_path, "a", 50), sigma_task(tmp_path, "b", 50)
    out = tmp_path / "out"
    assert run_cli("batch", a, "--jobs", "0", "--out-dir", out).returncode == 0
    earlier = (out / "a.json").read_bytes()
    res = run_cli("batch", b, "--jobs", "0", "--out-dir", out)
    assert res.returncode == 0
    assert [r["name"] for r in rows(out / "summary.csv")] == ["b"]
    (line,) = res.stderr.strip().splitlines()
    assert line == (f"toppra-contact: note: {out} also holds an earlier run's results that are not part of this one, "
                    "left as they are: a.json")
    assert (out / "a.json").read_bytes() == earlier


STOPPED_PLAN = """
import sys, time
from pathlib import Path
from toppra_contact import cli
from toppra_contact.planning import export
marker, where = Path(sys.argv[1]), sys.argv[2]
real = export.csv.writer
class Slow:  # writes 10 rows, says so, then waits for the test's Ctrl-C
    def __init__(self, stream, *args, **kwargs):
        self.inner, self.count = real(stream, *args, **kwargs), 0
    def writerow(self, row):
        self.count += 1
        if self.count == 10:
            marker.write_text("mid-file")
            while True:
                time.sleep(0.01)
        return self.inner.writerow(row)
if where == "export":
    export.csv.writer = Slow
else:
    from toppra_contact.planning import planner
    def plan_contour(*args, **kwargs):
        marker.write_text("planning")
        while True:
            time.sleep(0.01)
    planner.plan_contour = plan_contour
sys.exit(cli.main(sys.argv[3:]))
"""


@pytest.mark.parametrize("where", ["planning", "export"])
def test_ctrl_c_in_plan_and_verify_is_one_line_and_130_leaving_the_earlier_file(tmp_path, where):
    """Ctrl-C while planning, and in the middle of writing the export (the test's own writer says when):
    status 130, one line, no traceback, and the earlier export intact (no part of the new one anywhere)."""
    task = sigma_task(tmp_path, "task", 50)
    target = tmp_path / "motion.csv"
    target.write_text("the earlier export\n")
    commands = [["plan", str(task), "--export", str(target)]]
    if where == "planning":
        commands.append(["verify", str(task)])
    markers = []
    for command in commands:
        marker = tmp_path / f"{command[0]}.{where}"
        markers.append(marker.name)
        process = subprocess.Popen([sys.executable, "-c", STOPPED_PLAN, str(marker), where, *command],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(marker, process)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=STOP_WITHIN)
        assert process.returncode == 130 and "Traceback" not in stderr, stderr
        (line,) = stderr.strip().splitlines()
        assert line == f"toppra-contact: interrupted: {task}: stopped before it finished; no file is left half-written"
        assert target.read_text() == "the earlier export\n"
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["task.toml", "motion.csv", *markers])
