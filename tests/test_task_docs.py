"""docs/tasks.md against the task parser: the documented keys, flags, values, bounds and defaults are the code's.

The doc has one table per section (a ``## `[name]``` heading, then a table with the columns
of :data:`COLUMNS`), a table of surface kinds, and TOML examples: fragments whose first line
says which shipped task gives the rest, and verbatim copies of shipped tasks.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from toppra_contact import TaskError, ToppraContactError, load_task
from toppra_contact.constraints.forces import MAX_FRICTION
from toppra_contact.constraints.limits import URDF, joint_limits
from toppra_contact.constraints.presets import presets
from toppra_contact.geometry.orientation import MAX_TILT, ORIENTATIONS
from toppra_contact.geometry.path import PROJECTION_TOLERANCE, ContactCurve, multi_contour_path
from toppra_contact.task import SURFACES
from toppra_contact.planning import third_order
from toppra_contact.planning.planner import COARSE_GRIDPOINTS, DEFAULT_GRIDPOINTS
from toppra_contact.task import (
    APPROACHES,
    CONTACT_SEGMENT,
    CORNERS,
    MAX_COORDINATE,
    MAX_GRIDPOINTS,
    MAX_TOOL_ANGLE,
    MIN_GRIDPOINTS,
    REQUIRED_WITHOUT,
    MIN_PROCESS_SPEED,
    SCHEMA,
    SINGLE_CONTACT_PATH_KEYS,
    SINGLE_CONTACT_SECTIONS,
    SURFACE_KEYS,
    SURFACE_OPTIONAL,
    Task,
    parse_task,
)

from .conftest import ROOT

DOC = ROOT / "docs" / "tasks.md"
COLUMNS = ["key", "required", "type", "unit", "default", "allowed values", "meaning"]
KIND_COLUMNS = ["kind", "keys needed", "optional keys"]
SEGMENT = "contact_segment"
#: Every (section, key) the parser accepts, and its (required, kind).
ACCEPTED = {(s, k): spec for s, keys in SCHEMA.items() for k, spec in keys.items()} | {
    (SEGMENT, k): spec for k, spec in CONTACT_SEGMENT.items()
}
#: The type column for each schema kind (task.py's comment on SCHEMA names them).
TYPE_OF_KIND = {
    "str": "string",
    "bool": "boolean",
    "int": "integer",
    "number": "float",
    "length": "float",
    "vec": "array of floats",
    "vec3": "array of 3 floats",
    "position": "array of 3 floats",
    "strlist": "array of strings",
    "limit": 'array of floats, or `"urdf"`',
    "force": "float, array of [fraction, N] pairs, or table {min, max}",
    "table": "table",
    "points": "array of [x, y, z] arrays",
    "speed": "float, or table {contact, free}",
    "margin": "float, or table by limit kind",
    "rpy": "array of 3 floats",
}
#: The unit column where the kind fixes it.
UNIT_OF_KIND = {"points": "m", "position": "m", "length": "m", "vec3": "—", "force": "N", "str": "—", "bool": "—", "int": "—",
                "rpy": "degrees"}
#: A shipped task that has each section, for checking its defaults; its surface's kind matters for [surface].
BASE = {
    "robot": "sigma/case1.toml",
    "limits": "sigma/case1.toml",
    "surface": "panda/polish_sphere_franka.toml",  # a sphere: the only kind with an optional key
    "path": "sigma/case1.toml",
    "contact": "sigma/case1.toml",
    "solver": "sigma/case1.toml",
    SEGMENT: "sigma/two_circles.toml",
}
#: A shipped task on each kind of surface that takes a direction.
BASE_OF_KIND = {"cylinder": "sigma/case1.toml", "sphere": "panda/polish_sphere_franka.toml"}
#: "without `KEY`": required unless KEY is given (task.REQUIRED_WITHOUT: a preset gives the torque limits).
REQUIRED_WORDS = {"yes", "no", "by kind", "one of two", *(f"without `{k}`" for k in REQUIRED_WITHOUT.values())}
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])")
REST_AS_IN = re.compile(r"# the rest as in (robots/\S+\.toml)$")


# --- reading the doc ---------------------------------------------------------------------------


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row, ``\\|`` unescaped."""
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def _tables(text: str) -> list[tuple[str | None, list[str], list[list[str]]]]:
    """(section of the ``## `[name]``` heading above or None, header, rows) of every table."""
    tables, section, block = [], None, []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append(_cells(line))
            continue
        if block:
            tables.append((section, block[0], block[2:]))
            block = []
        if line.startswith("## "):
            match = re.fullmatch(r"## `\[\[?(\w+)\]\]?`", line)
            section = match.group(1) if match else None
    return tables


DOC_TEXT = DOC.read_text(encoding="utf-8")
TABLES = _tables(DOC_TEXT)


def key_rows() -> dict[tuple[str, str], dict[str, str]]:
    """(section, key) -> {column: cell} from every key table."""
    rows: dict[tuple[str, str], dict[str, str]] = {}
    for section, header, body in TABLES:
        if header != COLUMNS:
            continue
        assert section is not None, f"a key table outside a section heading: {body[0]}"
        for cells in body:
            row = dict(zip(COLUMNS, cells))
            key = row["key"].strip("`")
            assert (section, key) not in rows, f"[{section}] {key} is documented twice"
            rows[section, key] = row
    return rows


ROWS = key_rows()


def kind_rows() -> dict[str, dict[str, str]]:
    """kind -> {column: cell} from the table of surface kinds."""
    tables = [(header, body) for section, header, body in TABLES if header[:3] == KIND_COLUMNS]
    assert len(tables) == 1, "docs/tasks.md needs exactly one table of surface kinds"
    header, body = tables[0]
    return {quoted(cells[0])[0]: dict(zip(header, cells)) for cells in body}


def quoted(cell: str) -> list[str]:
    """The string values a cell names, as `"value"`."""
    return re.findall(r'`"([^"`]*)"`', cell)


def names(cell: str) -> list[str]:
    """The keys a cell names, as `key`."""
    return re.findall(r"`(\w+)`", cell)


def numbers(cell: str) -> list[float]:
    """The numbers in a cell, in order (not those inside names such as ``ur5``)."""
    return [float(x) for x in NUMBER.findall(cell)]


def literal(cell: str) -> tuple[bool, Any]:
    """(True, value) if the cell is one backticked TOML value, else (False, None)."""
    match = re.fullmatch(r"`([^`]+)`", cell)
    if match is None:
        return False, None
    try:
        return True, tomllib.loads(f"v = {match.group(1)}")["v"]
    except tomllib.TOMLDecodeError:
        return False, None


def toml_blocks() -> list[tuple[str, str]]:
    """(the paragraph line before, the text) of every ```toml block."""
    blocks, lines = [], DOC_TEXT.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```toml":
            before = next((x for x in reversed(lines[:i]) if x.strip()), "")
            end = lines.index("```", i + 1)
            blocks.append((before, "\n".join(lines[i + 1 : end]) + "\n"))
            i = end
        i += 1
    return blocks


BLOCKS = toml_blocks()
FRAGMENTS = [text for _, text in BLOCKS if REST_AS_IN.match(text.splitlines()[0])]


# --- the tasks the checks build ----------------------------------------------------------------


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A folder for task files, with the shipped URDF beside them (``urdf`` is relative to the task)."""
    (tmp_path / "sigma.urdf").symlink_to(ROOT / "robots" / "sigma" / "sigma.urdf")
    return tmp_path


def shipped(name: str) -> dict[str, Any]:
    return tomllib.loads((ROOT / "robots" / name).read_text(encoding="utf-8"))


def merged(fragment: str) -> tuple[str, dict[str, Any]]:
    """(base task, data): a fragment's sections replacing those of the shipped task it names."""
    base = REST_AS_IN.match(fragment.splitlines()[0]).group(1)
    data = shipped(base.removeprefix("robots/"))
    data.update(tomllib.loads(fragment))
    return base, data


def with_key(data: dict[str, Any], section: str, key: str, value: Any = None) -> dict[str, Any]:
    """A copy of a task's data with ``key`` set in ``section`` (every contact segment), or removed (None)."""
    data = {s: [dict(t) for t in v] if isinstance(v, list) else dict(v) for s, v in data.items()}
    for table in data[section] if isinstance(data[section], list) else [data[section]]:
        table.pop(key, None)
        if value is not None:
            table[key] = value
    return data


def same(a: Any, b: Any) -> bool:
    """Equal values, arrays and dataclasses compared field by field."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        fields = dataclasses.fields(a)
        return type(a) is type(b) and all(same(getattr(a, f.name), getattr(b, f.name)) for f in fields)
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def effect(task: Task) -> tuple:
    """What a task asks of the planner: its values, with the path in place of ``end`` and ``direction``.

    An omitted ``end`` or ``direction`` stays None in the Task; the path it makes is what
    says whether that equals the documented default. None if the path is not valid.
    """
    values = [getattr(task, f.name) for f in dataclasses.fields(task) if f.name not in ("end", "contacts", "source")]
    contacts = [[getattr(c, f.name) for f in dataclasses.fields(c) if f.name != "direction"] for c in task.contacts]
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    try:
        path = multi_contour_path(task.start, curves, task.end, task.approach)
    except ToppraContactError:  # an invalid path (a start inside the surface, say) is an effect too
        return values, contacts, None
    s = np.linspace(*path.path_interval, 101)
    return values, contacts, [path.breakpoints, path.evaluate(s, 0), path.evaluate(s, 1)]


def same_effect(a: dict[str, Any], b: dict[str, Any], source: Path) -> bool:
    return same(effect(parse_task(a, source)), effect(parse_task(b, source)))


# --- (a) the documented keys are the accepted keys ---------------------------------------------


def test_documented_keys_are_the_parsed_keys():
    assert set(ROWS) == set(ACCEPTED)


def test_sections_table_lists_every_section_and_when_it_is_required():
    table = next(body for section, header, body in TABLES if header[0] == "section")
    documented = {cells[0].strip("`[]"): cells[1] for cells in table}
    assert set(documented) == set(SCHEMA) | {SEGMENT}
    for section, required in documented.items():
        always = section in SCHEMA and (
            any(req for req, _ in SCHEMA[section].values()) or any(s == section for s, _ in REQUIRED_WITHOUT)
        )
        expected = ("yes, with one contact" if section in SINGLE_CONTACT_SECTIONS else "yes") if always else "no"
        assert required == expected, f"[{section}] is documented as required: {required!r}"


def test_what_contact_segments_replace():
    line = next(x for x in DOC_TEXT.splitlines() if x.startswith("Replaces:"))
    documented = re.findall(r"`\[(\w+)\](?: (\w+))?`", line)
    assert documented == [(s, "") for s in SINGLE_CONTACT_SECTIONS] + [("path", k) for k in SINGLE_CONTACT_PATH_KEYS]
    for section, key in documented:  # and the parser refuses each beside [[contact_segment]]
        data = shipped("sigma/two_circles.toml")
        case1 = shipped("sigma/case1.toml")
        if key:
            data["path"][key] = case1["path"].get(key, {"curve": "stroke.csv", "waypoints": [[0.0, 1.0, 0.0]], "corners": "stop", "corner_radius": 0.01}.get(key))
        else:
            data[section] = case1[section]
        with pytest.raises(TaskError, match="cannot be combined with"):
            parse_task(data)


# --- (b) the required column -------------------------------------------------------------------


def test_required_column():
    by_kind = {key for keys in SURFACE_KEYS.values() for key in keys}
    for (section, key), row in ROWS.items():
        required, kind = ACCEPTED[section, key]
        cell = row["required"]
        assert cell in REQUIRED_WORDS, f"[{section}] {key}: required is {cell!r}, not one of {sorted(REQUIRED_WORDS)}"
        assert (cell == "yes") == required, f"[{section}] {key}: the parser has required = {required}"
        assert (cell == "by kind") == (section == "surface" and key in by_kind), f"[{section}] {key}"
        other = REQUIRED_WITHOUT.get((section, key))
        assert (cell == f"without `{other}`") == (other is not None), f"[{section}] {key}"
        # a key with no default is required in some way; one without is the only kind with a default
        assert (row["default"] == "—") == (cell != "no"), f"[{section}] {key}: default {row['default']!r}"


def test_one_of_two_keys_are_exactly_one_of_two():
    pair = sorted(key for (section, key), row in ROWS.items() if row["required"] == "one of two")
    assert pair == ["example_robot_data", "urdf"]
    data = shipped("sigma/case1.toml")
    for keys in ((), tuple(pair)):  # neither, or both
        robot = {k: v for k, v in data["robot"].items() if k not in pair} | {k: "ur5" for k in keys}
        with pytest.raises(TaskError, match="exactly one of"):
            parse_task(data | {"robot": robot})
    for key in pair:
        robot = {k: v for k, v in data["robot"].items() if k not in pair} | {key: "ur5"}
        assert getattr(parse_task(data | {"robot": robot}), key) is not None


# --- the type and unit columns -----------------------------------------------------------------


def test_type_and_unit_columns():
    for (section, key), row in ROWS.items():
        kind = ACCEPTED[section, key][1]
        assert row["type"] == TYPE_OF_KIND[kind], f"[{section}] {key} is parsed as {kind!r}"
        if kind in UNIT_OF_KIND:
            assert row["unit"] == UNIT_OF_KIND[kind], f"[{section}] {key} ({kind})"


# --- (c) enumerated values ---------------------------------------------------------------------


def test_surface_kinds_and_their_keys():
    kinds = kind_rows()
    assert sorted(quoted(ROWS["surface", "kind"]["allowed values"])) == sorted(SURFACES) == sorted(SURFACE_KEYS)
    assert set(kinds) == set(SURFACES)
    for kind, row in kinds.items():
        assert names(row["keys needed"]) == list(SURFACE_KEYS[kind]), kind
        assert names(row["optional keys"]) == list(SURFACE_OPTIONAL[kind]), kind
        # the default direction first, as Surface.directions has it
        assert quoted(row["direction (default first)"]) == list(SURFACES[kind].directions), kind


@pytest.mark.parametrize(
    "section, key, allowed",
    [
        ("path", "approach", APPROACHES),
        ("path", "orientation", ORIENTATIONS),
        ("path", "corners", CORNERS),
        (SEGMENT, "corners", CORNERS),
        ("path", "direction", [d for cls in SURFACES.values() for d in cls.directions]),
        (SEGMENT, "direction", [d for cls in SURFACES.values() for d in cls.directions]),
        ("limits", "torque", [URDF]),
        ("limits", "velocity", [URDF]),
        ("limits", "acceleration", []),
        ("limits", "jerk", []),
        ("limits", "torque_rate", []),
        ("limits", "preset", sorted(presets())),
    ],
)
def test_enumerated_values(section, key, allowed):
    assert sorted(quoted(ROWS[section, key]["allowed values"])) == sorted(allowed)


def test_required_without_is_the_parsers():
    """A key required without another: missing both is an error naming the other; the other alone will do."""
    for (section, key), other in REQUIRED_WITHOUT.items():
        data = with_key(shipped("../docs/examples/panda_polish_sphere_second_order.toml"), section, key)  # no preset
        with pytest.raises(TaskError, match=rf"missing key '{key}': add it, or a {other}"):
            parse_task(data)
        given = parse_task(with_key(data, section, other, sorted(presets())[0]))
        assert getattr(given, f"{key}_limit") is not None


@pytest.mark.parametrize("key", ["torque", "velocity", "acceleration", "jerk", "torque_rate"])
def test_limit_strings_are_the_parsers(key):
    """The limits that take "urdf" are the ones parse_task lets through with it."""
    data = shipped("sigma/case1.toml")
    data["limits"][key] = URDF
    if URDF in quoted(ROWS["limits", key]["allowed values"]):
        assert getattr(parse_task(data), f"{key}_limit") == URDF
    else:
        with pytest.raises(TaskError, match="expected a list of numbers"):
            parse_task(data)


# --- (d) numeric bounds ------------------------------------------------------------------------


def expected_bounds(section: str, key: str) -> list[float]:
    """The numbers the allowed-values cell must name, in order, from the code's constants."""
    kind = ACCEPTED[section, key][1]
    if kind == "points":
        return [MAX_COORDINATE, PROJECTION_TOLERANCE]
    if kind == "position":
        on_surface = key in ("entry", "exit")
        return [MAX_COORDINATE] + ([PROJECTION_TOLERANCE] if on_surface else [])
    if kind == "length":
        return [0.0, MAX_COORDINATE]  # > 0 (Cylinder, Sphere), <= MAX_COORDINATE (the parser)
    if kind == "force":
        return [0.0, 0.0, 1.0]  # >= 0 (2.5); ForceTable's fractions run from 0 to 1
    if key == "tilt":
        return [MAX_TILT]  # |lead|, |side| < MAX_TILT degrees
    if kind == "margin":
        return [0.0, 1.0]
    if kind == "rpy":
        return [MAX_TOOL_ANGLE]  # |roll|, |pitch|, |yaw| <= MAX_TOOL_ANGLE degrees  # (0, 1] (constraints/margin.py; tests/test_margin.py tries the ends)
    return {"friction": [0.0, MAX_FRICTION], "gridpoints": [MIN_GRIDPOINTS, MAX_GRIDPOINTS],
            "tool_speed": [MIN_PROCESS_SPEED], "touchdown": [MIN_PROCESS_SPEED]}.get(key, [])


def test_numeric_bounds():
    for (section, key), row in ROWS.items():
        assert numbers(row["allowed values"]) == expected_bounds(section, key), f"[{section}] {key}"


def test_default_gridpoints():
    """The second-order default and its first plan's, then the third-order default (with jerk or torque-rate limits)."""
    third = third_order.DEFAULT_GRIDPOINTS
    assert numbers(ROWS["solver", "gridpoints"]["default"]) == [DEFAULT_GRIDPOINTS, COARSE_GRIDPOINTS, third]


def test_no_other_numbers_in_defaults():
    """A number in a default is either a checked TOML value or one of the gridpoint counts."""
    for (section, key), row in ROWS.items():
        if (section, key) != ("solver", "gridpoints") and not literal(row["default"])[0]:
            assert numbers(row["default"]) == [], f"[{section}] {key}: {row['default']!r}"


def test_bounds_are_the_parsers():
    """The documented friction and gridpoint ranges: their ends accepted, just beyond refused."""
    data = shipped("sigma/case1.toml")
    low, high = numbers(ROWS["contact", "friction"]["allowed values"])
    for value, ok in ((low, True), (high, True), (high * (1 + 1e-12), False), (low - 1e-12, False)):
        case = with_key(data, "contact", "friction", value)
        if ok:
            assert parse_task(case).contacts[0].friction == value
        else:
            with pytest.raises(TaskError, match="friction"):
                parse_task(case)
    low, high = numbers(ROWS["solver", "gridpoints"]["allowed values"])
    for value, ok in ((low, True), (high, True), (low - 1, False), (high + 1, False)):
        case = data | {"solver": {"gridpoints": int(value)}}
        if ok:
            assert parse_task(case).gridpoints == value
        else:
            with pytest.raises(TaskError, match="out of range"):
                parse_task(case)


def test_tilt_bound_is_the_parsers():
    """The documented tilt bound: just below it accepted (in radians in the Task), at it refused."""
    (bound,) = numbers(ROWS["path", "tilt"]["allowed values"])
    data = with_key(shipped("ur5/wipe_table.toml"), "path", "tilt", [bound - 1e-9, -(bound - 1e-9)])
    assert parse_task(data).tilt == pytest.approx((np.radians(bound), -np.radians(bound)))
    for value in ([bound, 0.0], [0.0, -bound]):
        with pytest.raises(TaskError, match="is not below"):
            parse_task(with_key(data, "path", "tilt", value))


def test_tool_rotation_bound_is_the_parsers():
    """The documented angle bound: at it accepted (in radians in the Task), just beyond refused."""
    (bound,) = numbers(ROWS["robot", "tool_rotation"]["allowed values"])
    data = with_key(shipped("ur5/wipe_table.toml"), "robot", "tool_rotation", [bound, -bound, 0.0])
    assert np.array_equal(parse_task(data).tool_rotation, np.radians([bound, -bound, 0.0]))
    for value in ([bound * (1 + 1e-12), 0.0, 0.0], [0.0, 0.0, -bound * (1 + 1e-12)]):
        with pytest.raises(TaskError, match=rf"\[robot\] tool_rotation: -?{bound:g}\.\d+ degrees is beyond {bound:g}:"):
            parse_task(with_key(data, "robot", "tool_rotation", value))


# --- defaults ----------------------------------------------------------------------------------


def literal_defaults() -> list[tuple[str, str, Any]]:
    return [(s, k, value) for (s, k), row in ROWS.items() for ok, value in [literal(row["default"])] if ok]


def test_some_defaults_are_literal():
    assert {(s, k) for s, k, _ in literal_defaults()} >= {("path", "approach"), ("contact", "friction")}


@pytest.mark.parametrize("section, key, value", literal_defaults())
def test_literal_default_is_the_parsers(section, key, value, folder):
    """Omitting the key asks the planner for the same as giving the documented default; another value differs."""
    data = shipped(BASE[section])
    omitted, given = with_key(data, section, key), with_key(data, section, key, value)
    assert same_effect(omitted, given, folder / "task.toml")
    allowed = [x for x in quoted(ROWS[section, key]["allowed values"]) if x != value]
    other = allowed[0] if allowed else (not value if isinstance(value, bool) else value + 0.1)
    assert not same_effect(omitted, with_key(data, section, key, other), folder / "task.toml")


@pytest.mark.parametrize("section", ["path", SEGMENT])
def test_default_direction_is_the_kinds_first(section, folder):
    cell = ROWS[section, "direction"]["default"]
    documented = dict((kind, value) for value, kind in re.findall(r'`"(\w+)"` \((\w+)\)', cell))
    assert documented == {kind: cls.directions[0] for kind, cls in SURFACES.items() if cls.directions}
    for kind, value in documented.items():
        data = shipped(BASE_OF_KIND[kind])
        omitted, source = with_key(data, "path", "direction"), folder / "task.toml"
        assert same_effect(omitted, with_key(data, "path", "direction", value), source)
        other = SURFACES[kind].directions[1]
        assert not same_effect(omitted, with_key(data, "path", "direction", other), source)


def test_default_end_is_start(folder):
    assert ROWS["path", "end"]["default"] == "the `start` point"
    data = shipped("sigma/case1.toml")
    omitted = with_key(data, "path", "end")
    source = folder / "task.toml"
    assert same_effect(omitted, with_key(data, "path", "end", data["path"]["start"]), source)
    assert not same_effect(omitted, with_key(data, "path", "end", [0.5, 0.8, 0.0]), source)


# --- (e) the examples --------------------------------------------------------------------------


def test_every_section_has_an_example():
    shown = {section for text in FRAGMENTS for section in tomllib.loads(text)}
    assert shown == set(SCHEMA) | {SEGMENT}


@pytest.mark.parametrize("fragment", FRAGMENTS, ids=lambda text: text.splitlines()[1])
def test_fragment_is_a_valid_task(fragment, folder):
    """With the rest of its shipped task, a fragment parses, its robot loads, its joint vectors fit, its path builds."""
    _, data = merged(fragment)
    task = parse_task(data, folder / "task.toml")
    robot = task.load_robot()  # a relative urdf resolves beside the task file
    joint_limits(
        robot, task.torque_limit, task.velocity_limit, task.acceleration_limit, task.jerk_limit,
        task.torque_rate_limit, task.preset,
    )
    assert task.q0 is None or task.q0.shape == (robot.nq,)
    curves = [ContactCurve(c.surface, c.entry, c.exit, c.direction) for c in task.contacts]
    multi_contour_path(task.start, curves, task.end, task.approach)


def default_lines() -> list:
    """(fragment, line) for each line of a fragment whose comment says it gives the default."""
    return [
        pytest.param(text, line, id=f"{text.splitlines()[1]} {line.split('#')[0].strip()}")
        for text in FRAGMENTS
        for line in text.splitlines()
        if re.match(r"\w+ = [^#]*#.*\bthe default\b", line)
    ]


def test_examples_state_defaults():
    assert len(default_lines()) >= 4


@pytest.mark.parametrize("fragment, line", default_lines())
def test_default_stated_in_an_example_is_the_parsers(fragment, line, folder):
    """Removing a line that says it gives the default asks the planner for the same."""
    _, data = merged(fragment)
    _, without = merged(fragment.replace(line + "\n", "", 1))
    assert same_effect(data, without, folder / "task.toml")
    key, value = line.split("#")[0].split("=", 1)  # and it is the table's default, where that is a value
    section = next(s for s, v in tomllib.loads(fragment).items() if key.strip() in (v[0] if isinstance(v, list) else v))
    ok, documented = literal(ROWS[section, key.strip()]["default"])
    if ok:
        assert tomllib.loads(f"v = {value}")["v"] == documented


def test_full_examples_are_the_shipped_tasks():
    full = [(before, text) for before, text in BLOCKS if not REST_AS_IN.match(text.splitlines()[0])]
    files = [re.search(r"`(robots/\S+\.toml)`:$", before).group(1) for before, _ in full]
    assert files == ["robots/sigma/case1.toml", "robots/ur5/wipe_table.toml", "robots/panda/polish_sphere_franka.toml"]
    for name, (_, text) in zip(files, full):
        assert text == (ROOT / name).read_text(encoding="utf-8"), f"docs/tasks.md's copy of {name} differs"
        load_task(ROOT / name)
