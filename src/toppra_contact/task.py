"""Contour tasks read from TOML files (``tomllib``).

A task says which robot, which limits, which surface, which points, which
force, and how finely to solve. Paths in the file are relative to the file.
Every mistake is a :class:`~toppra_contact.exceptions.TaskError` naming the
file and key.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .exceptions import GeometryError, TaskError
from .constraints.forces import MAX_FRICTION, ForceBand, ForceTable, NormalForce
from .constraints.limits import URDF
from .constraints.margin import Margin
from .constraints.presets import preset as preset_named
from .constraints.presets import presets
from .constraints.process import ToolSpeed, Touchdown
from .geometry.fitted import check_corner_radius, check_points
from .geometry.orientation import MAX_TILT, ORIENTATIONS
from .geometry.path import APPROACHES
from .geometry.mesh import MeshSurface
from .geometry.surfaces import Cylinder, Plane, Sphere, Surface

#: Surface kinds of the task file: kind -> class.
SURFACES: dict[str, type[Surface]] = {"cylinder": Cylinder, "plane": Plane, "sphere": Sphere, "mesh": MeshSurface}

#: Gridpoint counts accepted by the planner: every count in between is tested on both
#: paper cases (tests/test_gridpoints.py). Beyond 50000, toppra's fixed margin of 1e-8 on
#: sd^2 per grid step costs more time than the finer grid gains.
MIN_GRIDPOINTS = 10
MAX_GRIDPOINTS = 50_000

#: Slowest process speed (m/s) a task may give, ``tool_speed`` and ``touchdown.speed``: 1 µm/s. At 1e-8 m/s
#: the UR5 wipe's plan fails (toppra's fixed tolerances on sd^2 no longer resolve it) and the failure
#: reads as the torque limits'; 1e-7 m/s still plans (1.2e7 s); feed rates of real tools are 1e-4 m/s and up.
MIN_PROCESS_SPEED = 1e-6

#: Largest coordinate or length (m) a task may give. The free-space check allows
#: FREE_DEPTH_TOLERANCE = 1e-12 m of depth for rounding, which is about 1e-16 of the
#: coordinates: beyond a kilometre it would no longer cover it (and near 1e154 m the
#: squares in phi overflow).
MAX_COORDINATE = 1e3
#: Largest magnitude (degrees) of a ``tool_rotation`` angle: one turn, every rotation within it.
MAX_TOOL_ANGLE = 360.0

#: ``corners``: what a fitted curve does at a corner of its points, the default first: stop there holding
#: the force (Theorem 4.1), or round it with a fillet of ``corner_radius``.
CORNERS = ("stop", "round")
#: The header lines a curve file may start with, by its number of columns.
CURVE_HEADERS = {3: ["x", "y", "z"], 6: ["x", "y", "z", "nx", "ny", "nz"]}
#: ``friction`` when a contact gives none: the paper's frictionless surface (A2).
DEFAULT_FRICTION = 0.0

#: Where a contact curve lies, in [path] and in each [[contact_segment]]: entry and exit (the surface's
#: own curve between them), or points to fit it through (curve, waypoints), and what it does at corners.
CURVE_KEYS: dict[str, tuple[bool, str]] = {
    "entry": (False, "position"),
    "exit": (False, "position"),
    "curve": (False, "str"),
    "waypoints": (False, "points"),
    "corners": (False, "str"),
    "corner_radius": (False, "length"),
}
# section -> key -> (required, kind); kinds: "vec3" (a direction), "position" (a point or offset in m),
# "length" (m), "vec", "number", "int", "str", "force", "table", "bool", "strlist", "limit" (a list of
# numbers or the string "urdf"), "speed" (m/s: a number or a table {contact, free}), "margin" (a number
# or a table by limit kind, constraints/margin.py), "rpy" (3 angles in degrees: roll, pitch, yaw)
SCHEMA: dict[str, dict[str, tuple[bool, str]]] = {
    "robot": {
        "urdf": (False, "str"),
        "example_robot_data": (False, "str"),
        "frame": (True, "str"),
        "tool_offset": (False, "position"),
        "tool_rotation": (False, "rpy"),
        "q0": (False, "vec"),
        "package_dirs": (False, "strlist"),
    },
    "limits": {
        "preset": (False, "str"),
        "torque": (False, "limit"),  # required without a preset (REQUIRED_WITHOUT)
        "velocity": (False, "limit"),
        "acceleration": (False, "vec"),
        "jerk": (False, "vec"),
        "torque_rate": (False, "vec"),
        "tool_speed": (False, "speed"),
        "touchdown": (False, "table"),
        "margin": (False, "margin"),
    },
    "surface": {
        "kind": (True, "str"),
        "center": (False, "position"),
        "axis": (False, "vec3"),
        "radius": (False, "length"),
        "point": (False, "position"),
        "normal": (False, "vec3"),
        "inside": (False, "bool"),
        "file": (False, "str"),
        "mesh_tolerance": (False, "length"),
    },
    "path": {
        "start": (True, "position"),
        **CURVE_KEYS,
        "end": (False, "position"),
        "approach": (False, "str"),
        "direction": (False, "str"),
        "orientation": (False, "str"),
        "tilt": (False, "vec"),
    },
    "contact": {"normal_force": (True, "force"), "friction": (False, "number"), "ramp": (False, "length")},
    "solver": {"gridpoints": (False, "int")},
}
#: Keys required unless another key gives them: (section, key) -> that key. A preset gives the torque limits.
REQUIRED_WITHOUT = {("limits", "torque"): "preset"}
#: Per-joint limits of [limits], in the order of the docs; those a preset can give (constraints/presets.py).
JOINT_LIMIT_KEYS = ("torque", "velocity", "acceleration", "jerk", "torque_rate")
# kind -> keys passed to its class in order (required), then optional keyword keys
SURFACE_KEYS = {
    "cylinder": ("center", "axis", "radius"),
    "plane": ("point", "normal"),
    "sphere": ("center", "radius"),
    "mesh": ("file",),
}
SURFACE_OPTIONAL = {"cylinder": (), "plane": (), "sphere": ("inside",), "mesh": ("mesh_tolerance",)}
#: Keys of each ``[[contact_segment]]`` of a task with several contacts, visited in order.
CONTACT_SEGMENT: dict[str, tuple[bool, str]] = {
    "surface": (True, "table"),
    **CURVE_KEYS,
    "direction": (False, "str"),
    "normal_force": (True, "force"),
    "friction": (False, "number"),
    "ramp": (False, "length"),
}
#: What [[contact_segment]] entries replace: these sections, and these keys of [path].
SINGLE_CONTACT_SECTIONS = ("surface", "contact")
SINGLE_CONTACT_PATH_KEYS = ("entry", "exit", "direction", "curve", "waypoints", "corners", "corner_radius")


@dataclass
class ContactSegment:
    """One contact piece of a task: the surface, where it is touched and left, which way, what force.

    Attributes:
        normal_force: A :class:`~toppra_contact.constraints.forces.ForceTable` (requested) or a
            :class:`~toppra_contact.constraints.forces.ForceBand` (chosen by the planner).
        friction: Coulomb coefficient mu >= 0 (0: the paper's frictionless surface, A2).
        ramp: Arc length (m) over which the force rises from 0 after entry and falls to 0
            before exit; 0: none, the force steps.
    """

    surface: Surface
    entry: np.ndarray
    exit: np.ndarray
    normal_force: NormalForce
    direction: str | None = None  # None: the surface's default (Surface.directions)
    friction: float = DEFAULT_FRICTION
    points: np.ndarray | None = None  # (N, 3): a curve fitted through them (curve, waypoints); entry, exit the ends
    normals: np.ndarray | None = None  # (N, 3) unit, into free space: a curve file's last three columns
    corner_radius: float | None = None  # None: stop at the points' corners (corners = "stop"); r: fillets
    ramp: float = 0.0


@dataclass
class Task:
    """A contour-following task (see ``robots/sigma/case1.toml`` for the file form).

    ``contacts`` are visited in order; a file with [surface], [path] entry/exit
    and [contact] has one. ``surface``, ``entry``, ``direction`` and
    ``normal_force`` are the first contact's, ``exit`` the last one's.
    """

    frame: str
    torque_limit: np.ndarray | str
    start: np.ndarray
    contacts: list[ContactSegment]
    urdf: Path | None = None
    example_robot_data: str | None = None
    tool_offset: np.ndarray | None = None
    tool_rotation: np.ndarray | None = None  # (roll, pitch, yaw), radians (the file gives degrees): a URDF <origin rpy>
    q0: np.ndarray | None = None
    end: np.ndarray | None = None
    approach: str = APPROACHES[0]
    gridpoints: int | None = None  # None: the planner's default count and placement
    source: Path | None = field(default=None, compare=False)
    velocity_limit: np.ndarray | str | None = None
    acceleration_limit: np.ndarray | None = None
    jerk_limit: np.ndarray | None = None  # rad/s^3 (m/s^3)
    torque_rate_limit: np.ndarray | None = None  # N m/s (N/s)
    # [limits] preset: its limits are in the fields above where the file gives none; it also says
    # whether the robot adds gravity itself (constraints/presets.py), and is checked against the robot
    preset: str | None = None
    orientation: str | None = None
    tilt: tuple[float, float] | None = None  # (lead, side), radians (the file gives degrees)
    package_dirs: list[Path] | None = None
    tool_speed: ToolSpeed | None = None  # the feed rate (m/s), by piece
    touchdown: Touchdown | None = None  # the guarded approach
    margin: Margin | None = None  # the fraction of each real limit the plan may use (None: all of it)

    @property
    def surface(self) -> Surface:
        return self.contacts[0].surface

    @property
    def entry(self) -> np.ndarray:
        return self.contacts[0].entry

    @property
    def exit(self) -> np.ndarray:
        return self.contacts[-1].exit

    @property
    def direction(self) -> str | None:
        return self.contacts[0].direction

    @property
    def normal_force(self) -> NormalForce:
        return self.contacts[0].normal_force

    def load_robot(self):
        """The task's :class:`~toppra_contact.robot.model.Robot`."""
        from .robot.model import Robot

        if self.urdf is not None:
            return Robot.from_urdf(
                self.urdf, self.frame, self.tool_offset, self.package_dirs, tool_rotation=self.tool_rotation
            )
        return Robot.from_example_robot_data(
            self.example_robot_data, self.frame, self.tool_offset, tool_rotation=self.tool_rotation
        )


def _value(where: str, value: Any, kind: str) -> Any:
    def finite(x: Any) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise TaskError(f"{where}: expected a number, got {x!r}")
        try:
            number = float(x)
        except OverflowError:  # an integer beyond the largest float
            raise TaskError(f"{where}: an integer of {x.bit_length()} bits is beyond the largest float: give a finite number") from None
        if not math.isfinite(number):
            raise TaskError(f"{where}: {x!r} is not a finite number")
        return number

    def metres(x: float) -> float:
        if abs(x) > MAX_COORDINATE:
            raise TaskError(
                f"{where}: {x:g} m is beyond the {MAX_COORDINATE:g} m this planner handles "
                "(its free-space check needs positions rounded finer than 1e-12 m): give metres, within that"
            )
        return x

    if kind == "str":
        if not isinstance(value, str):
            raise TaskError(f"{where}: expected a string, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise TaskError(f"{where}: expected true or false, got {value!r}")
        return value
    if kind == "points":
        if not isinstance(value, list) or not all(isinstance(x, list) for x in value):
            raise TaskError(f"{where}: expected a list of points [[x, y, z], ...], got {value!r}")
        return np.array([_value(f"{where}[{k}]", x, "position") for k, x in enumerate(value)]).reshape(-1, 3)
    if kind == "strlist":
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise TaskError(f"{where}: expected a list of strings, got {value!r}")
        return value
    if kind == "limit" and isinstance(value, str):
        if value != URDF:
            raise TaskError(f"{where}: expected a list of numbers or \"{URDF}\", got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise TaskError(f"{where}: expected an integer, got {value!r}")
        return value
    if kind == "number":
        return finite(value)
    if kind == "length":
        return metres(finite(value))
    if kind == "speed":
        if isinstance(value, dict):
            if not value or set(value) - {"contact", "free"}:
                raise TaskError(f"{where}: a speed by piece is {{contact = ..., free = ...}} (either or both), got keys {sorted(value)}")
            return {key: finite(x) for key, x in value.items()}
        return finite(value)
    if kind == "margin":
        return Margin.read(where, value)
    if kind == "force":
        return _force(where, value)
    if kind == "table":
        if not isinstance(value, dict):
            raise TaskError(f"{where}: expected a table, got {value!r}")
        return value
    if not isinstance(value, list):
        raise TaskError(f"{where}: expected a list of numbers, got {value!r}")
    vec = np.array([finite(x) for x in value])
    if kind in ("vec3", "position") and vec.shape != (3,):
        raise TaskError(f"{where}: expected 3 numbers [x, y, z], got {len(value)}")
    if kind == "rpy":
        if vec.shape != (3,):
            raise TaskError(
                f"{where}: expected 3 angles [roll, pitch, yaw] in degrees, got {len(value)}: give the contact frame's "
                "rotation in the frame's axes, as a URDF <origin rpy> but in degrees, e.g. [0, 90, 0]"
            )
        for x in vec:
            if abs(x) > MAX_TOOL_ANGLE:
                raise TaskError(
                    f"{where}: {x:.15g} degrees is beyond {MAX_TOOL_ANGLE:g}: give roll, pitch and yaw in degrees, "
                    f"each within {MAX_TOOL_ANGLE:g}"
                )
    if kind == "position":
        vec = np.array([metres(x) for x in vec])
    return vec


def _force(where: str, value: Any, band: bool = True) -> NormalForce:
    """A normal force: newtons, a table [[fraction, newtons], ...], or {min = ..., max = ...}."""
    if isinstance(value, dict) and band:
        if set(value) != {"min", "max"}:
            raise TaskError(f"{where}: a force band is {{min = ..., max = ...}}, got keys {sorted(value)}")
        lower = _force(f"{where}.min", value["min"], band=False)
        upper = _force(f"{where}.max", value["max"], band=False)
        return _checked(where, lambda: ForceBand(lower, upper))
    if isinstance(value, list):
        pairs = []
        for item in value:
            if not (isinstance(item, list) and len(item) == 2):
                raise TaskError(f"{where}: a force table is a list of [fraction, newtons] pairs, got {item!r}")
            pairs.append([_value(where, x, "number") for x in item])
        fractions, newtons = np.array(pairs, dtype=float).reshape(-1, 2).T
        return _checked(where, lambda: ForceTable(fractions, newtons))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        shapes = "newtons, a table [[fraction, newtons], ...]" + (" or {min = ..., max = ...}" if band else "")
        raise TaskError(f"{where}: expected {shapes}, got {value!r}")
    newtons = _value(where, value, "number")
    if newtons < 0.0:
        raise TaskError(f"{where} = {newtons} is negative; the surface can only push (lambda >= 0, eq. 2.5)")
    return ForceTable.constant(newtons)


def _checked(where: str, build):
    """Call ``build``, naming ``where`` in its TaskError."""
    try:
        return build()
    except TaskError as exc:
        raise TaskError(f"{where}: {exc}") from None


def _read_table(where: str, table: Any, keys: dict[str, tuple[bool, str]]) -> dict[str, Any]:
    """Check a table's keys against ``keys`` and convert its values."""
    if not isinstance(table, dict):
        raise TaskError(f"{where} must be a table")
    extra = set(table) - set(keys)
    if extra:
        raise TaskError(f"{where}: unknown key(s) {sorted(extra)}; known: {sorted(keys)}")
    values: dict[str, Any] = {}
    for key, (required, kind) in keys.items():
        if key not in table:
            if required:
                raise TaskError(f"{where}: missing key '{key}': add it")
            continue
        values[key] = _value(f"{where} {key}", table[key], kind)
    return values


def _surface(where: str, surf: dict[str, Any], base: Path) -> Surface:
    """The surface described by a validated [surface] table."""
    kind = surf["kind"]
    if kind not in SURFACE_KEYS:
        raise TaskError(f"{where} kind '{kind}' is unknown; known: {sorted(SURFACE_KEYS)}")
    for key in SURFACE_KEYS[kind]:
        if key not in surf:
            raise TaskError(f"{where}: missing key '{key}' (needed by kind = '{kind}')")
    unused = set(surf) - {"kind", *SURFACE_KEYS[kind], *SURFACE_OPTIONAL[kind]}
    if unused:
        raise TaskError(f"{where}: key(s) {sorted(unused)} do not apply to kind = '{kind}'")
    optional = {key: surf[key] for key in SURFACE_OPTIONAL[kind] if key in surf}
    if kind == "mesh":
        given = surf["file"]
        surf = surf | {"file": base / given}
        optional = {"tolerance": optional["mesh_tolerance"]} if optional else {}
        if surf["file"].is_dir():
            raise TaskError(
                f"{where} file = {given!r}: {surf['file']} is a folder, not a mesh file: give an STL, OBJ or PLY path "
                "relative to the task file"
            )
        if not surf["file"].is_file():
            raise TaskError(f"{where} file: no mesh file {surf['file'].name} next to the task: give an STL, OBJ or PLY path relative to the task file")
    try:
        return SURFACES[kind](*(surf[key] for key in SURFACE_KEYS[kind]), **optional)
    except GeometryError as exc:
        raise TaskError(f"{where}: {exc}") from None


def _direction(where: str, table: dict[str, Any], surface: Surface) -> str | None:
    """The given direction (None: the surface's default), one the surface knows."""
    direction = table.get("direction")
    if direction is not None and direction not in surface.directions:
        kind = type(surface).__name__.lower()
        known = f"known for {kind}: {list(surface.directions)}" if surface.directions else (
            f"a {kind} has a unique contact curve and takes no direction: remove it"
        )
        raise TaskError(f"{where} direction = '{direction}' is unknown; {known}")
    return direction


#: Lines parsed at once by NumPy (a curve file's progress bar moves by this much).
CURVE_CHUNK = 50_000
#: A progress bar on stderr (a terminal only) when reading a curve file takes longer than this (s).
READ_PROGRESS_DELAY = 2.0


class CurveRows:
    """The names of a curve file's rows for messages, ``"stroke.csv line 4"``, made when asked (a file may have millions)."""

    def __init__(self, name: str, numbers: Sequence[int]) -> None:
        self.name, self.numbers = name, numbers

    def __len__(self) -> int:
        return len(self.numbers)

    def __getitem__(self, k: int) -> str:
        return f"{self.name} line {self.numbers[k]}"


def read_curve(path: Path) -> tuple[np.ndarray, np.ndarray | None, CurveRows]:
    """Points (N, 3), normals (N, 3) or None, and each row's name, from a CAM curve file.

    One point a line, ``x, y, z`` or ``x, y, z, nx, ny, nz`` separated by commas
    (metres; normals unit, into free space); a first line ``x,y,z`` or
    ``x,y,z,nx,ny,nz`` is a header; blank lines are skipped. Parsed by NumPy in
    chunks of :data:`CURVE_CHUNK` lines (a chunk it refuses is read line by line, for
    the message), with a progress bar on a terminal's stderr after
    :data:`READ_PROGRESS_DELAY` s: time and memory linear in the rows.
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TaskError(f"cannot read the curve file {path.name}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:  # the line, not a byte offset: where to look in the file
        line = data.count(b"\n", 0, exc.start) + 1
        raise TaskError(
            f"cannot read the curve file {path.name}: line {line} is not UTF-8 text (byte {exc.start}); give a CSV "
            "file of numbers, x, y, z[, nx, ny, nz] a line"
        ) from None
    lines = text.splitlines()
    width = None
    first = [c.strip().lower() for c in lines[0].split(",")] if lines else []
    start = 1 if first in (CURVE_HEADERS[3], CURVE_HEADERS[6]) else 0
    if start:
        width = len(first)
    body, numbers = lines[start:], range(start + 1, len(lines) + 1)  # without blank lines, row k is on line start + 1 + k
    if re.search(r"^\s*$", text.rstrip(), re.MULTILINE):  # a blank line (found at C speed): the rows' own numbers
        numbers = [k for k, line in enumerate(lines[start:], start + 1) if line.strip()]
        body = [lines[k - 1] for k in numbers]
    rows = CurveRows(path.name, numbers)
    blocks = []
    with _reading(path, len(body)) as progress:
        for at in range(0, len(body), CURVE_CHUNK):
            block = _parse_rows(body[at : at + CURVE_CHUNK], numbers[at : at + CURVE_CHUNK], path.name, width)
            width = block.shape[1]
            blocks.append(block)
            progress(len(block))
    data = np.concatenate(blocks) if blocks else np.zeros((0, width or 3))
    bad = ~np.isfinite(data).all(axis=1)
    far = np.zeros(len(data), bool)
    far[~bad] = np.max(np.abs(data[~bad, :3]), axis=1) > MAX_COORDINATE
    for k in np.flatnonzero(bad | far)[:1]:
        if bad[k]:
            raise TaskError(f"{rows[k]}: {body[k].strip()!r} has a value that is not a finite number")
        raise TaskError(f"{rows[k]}: a coordinate is beyond {MAX_COORDINATE:g} m: give metres")
    return data[:, :3], (data[:, 3:] if width == 6 else None), rows


def _parse_rows(lines: list[str], numbers: Sequence[int], name: str, width: int | None) -> np.ndarray:
    """Rows of numbers (M, 3 or 6) from non-blank lines: NumPy's parser, or line by line where it refuses them."""
    try:
        block = np.loadtxt(lines, delimiter=",", comments=None, dtype=float, ndmin=2)
        if block.shape[1] in (3, 6) and (width is None or block.shape[1] == width):
            return block
    except ValueError:
        pass
    out = []
    for number, line in zip(numbers, lines):  # the first line it refuses, in plan's own words
        cells = [c.strip() for c in line.split(",")]
        where = f"{name} line {number}"
        if len(cells) not in (3, 6) or (width is not None and len(cells) != width):
            raise TaskError(
                f"{where}: {len(cells)} columns; a curve file has x, y, z or x, y, z, nx, ny, nz on every line"
            )
        width = len(cells)
        try:
            out.append([float(c) for c in cells])
        except ValueError:
            raise TaskError(f"{where}: {line.strip()!r} is not {width} numbers separated by commas") from None
    return np.array(out, dtype=float).reshape(-1, width)


@contextmanager
def _reading(path: Path, total: int):
    """A progress callback (rows read); a bar on stderr if reading takes over READ_PROGRESS_DELAY s on a terminal."""
    if total <= CURVE_CHUNK:  # a single chunk: no bar to move
        yield lambda n: None
        return
    from tqdm import tqdm

    with tqdm(total=total, unit=" rows", desc=f"reading {path.name}", delay=READ_PROGRESS_DELAY, leave=False,
              file=sys.stderr, disable=not sys.stderr.isatty()) as bar:
        yield bar.update


def _points(where: str, values: dict[str, Any], surface: Surface, base: Path):
    """(entry, exit, points, normals, corner_radius) of a contact: given, or the ends of a curve fitted through points."""
    given = [key for key in ("curve", "waypoints") if key in values]
    if not given:
        for key in ("corners", "corner_radius"):
            if key in values:
                raise TaskError(f"{where}: {key} applies to a curve fitted through points (curve or waypoints): remove it")
        for key in ("entry", "exit"):
            if key not in values:
                raise TaskError(f"{where}: missing key '{key}': add it, or give the contact curve's points (curve or waypoints)")
        return values["entry"], values["exit"], None, None, None
    if len(given) > 1:
        raise TaskError(f"{where}: both curve and waypoints are given: give one")
    clash = [key for key in ("entry", "exit", "direction") if key in values]
    if clash:
        raise TaskError(
            f"{where}: {', '.join(clash)} do not apply with {given[0]} (its first point is the entry, its last the "
            "exit, and the fit fixes the way between): remove them"
        )
    if given[0] == "curve":
        curve = base / values["curve"]
        if curve.is_dir():
            raise TaskError(
                f"{where} curve = {values['curve']!r}: {curve} is a folder, not a curve file: give the path of the CSV "
                "file (x, y, z[, nx, ny, nz] a line) relative to the task file"
            )
        points, normals, rows = read_curve(curve)
        where = f"{where} curve"
    else:
        points, normals = values["waypoints"], None
        rows = [f"waypoints[{k}]" for k in range(len(points))]
        where = f"{where} waypoints"
    faceted = getattr(surface, "faceted", False)
    if faceted and normals is None:
        # waypoints hold points only: on a mesh the curve must come from a file that has the normals
        given = ("give the curve as a file, curve = \"NAME.csv\", with x, y, z, nx, ny, nz on every line"
                 if "waypoints" in values else "give x, y, z, nx, ny, nz on every line")
        raise TaskError(f"{where}: a curve on a mesh needs its normals (the facets' normals are not smooth): {given}")
    corners = values.get("corners", CORNERS[1] if "corner_radius" in values else CORNERS[0])
    if corners not in CORNERS:
        raise TaskError(f"{where.rsplit(' ', 1)[0]} corners = '{corners}' is unknown; known: {list(CORNERS)}")
    radius = values.get("corner_radius")
    if (corners == "round") != (radius is not None):
        fix = "give corner_radius = r (m) to round them" if radius is None else "remove corners = 'stop' to round them"
        raise TaskError(f"{where.rsplit(' ', 1)[0]}: corners = '{corners}' and corner_radius disagree: {fix}")
    # the path makes these checks of points given in Python too (geometry/path.py); here on reading, rows named
    try:
        radius = check_corner_radius(radius)
    except GeometryError as exc:
        raise TaskError(f"{where.rsplit(' ', 1)[0]} {exc}") from None
    try:
        points = check_points(points, normals, rows, surface, corners=True)
    except GeometryError as exc:
        raise TaskError(f"{where}: {exc}") from None
    return points[0], points[-1], points, normals, radius


def _contact(
    where: str, values: dict[str, Any], surface: Surface, placed: tuple, direction: str | None
) -> ContactSegment:
    """A contact segment from its validated values (normal_force, friction) and (entry, exit, points, normals)."""
    entry, exit, points, normals, radius = placed
    friction = values.get("friction", DEFAULT_FRICTION)
    if friction < 0.0:
        raise TaskError(f"{where} friction = {friction} is negative: a Coulomb coefficient is >= 0")
    if friction > MAX_FRICTION:
        raise TaskError(
            f"{where} friction = {friction:g} is beyond {MAX_FRICTION:g}: Coulomb coefficients of real "
            "contacts are below about 2; give mu, not an angle or a percentage"
        )
    ramp = values.get("ramp", 0.0)
    if ramp < 0.0:
        raise TaskError(f"{where} ramp = {ramp:g} m is negative: give the arc length (m) of the force's rise, or 0 for none")
    return ContactSegment(surface, entry, exit, values["normal_force"], direction, friction, points, normals, radius, ramp)


def parse_task(data: dict[str, Any], source: str | Path | None = None) -> Task:
    """Build a :class:`Task` from a parsed TOML document; paths in it are relative to ``source``'s folder."""
    if not isinstance(data, dict):  # TOML text given for its document would read as unknown sections
        raise TaskError(
            f"parse_task takes a parsed TOML document (a dict, tomllib.loads(text)), got {type(data).__name__}"
            + ("; for a file, load_task(path)" if isinstance(data, (str, bytes)) else "")
        )
    source = None if source is None else Path(source)
    name = str(source) if source is not None else "task"
    base = source.parent if source is not None else Path.cwd()
    values, segments = _sections(name, data)
    robot = values["robot"]
    if ("urdf" in robot) == ("example_robot_data" in robot):
        raise TaskError(f"{name}: [robot] needs exactly one of 'urdf' or 'example_robot_data'")
    path = values["path"]
    contacts = _contacts(name, values, segments, base)
    limits = _limits(name, values["limits"])
    tool_speed = _tool_speed(f"{name}: [limits] tool_speed", limits.get("tool_speed"))
    touchdown = _touchdown(f"{name}: [limits] touchdown", limits.get("touchdown"))
    gridpoints = values["solver"].get("gridpoints")
    if gridpoints is not None:
        check_gridpoints(gridpoints, f"{name}: [solver] gridpoints")
    for key, allowed in (("approach", APPROACHES), ("orientation", ORIENTATIONS)):
        if key in path and path[key] not in allowed:
            raise TaskError(f"{name}: [path] {key} = '{path[key]}' is unknown; known: {list(allowed)}")
    tilt = _tilt(f"{name}: [path]", path)
    urdf = robot.get("urdf")
    return Task(
        frame=robot["frame"],
        torque_limit=limits["torque"],
        start=path["start"],
        contacts=contacts,
        end=path.get("end"),
        approach=path.get("approach", APPROACHES[0]),
        urdf=(base / urdf) if urdf is not None else None,
        example_robot_data=robot.get("example_robot_data"),
        tool_offset=robot.get("tool_offset"),
        tool_rotation=np.radians(robot["tool_rotation"]) if "tool_rotation" in robot else None,
        q0=robot.get("q0"),
        package_dirs=[base / d for d in robot["package_dirs"]] if "package_dirs" in robot else None,
        velocity_limit=limits.get("velocity"),
        acceleration_limit=limits.get("acceleration"),
        jerk_limit=limits.get("jerk"),
        torque_rate_limit=limits.get("torque_rate"),
        preset=limits.get("preset"),
        orientation=path.get("orientation"),
        tilt=tilt,
        gridpoints=gridpoints,
        source=source,
        tool_speed=tool_speed,
        touchdown=touchdown,
        margin=limits.get("margin"),
    )


def _sections(name: str, data: dict[str, Any]) -> tuple[dict[str, dict[str, Any]], list | None]:
    """Each section's table read by the schema (one contact's, or that of several [[contact_segment]]),
    and the [[contact_segment]] tables if given."""
    unknown = set(data) - set(SCHEMA) - {"contact_segment"}
    if unknown:
        raise TaskError(f"{name}: unknown section(s) {sorted(unknown)}; known: {sorted(SCHEMA) + ['contact_segment']}")
    schema = SCHEMA
    segments = data.get("contact_segment")
    if segments is not None:
        # several contacts: each [[contact_segment]] holds what [surface], [contact] and
        # [path] entry/exit/direction hold for one
        if not isinstance(segments, list) or not segments or not all(isinstance(x, dict) for x in segments):
            raise TaskError(f"{name}: contact_segment must be an array of tables, [[contact_segment]]")
        given = [f"[{s}]" for s in SINGLE_CONTACT_SECTIONS if s in data]
        given += [f"[path] {k}" for k in SINGLE_CONTACT_PATH_KEYS if k in data.get("path", {})]
        if given:
            raise TaskError(
                f"{name}: {', '.join(given)} cannot be combined with [[contact_segment]]: "
                "give each contact's surface, entry, exit, direction and force in its [[contact_segment]]"
            )
        schema = {s: keys for s, keys in SCHEMA.items() if s not in SINGLE_CONTACT_SECTIONS}
        schema["path"] = {k: v for k, v in SCHEMA["path"].items() if k not in SINGLE_CONTACT_PATH_KEYS}
    values: dict[str, dict[str, Any]] = {}
    for section, keys in schema.items():
        if section not in data and (any(req for req, _ in keys.values()) or any(s == section for s, _ in REQUIRED_WITHOUT)):
            raise TaskError(f"{name}: missing section [{section}]: add it")
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise TaskError(f"{name}: [{section}] must be a table")
        values[section] = _read_table(f"{name}: [{section}]", table, keys)
    return values, segments


def _contacts(
    name: str, values: dict[str, dict[str, Any]], segments: list | None, base: Path
) -> list[ContactSegment]:
    """The contact segments: the single [surface]/[contact]/[path] one, or one a [[contact_segment]]."""
    path = values["path"]
    if segments is None:
        surface = _surface(f"{name}: [surface]", values["surface"], base)
        direction = _direction(f"{name}: [path]", path, surface)
        placed = _points(f"{name}: [path]", path, surface, base)
        contacts = [_contact(f"{name}: [contact]", values["contact"], surface, placed, direction)]
    else:
        contacts = []
        for k, table in enumerate(segments):
            where = f"{name}: [[contact_segment]] {k + 1}"
            seg = _read_table(where, table, CONTACT_SEGMENT)
            surface = _surface(f"{where} surface", _read_table(f"{where} surface", seg["surface"], SCHEMA["surface"]), base)
            direction = _direction(where, seg, surface)
            contacts.append(_contact(where, seg, surface, _points(where, seg, surface, base), direction))
    return contacts


def _limits(name: str, limits: dict[str, Any]) -> dict[str, Any]:
    """``[limits]`` checked (every joint's bound positive), over a real arm's published ``preset`` if named."""
    for key in JOINT_LIMIT_KEYS:
        limit = limits.get(key)
        if isinstance(limit, np.ndarray) and not np.all(limit > 0.0):
            unbounded = "" if key == "torque" else " (or remove the key: no bound)"
            raise TaskError(
                f"{name}: [limits] {key} must be positive for every joint, got {limit.tolist()}: "
                f"give each joint a bound > 0{unbounded}"
            )
    if "preset" in limits:
        published = preset_named(limits["preset"], f"{name}: [limits] preset")
        limits = {key: published.limits[key] for key in JOINT_LIMIT_KEYS if key in published.limits} | limits
    elif "torque" not in limits:
        raise TaskError(
            f"{name}: [limits]: missing key 'torque': add it, or a preset of a real arm's published limits "
            f"(preset = one of {', '.join(sorted(presets()))})"
        )
    return limits


def _tool_speed(where: str, value: float | dict[str, float] | None) -> ToolSpeed | None:
    """``[limits] tool_speed``: one cap (m/s) for the whole path, or {contact = ..., free = ...}."""
    if value is None:
        return None
    caps = value if isinstance(value, dict) else {"contact": value, "free": value}
    for key, cap in caps.items():
        part = f".{key}" if isinstance(value, dict) else ""
        if not cap > 0.0:
            raise TaskError(f"{where}{part} = {cap:g} m/s must be positive: give the contact point's top speed in m/s")
        _check_slowest(f"{where}{part}", cap, "the contact point's top speed (feed rate)")
    return ToolSpeed(caps.get("contact"), caps.get("free"))


def _touchdown(where: str, value: dict[str, Any] | None) -> Touchdown | None:
    """``[limits] touchdown = {speed = v, distance = d}``: m/s within m of a surface."""
    if value is None:
        return None
    if set(value) != {"speed", "distance"}:
        raise TaskError(f"{where}: a guarded approach is {{speed = v, distance = d}} (m/s, m), got keys {sorted(value)}")
    speed = _value(f"{where}.speed", value["speed"], "number")
    distance = _value(f"{where}.distance", value["distance"], "length")
    if not speed > 0.0:
        raise TaskError(f"{where}.speed = {speed:g} m/s must be positive: give the largest normal speed in m/s near the surface")
    _check_slowest(f"{where}.speed", speed, "the largest normal speed near the surface")
    if not distance > 0.0:
        raise TaskError(f"{where}.distance = {distance:g} m must be positive: give the guarded zone's depth in m")
    return Touchdown(speed, distance)


def _check_slowest(where: str, speed: float, what: str) -> None:
    """A process speed below :data:`MIN_PROCESS_SPEED` is a TaskError (it would be blamed on the torques later)."""
    if speed < MIN_PROCESS_SPEED:
        raise TaskError(
            f"{where} = {speed:g} m/s is below {MIN_PROCESS_SPEED:g} m/s, the slowest speed this planner takes (a 1 m "
            f"stroke would take 12 days, and below 1e-7 m/s toppra's tolerances no longer resolve the plan): give "
            f"{what} in m/s, e.g. 0.05"
        )


def _tilt(where: str, path: dict[str, Any]) -> tuple[float, float] | None:
    """[path] tilt = [lead, side] in degrees, as radians; only with orientation = "normal"."""
    if "tilt" not in path:
        return None
    tilt = path["tilt"]
    if path.get("orientation") != "normal":
        given = f"orientation = '{path['orientation']}'" if "orientation" in path else "no orientation"
        raise TaskError(f'{where} tilt needs orientation = "normal" (the tool axis tilted from the normal), got {given}: '
                        'set orientation = "normal" or remove tilt')
    if tilt.size != 2:
        raise TaskError(f"{where} tilt: expected 2 angles [lead, side] in degrees, got {tilt.size}")
    for name, angle in zip(("lead", "side"), tilt):
        if abs(angle) >= MAX_TILT:
            raise TaskError(
                f"{where} tilt: |{name}| = {abs(angle):g} degrees is not below {MAX_TILT:g} (the tool would lie "
                "nearly in the surface; CAM lead and side angles are a few degrees): give a smaller angle, in degrees"
            )
    return float(np.radians(tilt[0])), float(np.radians(tilt[1]))


def check_gridpoints(n: int, where: str = "gridpoints") -> None:
    """Raise a TaskError unless n is an integer with MIN_GRIDPOINTS <= n <= MAX_GRIDPOINTS."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TaskError(f"{where} = {n!r} must be an integer")
    if not MIN_GRIDPOINTS <= n <= MAX_GRIDPOINTS:
        raise TaskError(f"{where} = {n} is out of range: use {MIN_GRIDPOINTS} to {MAX_GRIDPOINTS}")


def load_task(path: str | Path) -> Task:
    """Read a task from a TOML file."""
    path = Path(path)
    return parse_task(read_document(path), path)


def read_document(path: Path) -> dict[str, Any]:
    """A task file's TOML document, before any check of its keys (batch sweeps change it first)."""
    try:
        text = path.read_bytes().decode("utf-8")  # TOML is UTF-8 (tomllib's own reading)
    except OSError as exc:
        raise TaskError(f"{path}: cannot read the task file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise TaskError(
            f"{path}: not valid TOML: byte {exc.start} is not UTF-8 (a binary file?); give a TOML task file"
        ) from None
    if text.startswith("\ufeff"):  # tomllib's "Invalid statement (at line 1, column 1)" would not say why
        raise TaskError(
            f"{path}: not valid TOML: the file starts with a byte-order mark (U+FEFF, as some editors save UTF-8), "
            "which TOML does not allow; save it as UTF-8 without a BOM"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TaskError(f"{path}: not valid TOML: {exc}") from None
    except ValueError as exc:  # Python's int() refuses literals of more than sys.get_int_max_str_digits() digits
        raise TaskError(f"{path}: cannot parse the TOML: {str(exc).split(';')[0]}; write a shorter number") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise TaskError(f"{path}: cannot parse the TOML: its arrays or tables are nested too deeply; flatten them") from None
    return data
