"""A batch's output folder: what each task writes there, one run at a time, and what earlier runs left.

The layout (``docs/batch.md``), for a task named NAME: ``NAME.json`` (the ``plan --json``
object and its provenance, written last), ``NAME.npz`` (``--out``), ``NAME.traj.csv|json|yaml``
(``--export``: ``.traj`` so that it never takes the name of a task's own CAM curve,
``NAME.csv``), ``NAME/*.png`` (``--plot``); and ``summary.csv``, ``sweep.png`` and the lock
file ``.toppra-contact.lock``.

The lock is ``fcntl.flock`` on that file, from the standard library: the kernel releases it
when the process ends however it ends (a Ctrl-C, a kill, a crash), so a stale lock never blocks
a folder, and the holder's process id and command are written into the file for the message
that a second run gets. ``filelock`` (PyPI) would add a dependency for the same call on this
platform. Where ``fcntl`` is missing (Windows) the folder is not locked, and a line on stderr
says so.
"""

from __future__ import annotations

import csv
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..exceptions import OutputError

SUMMARY = "summary.csv"
SWEEP_FIGURE = "sweep.png"
LOCK = ".toppra-contact.lock"
#: The infix of an export's name: NAME.traj.csv beside a task whose curve is NAME.csv.
EXPORT_INFIX = ".traj"


def result_name(name: str) -> str:
    return f"{name}.json"


def samples_name(name: str) -> str:
    return f"{name}.npz"


def export_name(name: str, suffix: str) -> str:
    return f"{name}{EXPORT_INFIX}{suffix}"


def figure_name(name: str, figure: str) -> str:
    return f"{name}/{figure}.png"


def task_outputs(name: str, samples: bool, export: str | None, figures: tuple[str, ...]) -> dict[str, str]:
    """What a task named ``name`` writes into the folder: option -> path relative to it."""
    outputs = {"NAME.json": result_name(name)}
    if samples:
        outputs["--out"] = samples_name(name)
    if export is not None:
        outputs["--export"] = export_name(name, export)
    outputs.update({f"--plot ({figure})": figure_name(name, figure) for figure in figures})
    return outputs


@contextmanager
def folder_lock(folder: Path, command: str) -> Iterator[None]:
    """Hold ``folder``'s lock for the block; an :class:`OutputError` naming the holder if another run has it."""
    try:
        import fcntl
    except ImportError:  # not a POSIX system
        print(f"toppra-contact: warning: {folder} is not locked (no fcntl here): run one batch into it at a time",
              file=sys.stderr)
        yield
        return
    path = folder / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
            raise OutputError(
                f"--out-dir {folder}: another run is writing into it ({holder}): wait for it to finish, "
                "or give another --out-dir"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, {command}, since {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # and with it the lock


def earlier_names(folder: Path) -> list[str]:
    """The task names in ``folder``'s summary.csv, as an earlier run left it (none if it has none)."""
    try:
        with open(folder / SUMMARY, newline="", encoding="utf-8") as stream:
            return [row["name"] for row in csv.DictReader(stream) if row.get("name")]
    except (OSError, csv.Error, UnicodeDecodeError):
        return []
