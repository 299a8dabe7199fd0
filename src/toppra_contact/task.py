"""Contour tasks read from TOML files (``tomllib``).

A task says which robot, which limits, which surface, which points, which
force, and how finely to solve. Paths in the file are relative to the file.
Every mistake is a :class:`~toppra_contact.exceptions.TaskError` naming the
file and key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import TaskError
from .surfaces import Cylinder, Surface

#: Gridpoint counts accepted by the planner.
MIN_GRIDPOINTS = 10
MAX_GRIDPOINTS = 100_000

# section -> key -> (required, kind); kinds: "vec3", "vec", "number", "int", "str"
SCHEMA: dict[str, dict[str, tuple[bool, str]]] = {
    "robot": {
        "urdf": (False, "str"),
        "example_robot_data": (False, "str"),
        "frame": (True, "str"),
        "tool_offset": (False, "vec3"),
        "q0": (False, "vec"),
    },
    "limits": {"torque": (True, "vec")},
    "surface": {
        "kind": (True, "str"),
        "center": (False, "vec3"),
        "axis": (False, "vec3"),
        "radius": (False, "number"),
    },
    "path": {
        "start": (True, "vec3"),
        "entry": (True, "vec3"),
        "exit": (True, "vec3"),
        "end": (False, "vec3"),
        "approach": (False, "str"),
        "direction": (False, "str"),
    },
    "contact": {"normal_force": (True, "number")},
    "solver": {"gridpoints": (False, "int")},
}
SURFACE_KEYS = {"cylinder": ("center", "axis", "radius")}


@dataclass
class Task:
    """A contour-following task (see ``robots/sigma/case1.toml`` for the file form)."""

    frame: str
    torque_limit: np.ndarray
    surface: Surface
    start: np.ndarray
    entry: np.ndarray
    exit: np.ndarray
    normal_force: float
    urdf: Path | None = None
    example_robot_data: str | None = None
    tool_offset: np.ndarray | None = None
    q0: np.ndarray | None = None
    end: np.ndarray | None = None
    approach: str = "line"
    direction: str = "ccw"
    gridpoints: int = 1000
    source: Path | None = field(default=None, compare=False)

    def load_robot(self):
        """The task's :class:`~toppra_contact.robot.Robot`."""
        from .robot import Robot

        if self.urdf is not None:
            return Robot.from_urdf(self.urdf, self.frame, self.tool_offset)
        return Robot.from_example_robot_data(self.example_robot_data, self.frame, self.tool_offset)


def _value(where: str, value: Any, kind: str) -> Any:
    def finite(x: Any) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise TaskError(f"{where}: expected a number, got {x!r}")
        if not math.isfinite(x):
            raise TaskError(f"{where}: {x!r} is not a finite number")
        return float(x)

    if kind == "str":
        if not isinstance(value, str):
            raise TaskError(f"{where}: expected a string, got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise TaskError(f"{where}: expected an integer, got {value!r}")
        return value
    if kind == "number":
        return finite(value)
    if not isinstance(value, list):
        raise TaskError(f"{where}: expected a list of numbers, got {value!r}")
    vec = np.array([finite(x) for x in value])
    if kind == "vec3" and vec.shape != (3,):
        raise TaskError(f"{where}: expected 3 numbers [x, y, z], got {len(value)}")
    return vec


def parse_task(data: dict[str, Any], source: Path | None = None) -> Task:
    """Build a :class:`Task` from a parsed TOML document."""
    name = str(source) if source is not None else "task"
    base = source.parent if source is not None else Path.cwd()
    unknown = set(data) - set(SCHEMA)
    if unknown:
        raise TaskError(f"{name}: unknown section(s) {sorted(unknown)}; known: {sorted(SCHEMA)}")
    values: dict[str, dict[str, Any]] = {}
    for section, keys in SCHEMA.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise TaskError(f"{name}: [{section}] must be a table")
        if section not in data and any(req for req, _ in keys.values()):
            raise TaskError(f"{name}: missing section [{section}]")
        extra = set(table) - set(keys)
        if extra:
            raise TaskError(f"{name}: unknown key(s) {sorted(extra)} in [{section}]; known: {sorted(keys)}")
        values[section] = {}
        for key, (required, kind) in keys.items():
            if key not in table:
                if required:
                    raise TaskError(f"{name}: missing key '{key}' in [{section}]")
                continue
            values[section][key] = _value(f"{name}: [{section}] {key}", table[key], kind)

    robot = values["robot"]
    if ("urdf" in robot) == ("example_robot_data" in robot):
        raise TaskError(f"{name}: [robot] needs exactly one of 'urdf' or 'example_robot_data'")
    kind = values["surface"]["kind"]
    if kind not in SURFACE_KEYS:
        raise TaskError(f"{name}: [surface] kind '{kind}' is unknown; known: {sorted(SURFACE_KEYS)}")
    for key in SURFACE_KEYS[kind]:
        if key not in values["surface"]:
            raise TaskError(f"{name}: missing key '{key}' in [surface] (needed by kind = '{kind}')")
    surf = values["surface"]
    from .exceptions import GeometryError

    try:
        surface = Cylinder(surf["center"], surf["axis"], surf["radius"])
    except GeometryError as exc:
        raise TaskError(f"{name}: [surface] {exc}") from None

    torque = values["limits"]["torque"]
    if not np.all(torque > 0.0):
        raise TaskError(f"{name}: [limits] torque must be positive for every joint, got {torque.tolist()}")
    force = values["contact"]["normal_force"]
    if force < 0.0:
        raise TaskError(
            f"{name}: [contact] normal_force = {force} is negative; the surface can only push (lambda >= 0, eq. 2.5)"
        )
    gridpoints = values["solver"].get("gridpoints", 1000)
    check_gridpoints(gridpoints, f"{name}: [solver] gridpoints")
    path = values["path"]
    for key, allowed in (("approach", ("line", "quadratic")), ("direction", ("ccw", "cw"))):
        if key in path and path[key] not in allowed:
            raise TaskError(f"{name}: [path] {key} = '{path[key]}' is unknown; known: {list(allowed)}")
    urdf = robot.get("urdf")
    return Task(
        frame=robot["frame"],
        torque_limit=torque,
        surface=surface,
        start=path["start"],
        entry=path["entry"],
        exit=path["exit"],
        end=path.get("end"),
        approach=path.get("approach", "line"),
        direction=path.get("direction", "ccw"),
        normal_force=force,
        urdf=(base / urdf) if urdf is not None else None,
        example_robot_data=robot.get("example_robot_data"),
        tool_offset=robot.get("tool_offset"),
        q0=robot.get("q0"),
        gridpoints=gridpoints,
        source=source,
    )


def check_gridpoints(n: int, where: str = "gridpoints") -> None:
    """Raise a TaskError unless MIN_GRIDPOINTS <= n <= MAX_GRIDPOINTS."""
    if not MIN_GRIDPOINTS <= n <= MAX_GRIDPOINTS:
        raise TaskError(f"{where} = {n} is out of range: use {MIN_GRIDPOINTS} to {MAX_GRIDPOINTS}")


def load_task(path: str | Path) -> Task:
    """Read a task from a TOML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise TaskError(f"cannot read task file {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TaskError(f"{path}: not valid TOML: {exc}") from None
    return parse_task(data, path)
