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

from .. import options as convert  # the command line's converters, shared with plan's and run's
from ..exceptions import BatchError, TaskError, ToppraContactError

PROG = "toppra-contact"
EXIT_INPUT = 2

BATCH_EPILOG = """\
examples (from the repository's root):
  toppra-contact batch robots/*/*.toml --out-dir results/
  toppra-contact batch 'robots/**/*.toml' --jobs 2 --out-dir results/ --out --plot

outputs in DIR: NAME.json (the plan --json object) for each task, NAME.npz with
--out, NAME.traj.csv|json|yaml with --export, NAME/*.png with --plot, and
summary.csv with one row per task; one run into DIR at a time. No output may
be a file the tasks read. Ctrl-C stops the run (summary.csv of the finished
tasks, status 130); --resume then plans the rest.

exit status: the largest of the tasks' (0 planned, 2 bad input, 3 failed
dense checks); 2 also for a bad command line; 130 interrupted"""

SWEEP_EPILOG = """\
examples (from the repository's root):
  toppra-contact sweep robots/ur5/wipe_table.toml --set contact.normal_force=10,20,40 --out-dir sweep/
  toppra-contact sweep robots/sigma/case2.toml --set contact.normal_force=0.5,1 --set 'path.approach="line","quadratic"'

values are TOML values split at commas outside brackets and quotes:
--set path.start=[0.4,0.8,0],[0.5,0.8,0] gives two points; quote strings.
outputs: as batch (NAME-001.json, ...), summary.csv with a column per key,
and sweep.png: tf and each segment's time against each swept value.

exit status: as batch, the largest of the tasks' (0, 2 or 3)"""


def add_commands(commands: Any, formatter: type) -> None:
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
        sub.add_argument("--jobs", type=convert.jobs, metavar="N", help="worker processes (default: one per core; 0: this process)")
        sub.add_argument("--cluster", metavar="ADDRESS", help="plan on this Dask scheduler instead (pip install -e \".[cluster]\")")
        sub.add_argument("--quiet", action="store_true", help="no progress bar")
        # the plan command's options, passed to every task (one line each: see PlanOptions)
        sub.add_argument("--gridpoints", type=convert.gridpoints, metavar="N", help="plan every task on N gridpoints (as plan's)")
        sub.add_argument("--no-rest", action="store_true", help="plan through kinks without stopping")
        sub.add_argument("--out", action="store_true", help="also write each task's dense samples, NAME.npz")
        sub.add_argument("--plot", action="store_true", help="also write each task's figures, NAME/*.png")
        sub.add_argument(
            "--export", choices=("csv", "json", "yaml"), metavar="FORMAT",
            help="also write each task's motion at the controller's rate, NAME.traj.csv|json|yaml (as plan --export)",
        )
        sub.add_argument("--rate", type=convert.rate, metavar="HZ", help="the --export rate in Hz (default 1000)")
        sub.add_argument("--export-failed", action="store_true",
                         help="write --export also for plans that fail their dense checks (status 3)")
        sub.add_argument("--resume", action="store_true",
                         help="keep the results already in DIR from the same task content, options and version; plan the rest")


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
    """Run ``batch`` or ``sweep``; the largest status of the tasks, 2 for a bad command line, 130 for a Ctrl-C."""
    try:
        return _run(args)
    except ToppraContactError as exc:
        print(f"{PROG}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:  # before any task was planned (reading the tasks, starting the workers)
        from ..interrupts import interrupted

        return interrupted(f"no task planned; nothing written in {args.out_dir}")


def _options(args: argparse.Namespace):
    """The plan options of every task, from the command line, checked."""
    from ..planning.export import check_rate
    from ..task import check_gridpoints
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
    if args.export_failed and args.export is None:
        raise BatchError("--export-failed is given without --export: add --export FORMAT, or drop --export-failed")
    options = PlanOptions(args.gridpoints, not args.no_rest, args.out, args.plot, export_failed=args.export_failed)
    if args.export is not None:
        options = replace(options, export=f".{args.export}", **({"rate": args.rate} if args.rate is not None else {}))
    return options


def _check_outputs(jobs: list, options: Any, folder: Path, sweep: bool) -> None:
    """Every file the run will write into ``folder`` against every file its tasks read (exit 2 on a clash)."""
    from ..files import check_outputs
    from ..inputs import task_inputs
    from .folder import SUMMARY, SWEEP_FIGURE, task_outputs

    figures: tuple[str, ...] = ()
    if options.figures:
        from ..analysis.figures import FIGURES  # matplotlib: only when figures are asked for

        figures = tuple(FIGURES)
    outputs = {"the run's summary:": folder / SUMMARY}
    if sweep:
        outputs["the sweep's figure:"] = folder / SWEEP_FIGURE
    inputs = []
    for job in jobs:
        for what, relative in task_outputs(job.name, options.samples, options.export, figures).items():
            outputs[f"the {what} of {job.source}" + (f" ({job.name})" if sweep else "") + ":"] = folder / relative
        if job.data is not None:
            inputs += task_inputs(job.data, job.source)
        else:
            inputs += task_inputs({}, job.source)
    check_outputs(outputs, inputs)


def _run(args: argparse.Namespace) -> int:
    from ..files import check_folder
    from ..interrupts import EXIT_INTERRUPTED, answered_after, exit_at_once
    from .folder import SUMMARY, SWEEP_FIGURE, folder_lock
    from .jobs import read_job
    from .report import plot_sweep, write_result, write_summary
    from .resume import earlier_result, provenance, task_digest, toolkit_version
    from .runner import as_jobs, connect, run_jobs
    from .sweep import parse_settings, sweep_jobs

    options = _options(args)
    check_folder(args.out_dir, "--out-dir")
    ship = args.cluster is not None  # a cluster's workers may not see this disk
    sweep = args.command == "sweep"
    settings: dict[str, list[Any]] = {}
    if sweep:
        settings = parse_settings(args.settings)
        jobs = sweep_jobs(read_job(args.task, ship=ship), settings)
    else:
        jobs = as_jobs(expand(args.tasks), ship=ship)
    _check_outputs(jobs, options, args.out_dir, sweep)  # before anything is written or planned
    args.out_dir.mkdir(parents=True, exist_ok=True)
    with folder_lock(args.out_dir, f"{PROG} {args.command}"):
        cache: dict[Path, str] = {}
        toolkit = toolkit_version()
        made = [provenance(task_digest(job, cache), options, toolkit) for job in jobs]
        results: list[Any] = [None] * len(jobs)
        if args.resume:
            results = [earlier_result(job, args.out_dir, wanted) for job, wanted in zip(jobs, made)]
            print(f"{PROG}: resuming: {sum(r is not None for r in results)} of {len(jobs)} tasks already done in "
                  f"{args.out_dir} (same task content, options and version), planning the rest", file=sys.stderr)
        kept = sum(r is not None for r in results)
        _note_earlier_results(args.out_dir, {job.name for job in jobs})
        todo = [k for k, r in enumerate(results) if r is None]
        bar = _progress(len(jobs), args.quiet, kept)
        client = figure = None
        try:
            client = connect(args.cluster) if ship and todo else None
            for j, result in run_jobs([jobs[k] for k in todo], options, args.jobs, client):
                k = todo[j]
                with answered_after():  # summary.csv lists a result whose NAME.json is written, and no other
                    write_result(result, args.out_dir, {**made[k], "status": result.status, "files": list(result.files)})
                    results[k] = result
                for line in _stderr_lines(result, sweep):
                    bar.write(line, file=sys.stderr)
                bar.update()
            bar.close()
            write_summary(results, args.out_dir / SUMMARY, list(settings))
            if settings:
                figure = plot_sweep(results, settings, args.out_dir / SWEEP_FIGURE)
        except KeyboardInterrupt:
            exit_at_once()  # a second Ctrl-C ends the process at once, summary or not
            bar.close()
            done = [r for r in results if r is not None]
            write_summary(done, args.out_dir / SUMMARY, list(settings))
            print(f"{PROG}: interrupted: {len(done)} of {len(jobs)} tasks done; results in {args.out_dir} "
                  "(summary.csv lists them; --resume plans the rest)", file=sys.stderr)
            return EXIT_INTERRUPTED
        finally:
            bar.close()
            if client is not None:
                client.close()
    for result in results:
        print(result_line(result, sweep))
    print(f"summary in {args.out_dir / SUMMARY}")
    if figure is not None:
        print(f"figure {figure.path}")
    return max(r.status for r in results)


def _note_earlier_results(folder: Path, names: set[str]) -> None:
    """One line on stderr naming an earlier run's results in ``folder`` that this run does not make (left alone)."""
    from .folder import earlier_names

    others = [n for n in earlier_names(folder) if n not in names and (folder / f"{n}.json").exists()]
    if others:
        shown = ", ".join(f"{n}.json" for n in others[:8]) + (f" and {len(others) - 8} more" if len(others) > 8 else "")
        print(f"{PROG}: note: {folder} also holds an earlier run's results that are not part of this one, left as "
              f"they are: {shown}", file=sys.stderr)


def _stderr_lines(result: Any, sweep: bool) -> list[str]:
    """A task's warnings, and its error or failed checks, one line each naming the task file (and a sweep's variant)."""
    from .sweep import toml_text

    variant = f" ({result.name}: " + ", ".join(f"{k} = {toml_text(v)}" for k, v in result.values.items()) + ")" if sweep else ""
    lines = [f"{PROG}: warning: {result.source}{variant}: {w}" for w in result.warnings]
    if result.status == 3:
        lines.append(f"{PROG}: warning: {result.source}{variant}: the plan {result.error}: do not run it")
    elif result.status:
        message = result.error.splitlines()[0]
        lines.append(f"{PROG}: error: {message}{variant}" if message.startswith(result.source) else
                     f"{PROG}: error: {result.source}{variant}: {message}")
    return lines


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


def _progress(total: int, quiet: bool, done: int = 0):
    """A progress bar on stderr (tqdm), off with --quiet or when stderr is not a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="plan", file=sys.stderr, disable=quiet or not sys.stderr.isatty(),
                dynamic_ncols=True)
