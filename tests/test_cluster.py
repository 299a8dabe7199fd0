"""``--cluster``: the same plans on a Dask scheduler, with the task's files shipped (no shared disk).

A LocalCluster of two worker processes on the loopback interface; the reference is the same
batch planned in this process.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import sys
from pathlib import Path

import pytest

from toppra_contact import plan_many
from toppra_contact.batch.runner import as_jobs, run_jobs
from toppra_contact.batch.worker import PlanOptions
from toppra_contact.cli import main

from .conftest import SIGMA, UR5_TASK

GRID = 200
OPTIONS = PlanOptions(gridpoints=GRID)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    # a nanny leaves its pre-spawn-environ (MALLOC_TRIM_THRESHOLD_=65536) in this process's environment,
    # and every process the later tests start would inherit it (scripts/bench_batch.py, environment_kept)
    saved = dict(os.environ)
    try:
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as local:
            yield local
    finally:
        os.environ.clear()
        os.environ.update(saved)


@pytest.fixture(scope="module")
def tasks(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    for name in ("case2.toml", "sigma.urdf"):
        shutil.copy(SIGMA / name, folder / name)
    (folder / "heavy.toml").write_text((folder / "case2.toml").read_text().replace("normal_force = 1.0", "normal_force = 50.0"))
    return [folder / "case2.toml", UR5_TASK, folder / "heavy.toml"]


def test_cluster_results_equal_the_local_ones_without_shared_files(cluster, tasks, tmp_path):
    """The client reads the URDF; the workers plan from the shipped bytes after the files are gone."""
    from dask.distributed import Client

    local = plan_many(tasks, jobs=0, options=OPTIONS)
    moved = tmp_path / "moved"
    shutil.copytree(tasks[0].parent, moved)
    shipped = [moved / "case2.toml", UR5_TASK, moved / "heavy.toml"]
    jobs = as_jobs(shipped, ship=True)
    assert set(jobs[0].files) == {"robot/sigma.urdf"} and jobs[1].files == {}  # the UR5 comes from example-robot-data
    shutil.rmtree(moved)  # nothing left on disk for the workers to read
    with Client(cluster) as client:
        remote = dict(run_jobs(jobs, OPTIONS, client=client))
    assert [remote[k].status for k in range(3)] == [r.status for r in local] == [0, 0, 2]
    for k, ours in enumerate(local):
        theirs = remote[k].summary
        for key in ("solve_seconds", "timings"):
            theirs.pop(key, None), ours.summary.pop(key, None)
        if ours.status == 2:  # the same message, naming the file as the client gave it
            assert theirs["error"] == ours.summary["error"].replace(str(tasks[2].parent), str(moved))
        else:
            assert theirs == ours.summary  # tf and every figure, bit for bit


def test_cluster_command_writes_the_outputs_on_the_client(cluster, tasks, tmp_path):
    code = main(["batch", *map(str, tasks[:2]), "--cluster", cluster.scheduler_address, "--gridpoints", str(GRID),
                 "--out", "--out-dir", str(tmp_path)])
    assert code == 0
    with open(tmp_path / "summary.csv", newline="") as stream:
        table = list(csv.DictReader(stream))
    local = plan_many(tasks[:2], jobs=0, options=OPTIONS)
    assert [float(r["tf"]) for r in table] == [r.tf for r in local]
    assert json.loads((tmp_path / f"{UR5_TASK.stem}.json").read_text())["tf"] == local[1].tf
    assert (tmp_path / "case2.npz").stat().st_size > 0


def test_without_dask_the_cluster_option_is_a_clear_error(tasks, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    code = main(["batch", str(tasks[0]), "--cluster", "tcp://127.0.0.1:8786", "--out-dir", str(tmp_path)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1
    assert "Dask is not installed" in lines[0] and 'pip install -e ".[cluster]"' in lines[0]


def test_shipped_files_are_what_the_task_reads_and_land_inside_the_job_folder(tmp_path):
    """The URDF (relative or absolute) and the meshes it names in package_dirs, not the rest of those
    folders; on the worker every path is inside the job's folder, whatever ``../`` the task has (issue 26)."""
    from toppra_contact.batch.jobs import read_job

    (tmp_path / "meshes" / "ur" / "visual").mkdir(parents=True)
    (tmp_path / "meshes" / "ur" / "visual" / "base.stl").write_bytes(b"solid base")
    (tmp_path / "meshes" / "ur" / "visual" / "unused.stl").write_bytes(b"solid unused")
    (tmp_path / "meshes" / "package.xml").write_text("<package/>")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    urdf = (SIGMA / "sigma.urdf").read_text().replace(
        '<link name="base"/>',
        '<link name="base"><visual><geometry><mesh filename="package://ur/visual/base.stl"/></geometry></visual></link>', 1)
    assert "base.stl" in urdf
    (elsewhere / "arm.urdf").write_text(urdf)
    task = tmp_path / "tasks" / "task.toml"
    task.parent.mkdir()
    task.write_text((SIGMA / "case2.toml").read_text().replace(
        'urdf = "sigma.urdf"', 'urdf = "../elsewhere/arm.urdf"\npackage_dirs = ["../meshes"]'))
    job = read_job(task, ship=True)
    assert job.files == {"robot/arm.urdf": urdf.encode(), "packages/0/ur/visual/base.stl": b"solid base"}
    worker = tmp_path / "worker"
    data = job.materialize(worker)
    root = (worker / "files").resolve()
    assert data["robot"]["urdf"] == str(root / "robot" / "arm.urdf")
    assert data["robot"]["package_dirs"] == [str(root / "packages" / "0")]
    assert (root / "packages" / "0" / "ur" / "visual" / "base.stl").read_bytes() == b"solid base"
    made = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert made == sorted(["meshes/ur/visual/base.stl", "meshes/ur/visual/unused.stl", "meshes/package.xml",
                           "elsewhere/arm.urdf", "tasks/task.toml", "worker/files/robot/arm.urdf",
                           "worker/files/packages/0/ur/visual/base.stl"])  # nothing outside worker/
    assert job.data["robot"]["package_dirs"] == ["../meshes"]  # the client's document is left as it was
    assert job.shipped_names(worker)[str(root / "robot" / "arm.urdf")] == str(tmp_path / "tasks" / "../elsewhere/arm.urdf")


def _climbing_task(tmp_path, unique: str):
    """A task two folders down whose URDF, package folder and mesh are reached by ../../UNIQUE/..."""
    import trimesh

    shared = tmp_path / unique
    (shared / "pkg" / "arm").mkdir(parents=True)
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(shared / "pkg" / "arm" / "base.stl")
    urdf = (SIGMA / "sigma.urdf").read_text().replace(
        '<link name="base"/>',
        '<link name="base"><visual><geometry><mesh filename="package://arm/base.stl"/></geometry></visual></link>', 1)
    (shared / "sigma.urdf").write_text(urdf)
    task = tmp_path / "parts" / "a" / "task.toml"
    task.parent.mkdir(parents=True)
    task.write_text((SIGMA / "case2.toml").read_text().replace(
        'urdf = "sigma.urdf"', f'urdf = "../../{unique}/sigma.urdf"\npackage_dirs = ["../../{unique}/pkg"]'))
    return task


def test_a_cluster_job_whose_paths_climb_out_stays_in_its_folder(cluster, tmp_path):
    """``urdf`` and ``package_dirs`` with ``../`` used to make the worker write outside its job's folder
    (two levels up from its temporary folder: into the system's temporary folder itself). Now only the
    URDF and the one mesh it names are shipped, inside the job's folder, and the plan is the local one."""
    import tempfile
    import uuid

    from dask.distributed import Client

    unique = f"climb-{uuid.uuid4().hex}"
    task = _climbing_task(tmp_path, unique)
    (job,) = as_jobs([task], ship=True)
    assert sorted(job.files) == ["packages/0/arm/base.stl", "robot/sigma.urdf"]
    local = plan_many([task], jobs=0, options=OPTIONS)[0]
    with Client(cluster) as client:
        (_, remote), = run_jobs([job], OPTIONS, client=client)
    assert remote.status == 0 == local.status, remote.error
    assert remote.tf == local.tf
    assert not (Path(tempfile.gettempdir()) / unique).exists()


def test_a_job_too_large_to_ship_is_refused_in_its_row(cluster, tmp_path, monkeypatch, capsys):
    """More than MAX_SHIPPED_BYTES of files: the task's row and stderr say so; the other task is planned."""
    from toppra_contact.batch import jobs

    monkeypatch.setattr(jobs, "MAX_SHIPPED_BYTES", 1000)  # sigma.urdf is 1.6 kB
    task = tmp_path / "big.toml"
    task.write_text((SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"'))
    code = main(["batch", str(task), str(UR5_TASK), "--cluster", cluster.scheduler_address, "--gridpoints", str(GRID),
                 "--out-dir", str(tmp_path / "out")])
    assert code == 2
    with open(tmp_path / "out" / "summary.csv", newline="") as stream:
        table = list(csv.DictReader(stream))
    assert [r["status"] for r in table] == ["2", "0"]
    assert "its files come to more than 0.001 MB" in table[0]["error"] and "than a cluster job ships" in table[0]["error"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"toppra-contact: error: {task}: its files come to more than")


def test_ctrl_c_cancels_the_jobs_on_the_scheduler(cluster, tmp_path):
    """A batch on the cluster sent SIGINT once its first result exists: status 130, and the scheduler drops its jobs."""
    import signal
    import subprocess
    import time

    from dask.distributed import Client

    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    tasks = []
    for k, grid in enumerate([50] + [6000] * 5):
        tasks.append(tmp_path / f"t{k}.toml")
        tasks[-1].write_text(text + f"\n[solver]\ngridpoints = {grid}\n")
    out = tmp_path / "out"
    batch = subprocess.Popen([sys.executable, "-m", "toppra_contact.cli", "batch", *map(str, tasks), "--cluster",
                              cluster.scheduler_address, "--out-dir", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (out / "t0.json").exists():
        assert batch.poll() is None and time.monotonic() < deadline, batch.communicate()
        time.sleep(0.02)
    batch.send_signal(signal.SIGINT)
    _, stderr = batch.communicate(timeout=30)
    assert batch.returncode == 130 and "Traceback" not in stderr, stderr
    assert "interrupted:" in stderr and "of 6 tasks done" in stderr
    with Client(cluster) as client:
        left = None
        for _ in range(500):  # the scheduler forgets the cancelled jobs within moments
            left = client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))
            if left == 0:
                break
            time.sleep(0.02)
    assert left == 0


def test_only_distributeds_sync_cancel_race_is_dropped_from_tornados_log():
    """distributed's ``sync`` may run its ``cancel`` callback before ``future`` is assigned after a Ctrl-C
    (seen once in a CI run: a NameError's traceback beside the one line): that record alone is dropped."""
    import logging

    from toppra_contact.batch.runner import _SyncCancelRace

    def record(error: BaseException, message: str) -> logging.LogRecord:
        try:
            raise error
        except BaseException:
            return logging.LogRecord("tornado.application", logging.ERROR, __file__, 1, message, None, sys.exc_info())

    race = NameError("cannot access free variable 'future' where it is not associated with a value in enclosing scope")
    callback = "Exception in callback functools.partial(<function sync.<locals>.cancel at 0x7f0>)"
    keep = _SyncCancelRace()
    assert not keep.filter(record(race, callback))
    assert keep.filter(record(NameError("name 'x' is not defined"), callback))
    assert keep.filter(record(race, "Exception in callback functools.partial(<function other at 0x7f0>)"))
    assert keep.filter(logging.LogRecord("tornado.application", logging.ERROR, __file__, 1, callback, None, None))
