"""Every file a task reads: the task file, its URDF and the meshes that URDF names, its surface meshes, its curves.

Read from the parsed TOML document, before any check of it, with the paths resolved as
:func:`~toppra_contact.task.parse_task` and Pinocchio resolve them (relative to the task
file's folder; a URDF's ``package://PKG/...`` and relative mesh names in the first of
``package_dirs`` that holds them). The URDF's meshes are read only with ``package_dirs``
(without them only the kinematics and dynamics are loaded, :meth:`~toppra_contact.robot.model.Robot.from_urdf`).
A value of the wrong type, or a file that is missing, is left out here: the task's own
checks report it under its key. Robots named by ``example_robot_data`` come from that
package's installation and are not the task's files.

Three uses: the output-clash check of every command (:func:`~toppra_contact.files.check_outputs`),
the files a cluster job ships (:mod:`~toppra_contact.batch.jobs`), and the task-content hash
that ``--resume`` compares (:mod:`~toppra_contact.batch.resume`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .files import Input

#: What each kind of input is, in messages ({task} is the task file, {key} where it names the file).
ROLES = {
    "task": "the task file",
    "urdf": "the URDF {task} reads ({key})",
    "mesh": "a mesh that {urdf} names, which {task} reads ([robot] package_dirs)",
    "surface": "the surface mesh {task} reads ({key})",
    "curve": "the curve {task} reads ({key})",
}
PACKAGE = "package://"
FILE = "file://"


@dataclass(frozen=True)
class TaskInput(Input):
    """One file a task reads, with where the task names it.

    Attributes:
        role: ``"task"``, ``"urdf"``, ``"mesh"`` (named by the URDF), ``"surface"`` or ``"curve"``.
        key: Where the document names it, e.g. ``("path", "curve")`` or
            ``("contact_segment", 1, "surface", "file")``; None for the task file and a URDF's meshes.
        package: For a URDF's mesh, the index in ``package_dirs`` of the folder it was found in
            (None: named by an absolute path or ``file://``).
        relative: For a URDF's mesh found in a package folder, its path inside that folder.
    """

    role: str = "task"
    key: tuple[str | int, ...] | None = None
    package: int | None = None
    relative: str | None = None


def task_inputs(data: dict[str, Any], source: str | Path) -> list[TaskInput]:
    """The files the task ``data`` (parsed from ``source``) reads, the task file first, each once."""
    source = Path(source)
    base = source.parent
    found = [TaskInput(source, ROLES["task"] + f" {source}", "task")]

    def add(role: str, path: Path, key: tuple | None, **extra: Any) -> None:
        where = _key_text(key) if key else ""
        what = ROLES[role].format(task=source, key=where, urdf=extra.pop("urdf", ""))
        if not any(f.path == path for f in found):
            found.append(TaskInput(path, what, role, key, **extra))

    robot = data.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str):
        urdf = base / robot["urdf"]
        add("urdf", urdf, ("robot", "urdf"))
        dirs = robot.get("package_dirs")
        if isinstance(dirs, list) and all(isinstance(d, str) for d in dirs):
            for path, package, relative in urdf_meshes(urdf, [base / d for d in dirs]):
                add("mesh", path, None, package=package, relative=relative, urdf=urdf)
    for key, table in _contact_tables(data):
        surface = table.get("surface")
        if isinstance(surface, dict) and surface.get("kind") == "mesh" and isinstance(surface.get("file"), str):
            add("surface", base / surface["file"], (*key, "surface", "file"))
        if isinstance(table.get("curve"), str):
            add("curve", base / table["curve"], (*key, "curve"))
    return found


def _contact_tables(data: dict[str, Any]) -> list[tuple[tuple, dict[str, Any]]]:
    """(key, table) of where contacts name their files: [path] and [surface], or each [[contact_segment]]."""
    segments = data.get("contact_segment")
    if isinstance(segments, list):
        return [(("contact_segment", k), seg) for k, seg in enumerate(segments) if isinstance(seg, dict)]
    path = data.get("path") if isinstance(data.get("path"), dict) else {}
    tables: list[tuple[tuple, dict[str, Any]]] = [(("path",), path)]
    if isinstance(data.get("surface"), dict):
        tables.append(((), {"surface": data["surface"]}))
    return tables


def _key_text(key: tuple) -> str:
    """``("contact_segment", 1, "curve")`` as the task file's messages write it: ``[[contact_segment]] 2 curve``."""
    if key[0] == "contact_segment":
        return f"[[contact_segment]] {key[1] + 1} " + " ".join(str(k) for k in key[2:])
    return f"[{key[0]}] " + " ".join(str(k) for k in key[1:])


def urdf_meshes(urdf: Path, package_dirs: list[Path]) -> list[tuple[Path, int | None, str | None]]:
    """The mesh files a URDF names that exist, as Pinocchio finds them: (path, package index, path inside it).

    ``package://REST`` and a relative name are looked up as ``DIR/REST`` in each of
    ``package_dirs`` in turn (Pinocchio's order); ``file://PATH`` and an absolute name are
    taken as they are. A URDF that cannot be read, and names found nowhere, give nothing
    here (loading the robot reports them).
    """
    try:
        root = ElementTree.parse(urdf).getroot()
    except (OSError, ElementTree.ParseError):
        return []
    found: list[tuple[Path, int | None, str | None]] = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        if not name:
            continue
        if name.startswith(FILE):
            hit: tuple[Path, int | None, str | None] | None = (Path(name[len(FILE):]), None, None)
        elif not name.startswith(PACKAGE) and Path(name).is_absolute():
            hit = (Path(name), None, None)
        else:
            rest = name[len(PACKAGE):] if name.startswith(PACKAGE) else name
            hit = next(((d / rest, k, rest) for k, d in enumerate(package_dirs) if (d / rest).is_file()), None)
        if hit is not None and hit[0].is_file() and all(hit[0] != f[0] for f in found):
            found.append(hit)
    return found
