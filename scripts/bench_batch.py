#!/usr/bin/env python3
"""Benchmark: throughput of many plans, in one process, in 1 and 2 worker processes, on a 2-worker LocalCluster.

    python scripts/bench_batch.py [--variants 32] [--gridpoints N] [--rounds 3] [--json]

The work is ``--variants`` variants of the UR5 wipe (``docs/examples/ur5_wipe_table_urdf.toml``, the URDF's limits): normal
forces from 5 to 40 N times torque limits of 85 to 100 % of the URDF's, each planned as
``toppra-contact plan --json`` plans it (plan, dense samples, dense checks, summary:
:func:`~toppra_contact.batch.worker.run_job`). Five ways, taking turns:

- ``sequential``: a loop in this process (after one warm-up plan);
- ``jobs 1`` / ``jobs 2``: a pool of 1 / 2 spawned worker processes (``toppra-contact batch --jobs N``);
- ``cluster``: a Dask LocalCluster of 2 worker processes (one thread each) on 127.0.0.1, the jobs
  shipped as for a remote cluster (``--cluster ADDRESS``), its workers configured as
  docs/batch.md recommends (:data:`CLUSTER_CONFIG`); ``cluster, Dask's defaults`` the same with
  Dask's own worker settings.

Start-up (spawning the workers, importing the planner, one warm-up plan per worker) is timed
apart and excluded from the throughput. The five ways take turns, ``--rounds`` times (the order
rotated each round), and each figure is the median over the rounds, each ratio the median of the
rounds' ratios: this machine's speed drifts by tens of percent within minutes, and five ways
timed once each, one after the other, compared different speeds of it. The pools stay open
throughout (idle, their workers wait on a queue); each cluster is opened for its turn and closed
after it (an idle cluster's scheduler and nannies run threads in this process: kept open, they
slowed the loop by 40 % and took 0.2 cores from the pools). ``overhead`` is a batch's time per plan against the
sequential loop's, at the same number of processes (jobs 1). ``CPU s per plan`` is the processor
time of a plan in its own process (``time.process_time``): on a machine shared with other work the
wall-clock ratios show what the others left over, this column whether workers slow each other,
and ``cores used`` (processor time of the plans over their wall time) how much of the machine the
run got. Every variant's tf is compared
across the five ways and the rounds: they must agree bit for bit. No figure is asserted: the machine may be
shared (the load average before and after is printed).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as the workers do
    os.environ.setdefault(_variable, "1")

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "docs" / "examples" / "ur5_wipe_table_urdf.toml"
FORCES = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
TORQUE_SCALES = (1.0, 0.95, 0.9, 0.85)
#: The cluster's workers as docs/batch.md recommends them for planning: without Dask's statistical
#: profiler (it samples the plan's stack every 10 ms, under the GIL the plan needs) and without
#: its MALLOC_TRIM_THRESHOLD_ of 64 kB (the allocator would give every freed array back to the
#: system, and each new one would fault its pages in again); one BLAS thread, as Dask sets it.
CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,  # None: not set (Dask's convention)
}


@contextmanager
def environment_kept() -> Iterator[None]:
    """``os.environ`` as it was before the block.

    A Dask nanny sets its ``pre-spawn-environ`` in its own process's environment before it spawns
    the worker, and leaves it there (distributed 2026.11, ``nanny.py``); a later LocalCluster in
    the same process would inherit ``MALLOC_TRIM_THRESHOLD_=65536`` from the first one's defaults,
    whatever its own configuration says.
    """
    saved = dict(os.environ)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def variants(count: int):
    """``count`` jobs: the UR5 wipe at each force and torque-limit scale."""
    from toppra_contact.batch.jobs import read_job
    from toppra_contact.batch.sweep import sweep_jobs
    from toppra_contact.robot.model import Robot

    effort = Robot.from_example_robot_data("ur5", "tool0").model.effortLimit
    torques = [[round(float(e) * k, 6) for e in effort] for k in TORQUE_SCALES]
    jobs = sweep_jobs(read_job(TASK), {"contact.normal_force": list(FORCES), "limits.torque": torques})
    return list(itertools.islice(itertools.cycle(jobs), count))


def cpu_run(job, options):
    """run_job, with the processor time it took in its process (the batch's workers run run_job itself)."""
    from toppra_contact.batch.worker import run_job

    start = time.process_time()
    result = run_job(job, options)
    result.summary["cpu_seconds"] = time.process_time() - start
    return result


def timed(run, jobs) -> tuple[float, list[float], float]:
    """Wall time of ``run(jobs)``, the tf of each job, and the mean processor time per plan."""
    start = time.perf_counter()
    results = run(jobs)
    cpu = sum(r.summary["cpu_seconds"] for r in results) / len(results)
    return time.perf_counter() - start, [r.summary.get("tf") for r in results], cpu


def open_ways(stack: ExitStack, jobs: list, options) -> dict[str, dict]:
    """The loop and the two pools, each set up (workers started, a warm-up plan each) and kept open on ``stack``.

    Each way: ``processes``, ``startup`` (seconds) and ``run`` (jobs -> results with their CPU seconds).
    An idle pool's workers wait on its queue and take no processor time.
    """
    from concurrent.futures import wait

    from toppra_contact.batch.runner import worker_pool
    from toppra_contact.batch.worker import run_job, start_worker

    ways: dict[str, dict] = {}
    start_worker()
    start = time.perf_counter()
    run_job(jobs[0], options)  # warm-up: the robot's first load, the first plan's caches
    ways["sequential"] = {"processes": 1, "startup": time.perf_counter() - start,
                          "run": lambda js: [cpu_run(j, options) for j in js]}
    for workers in (1, 2):
        start = time.perf_counter()
        pool = stack.enter_context(worker_pool(workers))
        ready: set[int] = set()
        while len(ready) < workers:  # every worker spawned and its initializer (the imports) done
            ready |= {f.result() for f in [pool.submit(os.getpid) for _ in range(workers)]}
            time.sleep(0.05)
        wait([pool.submit(run_job, jobs[k], options) for k in range(workers)])  # a warm-up plan
        ways[f"jobs {workers}"] = {
            "processes": workers, "startup": time.perf_counter() - start,
            "run": lambda js, pool=pool: [f.result() for f in [pool.submit(cpu_run, j, options) for j in js]],
        }
    return ways


#: The two clusters: Dask's own worker settings, and those of docs/batch.md.
CLUSTERS = {"cluster, Dask's defaults": {}, "cluster": CLUSTER_CONFIG}


@contextmanager
def cluster_session(config: dict, jobs: list, options) -> Iterator:
    """A two-worker LocalCluster under ``config``, its workers started (a warm-up plan each): yields its ``run``.

    Opened for each round and closed after it: an idle cluster is not idle (its scheduler's and
    nannies' threads share this process, and would slow the loop and the pools beside it).
    """
    import dask
    from dask.distributed import Client, LocalCluster

    from toppra_contact.batch.worker import run_job, start_worker

    with environment_kept(), dask.config.set(config), LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster, Client(cluster) as client:
        client.run(start_worker)
        client.gather(client.map(run_job, jobs[:2], options=options, pure=False))  # one warm-up plan per worker
        yield lambda js: client.gather(client.map(cpu_run, js, options=options, pure=False))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variants", type=int, default=32, help="number of plans (default 32)")
    parser.add_argument("--gridpoints", type=int, help="even gridpoints (default: the planner's default placement)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the five ways in turns (default 3)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.variants < 2:
        parser.error("--rounds must be at least 1 and --variants at least 2 (one warm-up plan per worker)")

    from toppra_contact.batch.worker import PlanOptions

    options = PlanOptions(gridpoints=args.gridpoints)
    jobs = variants(args.variants)
    load_before = os.getloadavg()
    with ExitStack() as stack:
        ways = open_ways(stack, jobs, options)
        for name in CLUSTERS:
            ways[name] = {"processes": 2, "startups": []}
        names = list(ways)
        rounds: dict[str, list] = {name: [] for name in names}  # (seconds, tfs, cpu per plan) per round
        for k in range(args.rounds):
            for name in names[k % len(names):] + names[: k % len(names)]:
                if name not in CLUSTERS:
                    rounds[name].append(timed(ways[name]["run"], jobs))
                    continue
                start = time.perf_counter()
                with cluster_session(CLUSTERS[name], jobs, options) as run:
                    ways[name]["startups"].append(time.perf_counter() - start)
                    rounds[name].append(timed(run, jobs))
    for name in CLUSTERS:
        ways[name]["startup"] = statistics.median(ways[name]["startups"])

    rows: dict[str, dict] = {}
    for name in names:
        seconds = [r[0] for r in rounds[name]]
        rows[name] = {
            "processes": ways[name]["processes"], "startup": ways[name]["startup"],
            "seconds": statistics.median(seconds), "seconds_rounds": seconds,
            "cpu_per_plan": statistics.median(r[2] for r in rounds[name]),
        }
    ratio = lambda a, b: [x[0] / y[0] for x, y in zip(rounds[a], rounds[b])]  # noqa: E731 (a over b, by round)
    for name, row in rows.items():
        row["plans_per_second"] = len(jobs) / row["seconds"]
        row["speedup"] = statistics.median(ratio("sequential", name))
        row["cores_used"] = row["cpu_per_plan"] * len(jobs) / row["seconds"]  # what the machine gave
    for name in ("jobs 2", "cluster, Dask's defaults", "cluster"):
        rows[name]["versus_jobs_1_rounds"] = ratio("jobs 1", name)
        rows[name]["versus_jobs_1"] = statistics.median(rows[name]["versus_jobs_1_rounds"])
    overhead = statistics.median(ratio("jobs 1", "sequential")) - 1.0
    identical = all(r[1] == rounds["sequential"][0][1] for name in names for r in rounds[name])
    report = {
        "plans": len(jobs), "gridpoints": args.gridpoints or "default", "cores": len(os.sched_getaffinity(0)),
        "rounds": args.rounds, "load_average_before": load_before[0], "load_average_after": os.getloadavg()[0],
        "runs": rows, "overhead_jobs_1": overhead, "tf_identical": identical,
    }
    if args.json:
        print(json.dumps(report))
    else:
        print(f"{len(jobs)} plans of the UR5 wipe ({report['gridpoints']} gridpoints) on {report['cores']} cores, "
              f"{args.rounds} rounds in turns (medians), load average {load_before[0]:.2f} before, "
              f"{report['load_average_after']:.2f} after")
        print("| run | processes | start-up s | plans s | plans/s | × sequential | × jobs 1 | × jobs 1 by round | CPU s per plan | cores used |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, row in rows.items():
            versus = f"{row['versus_jobs_1']:.2f}" if "versus_jobs_1" in row else ""
            by_round = ", ".join(f"{x:.2f}" for x in row.get("versus_jobs_1_rounds", []))
            print(f"| {name} | {row['processes']} | {row['startup']:.2f} | {row['seconds']:.2f} | "
                  f"{row['plans_per_second']:.2f} | {row['speedup']:.2f} | {versus} | {by_round} | "
                  f"{row['cpu_per_plan']:.3f} | {row['cores_used']:.2f} |")
        print(f"per-plan overhead of a batch (jobs 1 against sequential): {100 * overhead:+.1f} %")
        print(f"tf identical across the five ways and every round: {'yes' if identical else 'NO'}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
