"""``--resume``: each result's provenance, and the results already in the folder that a run can keep.

Every ``NAME.json`` a batch or sweep writes records under ``provenance`` what made it:
``task_sha256`` (SHA-256 of the task's document, after any ``--set``, and of the bytes of every
file it reads: URDF, the URDF's meshes with ``package_dirs``, surface meshes, curves;
:func:`~toppra_contact.inputs.task_inputs`), ``options`` (the plan options, as
:class:`~toppra_contact.batch.worker.PlanOptions`), ``version`` (toppra-contact's), ``status``
and ``files`` (what the task wrote beside it). With ``--resume``, a task whose ``NAME.json``
records the same three, and whose files are all there, is not planned again: its result is
read back. The document is hashed rather than the task file's bytes, so an edited comment
keeps a result; a moved folder with the same content does too.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..inputs import task_inputs
from .folder import export_name
from .jobs import TaskJob
from .worker import EXIT_BUG, PlanOptions, PlanResult

#: Read in blocks of this many bytes (a mesh can be large).
BLOCK = 1 << 20


def file_digest(path: Path, cache: dict[Path, str]) -> str:
    """SHA-256 of a file's bytes (hex), once per path and run; ``"missing"`` if it cannot be read."""
    if path not in cache:
        digest = hashlib.sha256()
        try:
            with open(path, "rb") as stream:
                for block in iter(lambda: stream.read(BLOCK), b""):
                    digest.update(block)
            cache[path] = digest.hexdigest()
        except OSError:
            cache[path] = "missing"
    return cache[path]


def task_digest(job: TaskJob, cache: dict[Path, str]) -> str | None:
    """The job's task content as one SHA-256 (hex); None for a task file that could not be read."""
    if job.data is None:
        return None
    digest = hashlib.sha256(json.dumps(job.data, sort_keys=True, default=repr).encode())
    for given in task_inputs(job.data, job.source)[1:]:  # the task file itself is its document
        digest.update(f"\0{given.role}\0{given.key}\0{given.relative}\0".encode())
        digest.update(file_digest(given.path, cache).encode())
    return digest.hexdigest()


def toolkit_version() -> str:
    """toppra-contact's installed version (``"unknown"`` in a source tree that is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("toppra-contact")
    except metadata.PackageNotFoundError:
        return "unknown"


def provenance(digest: str | None, options: PlanOptions, version: str) -> dict[str, Any]:
    """What made a result: the task content, the options and the toolkit's version (status and files added later)."""
    return {"task_sha256": digest, "options": asdict(options), "version": version}


def earlier_result(job: TaskJob, folder: Path, wanted: dict[str, Any]) -> PlanResult | None:
    """The job's result from ``folder/NAME.json`` if that records the provenance ``wanted`` and its files exist.

    A result of a bug (status 1) is planned again; a task whose file could not be read too.
    """
    if wanted["task_sha256"] is None:
        return None
    try:
        summary = json.loads((folder / f"{job.name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict):
        return None
    found = summary.pop("provenance", None)
    if not isinstance(found, dict) or any(found.get(k) != v for k, v in wanted.items()):
        return None
    status, files = found.get("status"), found.get("files", [])
    if not isinstance(status, int) or status == EXIT_BUG or not all((folder / f).is_file() for f in files):
        return None
    summary.pop("figures", None)  # the client adds them, with the folder's path, when it writes the result
    if "export" in summary and found["options"].get("export"):  # as the worker returns it: relative to the folder
        summary["export"] = {**summary["export"], "path": export_name(job.name, found["options"]["export"])}
    return PlanResult(job.source, job.name, status, summary, dict(job.values), data=job.data)
