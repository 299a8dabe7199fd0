"""One unit of batch work: a task file read on the client, with the files it reads, ready to ship.

A :class:`TaskJob` holds the parsed TOML document (after any ``--set`` overrides), the name the
task is reported under, and optionally the bytes of exactly the files the task reads
(:func:`~toppra_contact.inputs.task_inputs`: its URDF, the meshes that URDF names when it has
``package_dirs``, its surface meshes and curves; never a whole folder), so that a worker on
another machine needs no shared disk. On the worker, :meth:`TaskJob.materialize` writes them
under the job's temporary folder, in names the client chose (``robot/NAME.urdf``,
``inputs/K/NAME``, ``packages/K/PATH``: nothing from the task's own paths, so a ``../`` cannot
reach out of it), and points the document's keys there. A job reads at most
:data:`MAX_SHIPPED_BYTES` of files; a larger one is refused in its row. Nothing here imports
NumPy: the client of a batch stays light.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from ..exceptions import BatchError, TaskError
from ..inputs import task_inputs
from ..task import read_document

#: Folder (inside a worker's temporary directory) that shipped files are written under.
SHIPPED = "files"
#: Most bytes of files one cluster job ships (100 MB): each job's files travel with it through the
#: scheduler, and Dask warns of task graphs far smaller. A robot's meshes are some MB, a 200 000-row
#: CAM curve 15 MB.
MAX_SHIPPED_BYTES = 100_000_000


@dataclass
class TaskJob:
    """A task to plan: its TOML document, its name, and (to ship) the files it reads.

    Attributes:
        source: The task file as the user gave it; errors and summaries name it.
        name: What its outputs are called (``NAME.json``, ``NAME.npz``, ``NAME/``).
        data: The parsed TOML document, overrides applied; ``None`` when the file could not be read.
        error: Why the file could not be read (a :class:`TaskError` message), else ``None``.
        files: Shipped files, key = path under the worker's ``files/`` folder (``None``: read on
            the worker's own disk, as ``plan`` does).
        values: The swept values of a sweep variant, key = dotted task-file key.
        rewrites: Where the shipped files go in the document: key path (``("path", "curve")``)
            -> path under ``files/``; ``("robot", "package_dirs")`` -> the list of folders.
        origins: Path under ``files/`` -> the file as the client names it (for messages).
    """

    source: str
    name: str
    data: dict[str, Any] | None
    error: str | None = None
    files: dict[str, bytes] | None = None
    values: dict[str, Any] = field(default_factory=dict)
    rewrites: dict[tuple, Any] = field(default_factory=dict)
    origins: dict[str, str] = field(default_factory=dict)

    def materialize(self, directory: str | Path) -> dict[str, Any]:
        """Write the shipped files under ``directory`` and return the document with its paths there.

        Every path written is checked to lie inside ``directory/files`` (the names are the
        client's own, so this holds unless a job was built by hand): nothing is created outside it.
        """
        root = Path(directory).resolve() / SHIPPED
        for relative, content in (self.files or {}).items():
            target = _inside(root, relative)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
        data = copy.deepcopy(self.data or {})
        for key, relative in self.rewrites.items():
            if key == ("robot", "package_dirs"):  # [(folder, whether it exists on the client)]: made if it did
                folders = [_inside(root, folder) for folder, _ in relative]
                for folder, (_, exists) in zip(folders, relative):
                    if exists:
                        folder.mkdir(parents=True, exist_ok=True)
                _set(data, key, [str(f) for f in folders])
            else:
                _set(data, key, str(_inside(root, relative)))
        return data

    def shipped_names(self, directory: str | Path) -> dict[str, str]:
        """The worker's paths of the shipped files and folders -> the client's, longest first (for messages)."""
        root = Path(directory).resolve() / SHIPPED
        pairs = {str(root / r): origin for r, origin in self.origins.items()}
        return dict(sorted(pairs.items(), key=lambda item: -len(item[0])))


def _inside(root: Path, relative: str) -> Path:
    """``root / relative``, which must stay inside ``root`` (no ``..``, not absolute)."""
    target = Path(os.path.normpath(root / relative))
    if PurePosixPath(relative).is_absolute() or not target.is_relative_to(root):
        raise BatchError(f"shipped path {relative!r} lies outside the job's folder: not written")
    return target


def _set(data: dict[str, Any], key: tuple, value: Any) -> None:
    node: Any = data
    for part in key[:-1]:
        node = node[part]
    node[key[-1]] = value


def read_job(path: str | Path, name: str | None = None, ship: bool = False) -> TaskJob:
    """Read a task file into a job; a file that cannot be read gives a job carrying its error.

    Args:
        path: The task file.
        name: What its outputs are called (default: the file's stem).
        ship: Also read the files it reads (URDF, its meshes, surface meshes, curves), for workers
            without this disk.
    """
    path = Path(path)
    name = path.stem if name is None else name
    try:
        data = read_document(path)
    except TaskError as exc:
        return TaskJob(str(path), name, None, str(exc))
    job = TaskJob(str(path), name, data)
    if ship:
        ship_files(job)
    return job


def ship_files(job: TaskJob) -> None:
    """Put into ``job`` the bytes of every file its task reads, and where they go on the worker.

    A file that is missing is not shipped, and its key still points into the job's folder: the
    worker then reports it as ``plan`` would (not found, under its key), naming the client's
    path. A URDF mesh named by an absolute path, or one that climbs out of its package folder,
    cannot be placed in the job's folder, and more than :data:`MAX_SHIPPED_BYTES` is too much to
    send: either makes the job's error (its row), and nothing of it is sent.
    """
    job.files, job.rewrites, job.origins = {}, {}, {}
    if job.data is None:
        return
    base = Path(job.source).parent
    inputs = task_inputs(job.data, job.source)[1:]  # the document itself travels as data
    robot = job.data.get("robot") if isinstance(job.data.get("robot"), dict) else {}
    dirs = robot.get("package_dirs")
    if isinstance(dirs, list) and all(isinstance(d, str) for d in dirs):
        folders = [f"packages/{k}" for k in range(len(dirs))]
        job.rewrites[("robot", "package_dirs")] = [(f, (base / d).is_dir()) for f, d in zip(folders, dirs)]
        job.origins.update({folder: str(base / d) for folder, d in zip(folders, dirs)})
    total = 0
    for k, given in enumerate(inputs):
        if given.role == "mesh":
            inner = os.path.normpath(given.relative or "")
            if given.package is None or inner.startswith("..") or os.path.isabs(inner):
                job.files, job.rewrites, job.origins = None, {}, {}
                job.data, job.error = None, (
                    f"{job.source}: [robot] urdf names the mesh {given.path} by an absolute path or one outside its "
                    "[robot] package_dirs folder: a cluster job ships only meshes inside package_dirs; name it "
                    "package://PACKAGE/... or by a path inside one of those folders"
                )
                return
            relative = f"packages/{given.package}/{PurePosixPath(inner).as_posix()}"
        else:
            relative = f"robot/{given.path.name}" if given.role == "urdf" else f"inputs/{k}/{given.path.name}"
            job.rewrites[given.key] = relative
        job.origins[relative] = str(given.path)
        if given.path.is_file():
            total += given.path.stat().st_size
            if total > MAX_SHIPPED_BYTES:
                job.files, job.rewrites, job.origins = None, {}, {}
                job.data, job.error = None, (
                    f"{job.source}: its files come to more than {MAX_SHIPPED_BYTES / 1e6:g} MB (at {given.path}), more "
                    "than a cluster job ships: plan it with --jobs on a machine that holds them, or make them smaller "
                    "(drop [robot] package_dirs: planning needs no meshes)"
                )
                return
            job.files[relative] = given.path.read_bytes()


def output_names(paths: list[Path]) -> list[str]:
    """Output names for task files: the file's stem, or, where stems repeat, its path from the common folder.

    ``a/wipe.toml`` and ``b/wipe.toml`` give ``a/wipe`` and ``b/wipe`` (outputs in subfolders);
    the same file given twice is a :class:`TaskError`.
    """
    resolved = [p.resolve() for p in paths]
    seen: dict[Path, Path] = {}
    for given, real in zip(paths, resolved):
        if real in seen:
            raise TaskError(f"{given}: given twice (also as {seen[real]}): give each task file once")
        seen[real] = given
    stems = [p.stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    common = Path(os.path.commonpath([str(r.parent) for r in resolved]))
    return [r.relative_to(common).with_suffix("").as_posix() for r in resolved]
