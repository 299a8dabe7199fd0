"""``toppra-contact batch`` and ``toppra-contact sweep``: many plans, their files, ``summary.csv``.

``cli.py`` registers the two commands with :func:`add_commands` and hands their parsed arguments
to :func:`run`. Bad input for the whole command (a bad ``--set``, a task file given twice, no
Dask for ``--cluster``) is one line on stderr and status 2 before anything is planned; a bad
task is its row's status and error, and the command exits with the largest status of its tasks.
"""

from __future__ import annotations

import argparse
import glob
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..exceptions import BatchError, TaskError, ToppraContactError

PROG = "toppra-contact"
EXIT_INPUT = 2
SUMMARY = "summary.csv"
SWEEP_FIGURE = "sweep.png"

BATCH_EPILOG = """\
examples (from the repository's root):
  toppra-contact batch robots/*/*.toml --out-dir results/
  toppra-contact batch 'robots/**/*.toml' --jobs 2 --out-dir results/ --out --plot

outputs in DIR: NAME.json (the plan --json object) for each task, NAME.npz with
--out, NAME/*.png with --plot, and summary.csv with one row per task.

exit status: the largest of the tasks' (0 planned, 2 bad input, 3 failed
dense checks); 2 also for a bad command line"""

SWEEP_EPILOG = """\
examples (from the repository's root):
  toppra-contact sweep robots/ur5/wipe_table.toml --set contact.normal_force=10,20,40 --out-dir sweep/
  toppra-contact sweep robots/sigma/case2.toml --set contact.normal_force=0.5,1 --set 'path.approach="line","quadratic"'

values are TOML values split at commas outside brackets and quotes:
--set path.start=[0.4,0.8,0],[0.5,0.8,0] gives two points; quote strings.
outputs: as batch (NAME-001.json, ...), summary.csv with a column per key,
and sweep.png: tf and each segment's time against each swept value.

exit status: as batch, the largest of the tasks' (0, 2 or 3)"""


def add_commands(commands: Any, parser_class: type, formatter: type) -> None:
    """Register ``batch`` and ``sweep`` on the command line's subparsers."""
    batch = commands.add_parser(
        "batch", help="plan many task files at once, on all cores or a Dask cluster", formatter_class=formatter,
        description="Plan every task file given (globs are expanded), in worker processes, and\n"
        "write each task's summary and a summary.csv into DIR.",
        epilog=BATCH_EPILOG,
    )
    batch.add_argument("tasks", nargs="+", metavar="TASK", help="task files (TOML) or glob patterns")
    sweep = commands.add_parser(
        "sweep", help="plan every combination of task-file values (a parameter sweep)", formatter_class=formatter,
        description="Plan the task once per combination of the --set values and write each plan's\n"
        "summary, a summary.csv with one column per key and a figure of tf against them.",
        epilog=SWEEP_EPILOG,
    )
    sweep.add_argument("task", type=Path, help="task file (TOML)")
    sweep.add_argument(
        "--set", action="append", required=True, metavar="KEY=V1,V2,...", dest="settings",
        help="a dotted task-file key and its values, e.g. contact.normal_force=10,20 (repeat for more keys)",
    )
    for sub in (batch, sweep):
        sub.add_argument("--out-dir", type=Path, default=Path("."), metavar="DIR", help="where the outputs go (default .)")
        sub.add_argument("--jobs", type=int, metavar="N", help="worker processes (default: one per core; 0: this process)")
        sub.add_argument("--cluster", metavar="ADDRESS", help="plan on this Dask scheduler instead (pip install -e \".[cluster]\")")
        sub.add_argument("--quiet", action="store_true", help="no progress bar")
        # the plan command's options, passed to every task (one line each: see PlanOptions)
        sub.add_argument("--gridpoints", type=int, metavar="N", help="plan every task on N even gridpoints")
        sub.add_argument("--no-rest", action="store_true", help="plan through kinks without stopping")
        sub.add_argument("--out", action="store_true", help="also write each task's dense samples, NAME.npz")
        sub.add_argument("--plot", action="store_true", help="also write each task's figures, NAME/*.png")
        sub.add_argument(
            "--export", choices=("csv", "json", "yaml"), metavar="FORMAT",
            help="also write each task's motion at the controller's rate, NAME.csv|json|yaml (as plan --export)",
        )
        sub.add_argument("--rate", type=float, metavar="HZ", help="the --export rate in Hz (default 1000)")


def expand(patterns: list[str]) -> list[Path]:
    """Task files: each pattern's matches (sorted) where it is a glob, else the path as given."""
    paths = []
    for pattern in patterns:
        if Path(pattern).exists() or not any(c in pattern for c in "*?["):
            paths.append(Path(pattern))
            continue
        matches = sorted(glob.glob(pattern, recursive=True))
        if not matches:
            raise TaskError(f"{pattern}: no file matches this pattern: check it (and quote it for the shell)")
        paths.extend(Path(m) for m in matches)
    return paths


def run(args: argparse.Namespace) -> int:
    """Run ``batch`` or ``sweep``; the largest status of the tasks, or 2 for a bad command line."""
    try:
        return _run(args)
    except ToppraContactError as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_INPUT


def _run(args: argparse.Namespace) -> int:
    from ..planning.export import check_rate
    from ..task import check_gridpoints
    from .jobs import read_job
    from .report import plot_sweep, write_result, write_summary
    from .runner import as_jobs, connect, run_jobs
    from .sweep import parse_settings, sweep_jobs
    from .worker import PlanOptions

    if args.gridpoints is not None:
        check_gridpoints(args.gridpoints, "--gridpoints")
    if args.jobs is not None and args.jobs < 0:
        raise BatchError(f"--jobs {args.jobs}: give a number of worker processes >= 1, or 0 for this process")
    if args.jobs is not None and args.cluster:
        raise BatchError(f"--jobs {args.jobs} and --cluster: the cluster's workers do the work; give one of them")
    if args.rate is not None:
        if args.export is None:
            raise BatchError(f"--rate {args.rate:g} is given without --export: add --export FORMAT, or drop --rate")
        check_rate(args.rate, 0.0)
    options = PlanOptions(args.gridpoints, not args.no_rest, args.out, args.plot)
    if args.export is not None:
        options = replace(options, export=f".{args.export}", **({"rate": args.rate} if args.rate is not None else {}))
    ship = args.cluster is not None  # a cluster's workers may not see this disk
    settings: dict[str, list[Any]] = {}
    if args.command == "sweep":
        settings = parse_settings(args.settings)
        jobs = sweep_jobs(read_job(args.task, ship=ship), settings)
    else:
        jobs = as_jobs(expand(args.tasks), ship=ship)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    client = connect(args.cluster) if ship else None
    results: list[Any] = [None] * len(jobs)
    bar = _progress(len(jobs), args.quiet)
    try:
        for k, result in run_jobs(jobs, options, args.jobs, client):
            results[k] = result
            write_result(result, args.out_dir)
            for line in result.warnings:
                bar.write(f"{PROG}: warning: {result.source}: {line}", file=sys.stderr)
            bar.update()
    finally:
        bar.close()
        if client is not None:
            client.close()
    write_summary(results, args.out_dir / SUMMARY, list(settings))
    for result in results:
        print(result_line(result, args.command == "sweep"))
    print(f"summary in {args.out_dir / SUMMARY}")
    if settings:
        print(f"figure {plot_sweep(results, settings, args.out_dir / SWEEP_FIGURE).path}")
    return max(r.status for r in results)


def result_line(result: Any, sweep: bool) -> str:
    """One task's line on stdout: its tf and segment times, or its status and error."""
    from .sweep import toml_text

    name = result.name + ", " + ", ".join(f"{k} = {toml_text(v)}" for k, v in result.values.items()) if sweep else result.source
    if "tf" not in result.summary:
        return f"{name}: status {result.status}: {result.error.splitlines()[0]}"
    d = result.summary["durations"]
    times = " | ".join(f"{k} {d[k]:.4f} s" for k in ("approach", "contact", "retract"))
    failed = f" (status {result.status}: {result.error})" if result.status else ""
    return f"{name}: tf = {result.tf:.4f} s | {times}{failed}"


def _progress(total: int, quiet: bool):
    """A progress bar on stderr (tqdm), off with --quiet or when stderr is not a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, unit="plan", file=sys.stderr, disable=quiet or not sys.stderr.isatty(), dynamic_ncols=True)
