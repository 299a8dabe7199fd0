"""Every kind of bad input gets one clear line on stderr and exit status 2, through the command line.

Each case changes one thing in the paper's Case 1 task (or Case 2 where the
quadratic approach matters) and checks: status 2, exactly one line on stderr,
no traceback, the task file named, the error's class, what is wrong and where
(key, or s and point), and a hint of what to do. Most cases call the console
entry point ``main`` in-process (the same argument parsing and error printing
as the installed ``toppra-contact``); a few run the real executable in a
subprocess, e.g. the malformed URDF, whose parser writes on the process's own
stderr.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from toppra_contact import DynamicsError, GeometryError, KinematicsError, RobotError, SolverError, TaskError
from toppra_contact.cli import main
from toppra_contact.constraints.process import ToolSpeed, Touchdown
from toppra_contact.task import MAX_GRIDPOINTS, MIN_GRIDPOINTS

from .conftest import ROOT, SIGMA

DROP = object()
BASE = tomllib.loads((SIGMA / "case1.toml").read_text())
CENTER, RADIUS = np.array([0.0, 1.5, 0.0]), 0.5
THETA1 = math.atan2(1.0173 - 1.5, 0.1303)  # the paper's entry angle


def on_circle(theta: float, radius: float = RADIUS) -> list[float]:
    return (CENTER + radius * np.array([math.cos(theta), math.sin(theta), 0.0])).tolist()


def toml_value(value) -> str:
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def write_task(directory, changes=None, base=BASE, raw=""):
    """Case 1 with ``changes`` {(section, key): value or DROP} ({section: DROP} drops a section)."""
    data = {section: dict(keys) for section, keys in base.items()}
    data["robot"]["urdf"] = str(SIGMA / "sigma.urdf")
    for where, value in (changes or {}).items():
        if isinstance(where, str):
            data.pop(where) if value is DROP else data.setdefault(where, {})
            continue
        section, key = where
        if value is DROP:
            data[section].pop(key)
        else:
            data.setdefault(section, {})[key] = value
    text = "\n".join(
        f"[{section}]\n" + "\n".join(f"{key} = {toml_value(v)}" for key, v in keys.items())
        for section, keys in data.items()
    )
    path = directory / "task.toml"
    path.write_text(text + "\n" + raw)
    return path


def run_main(capsys, *args) -> tuple[int, list[str]]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, err.strip().splitlines()


def assert_one_line(code, lines, task, *fragments):
    assert code == 2
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith(f"toppra-contact: error: {task}: "), line
    for fragment in fragments:
        # a tuple: any one of them (where rounding decides which of two true statements comes first)
        assert any(f in line for f in fragment) if isinstance(fragment, tuple) else fragment in line, (fragment, line)


CASE2 = tomllib.loads((SIGMA / "case2.toml").read_text())

# (id, changes, fragments that must all appear: what is wrong, where, what to do)
TASK_FILE_CASES = [
    ("missing section", {"contact": DROP}, ["missing section [contact]: add it"]),
    ("missing key", {("path", "start"): DROP}, ["[path]: missing key 'start': add it"]),
    ("unknown key lists known keys", {("surface", "colour"): 3}, ["[surface]: unknown key(s) ['colour']", "known: ['axis', 'center', 'file', 'inside', 'kind', 'mesh_tolerance', 'normal', 'point', 'radius']"]),
    ("unknown section", {"extras": {}, ("extras", "x"): 1}, ["unknown section(s) ['extras']", "known:"]),
    ("wrong type: string for a number", {("surface", "radius"): "big"}, ["[surface] radius", "expected a number"]),
    ("wrong type: number for a point", {("path", "start"): 3}, ["[path] start", "expected a list of numbers"]),
    ("wrong type: float gridpoints", {("solver", "gridpoints"): 1.5}, ["[solver] gridpoints", "expected an integer"]),
    ("wrong type: bool force", {("contact", "normal_force"): True}, ["[contact] normal_force", "expected newtons, a table"]),
    ("wrong shape: 2-D point", {("path", "entry"): [0.1, 1.0]}, ["[path] entry", "expected 3 numbers"]),
    ("wrong shape: torque per joint", {("limits", "torque"): [1.0, 1.0, 1.0]}, ["[limits] torque has 3 values for a robot with 2 joints", "give one per joint"]),
    ("wrong shape: q0 per joint", {("robot", "q0"): [0.0]}, ["[robot] q0 has 1 values for a robot with 2 joints", "give one per joint"]),
    ("nested list", {("path", "start"): [[0.4], 0.8, 0.0]}, ["[path] start", "expected a number"]),
    ("NaN radius", {("surface", "radius"): float("nan")}, ["[surface] radius", "not a finite number"]),
    ("NaN coordinate", {("path", "exit"): [float("nan"), 1.0, 0.0]}, ["[path] exit", "not a finite number"]),
    ("infinite torque", {("limits", "torque"): [float("inf"), 1.0]}, ["[limits] torque", "not a finite number"]),
    ("unknown surface kind", {("surface", "kind"): "torus"}, ["kind 'torus' is unknown", "known: ['cylinder', 'mesh', 'plane', 'sphere']"]),
    ("unknown approach", {("path", "approach"): "spline"}, ["[path] approach = 'spline' is unknown", "['line', 'quadratic', 'cubic']"]),
    ("unknown direction", {("path", "direction"): "up"}, ["[path] direction = 'up' is unknown", "['ccw', 'cw']"]),
    ("both robot sources", {("robot", "example_robot_data"): "ur5"}, ["exactly one of 'urdf' or 'example_robot_data'"]),
    ("no robot source", {("robot", "urdf"): DROP}, ["exactly one of 'urdf' or 'example_robot_data'"]),
    ("negative force", {("contact", "normal_force"): -1.0}, ["normal_force = -1.0 is negative", "the surface can only push"]),
    ("zero torque limit", {("limits", "torque"): [1.0, 0.0]}, ["[limits] torque must be positive for every joint, got [1.0, 0.0]: give each joint a bound > 0"]),
    ("negative torque limit", {("limits", "torque"): [-1.0, 1.0]}, ["[limits] torque", "positive"]),
    ("zero velocity limit", {("limits", "velocity"): [1.0, 0.0]}, ["[limits] velocity must be positive for every joint, got [1.0, 0.0]: give each joint a bound > 0 (or remove the key: no bound)"]),
    ("negative velocity limit", {("limits", "velocity"): [-1.0, 1.0]}, ["[limits] velocity must be positive for every joint, got [-1.0, 1.0]"]),
    ("zero acceleration limit", {("limits", "acceleration"): [0.0, 1.0]}, ["[limits] acceleration must be positive for every joint, got [0.0, 1.0]: give each joint a bound > 0 (or remove the key: no bound)"]),
    ("negative acceleration limit", {("limits", "acceleration"): [1.0, -2.0]}, ["[limits] acceleration must be positive for every joint, got [1.0, -2.0]"]),
    ("empty torque list", {("limits", "torque"): []}, ["[limits] torque has 0 values for a robot with 2 joints"]),
    ("zero radius", {("surface", "radius"): 0.0}, ["[surface]: cylinder radius must be positive and finite, got 0.0 m"]),
    ("zero axis", {("surface", "axis"): [0.0, 0.0, 0.0]}, ["[surface]", "axis must be a non-zero vector"]),
    ("radius beyond the largest length", {("surface", "radius"): 1e300}, ["[surface] radius: 1e+300 m is beyond the 1000 m", "give metres, within that"]),
    ("coordinate beyond the largest length", {("path", "start"): [1e308, 0.8, 0.0]}, ["[path] start: 1e+308 m is beyond the 1000 m"]),
    ("tool offset beyond the largest length", {("robot", "tool_offset"): [0.0, 0.0, -1001.0]}, ["[robot] tool_offset: -1001 m is beyond the 1000 m"]),
    ("tool rotation of two angles", {("robot", "tool_rotation"): [0.0, 90.0]}, ["[robot] tool_rotation: expected 3 angles [roll, pitch, yaw] in degrees, got 2", "e.g. [0, 90, 0]"]),
    ("tool rotation not finite", {("robot", "tool_rotation"): [0.0, math.nan, 0.0]}, ["[robot] tool_rotation: nan is not a finite number"]),
    ("tool rotation beyond a turn", {("robot", "tool_rotation"): [0.0, 0.0, -720.0]}, ["[robot] tool_rotation: -720 degrees is beyond 360", "give roll, pitch and yaw in degrees"]),
    ("integer beyond the largest float", {("path", "start"): [10**400, 0.8, 0.0]}, ["[path] start: an integer of 1329 bits is beyond the largest float", "give a finite number"]),
    ("too few gridpoints", {("solver", "gridpoints"): MIN_GRIDPOINTS - 1}, [f"gridpoints = {MIN_GRIDPOINTS - 1} is out of range", f"use {MIN_GRIDPOINTS} to {MAX_GRIDPOINTS}"]),
    ("one gridpoint", {("solver", "gridpoints"): 1}, ["gridpoints = 1 is out of range"]),
    ("too many gridpoints", {("solver", "gridpoints"): MAX_GRIDPOINTS + 1}, [f"gridpoints = {MAX_GRIDPOINTS + 1} is out of range"]),
]


@pytest.mark.parametrize("changes, fragments", [c[1:] for c in TASK_FILE_CASES], ids=[c[0] for c in TASK_FILE_CASES])
def test_task_file_errors(tmp_path, capsys, changes, fragments):
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_not_toml(tmp_path, capsys):
    task = tmp_path / "task.toml"
    task.write_text("[robot\nurdf = 1\n")
    assert_one_line(*run_main(capsys, "plan", task), task, "not valid TOML", "line 1")


def test_binary_file_is_not_toml(tmp_path, capsys):
    """Bytes that are not UTF-8 (TOML's encoding) are a bad task file, not a UnicodeDecodeError."""
    task = tmp_path / "task.toml"
    task.write_bytes(bytes(range(256)))
    assert_one_line(*run_main(capsys, "plan", task), task, "not valid TOML", "byte 128 is not UTF-8", "give a TOML task file")


def test_parse_task_takes_a_document_and_a_source_of_either_kind():
    """parse_task(text) read the TOML text's characters as unknown sections: a TaskError saying to parse it or
    to load_task the file; a str source is a path as a Path is (it was an AttributeError on .parent)."""
    from toppra_contact import parse_task

    text = (SIGMA / "case1.toml").read_text()
    with pytest.raises(TaskError, match=r"^parse_task takes a parsed TOML document \(a dict, tomllib\.loads\(text\)\), "
                                        r"got str; for a file, load_task\(path\)$"):
        parse_task(text)
    with pytest.raises(TaskError, match="got NoneType$"):
        parse_task(None)
    by_str, by_path = parse_task(tomllib.loads(text), str(SIGMA / "case1.toml")), parse_task(tomllib.loads(text), SIGMA / "case1.toml")
    assert by_str.source == by_path.source and by_str.urdf == by_path.urdf


def test_a_byte_order_mark_is_named(tmp_path, capsys):
    """Case 1 saved with a UTF-8 BOM (as some Windows editors do): TOML has no BOM, and the error says that is
    what line 1, column 1 holds and how to save it, instead of tomllib's bare "Invalid statement"."""
    task = tmp_path / "task.toml"
    task.write_bytes(b"\xef\xbb\xbf" + (SIGMA / "case1.toml").read_bytes())
    assert_one_line(*run_main(capsys, "plan", task), task, "not valid TOML", "byte-order mark (U+FEFF",
                    "save it as UTF-8 without a BOM")


@pytest.mark.parametrize(
    "text, fragments",
    [
        ("a = " + "[" * 5000 + "]" * 5000, ["cannot parse the TOML", "nested too deeply; flatten them"]),
        ("a = 1" + "0" * 5000, ["cannot parse the TOML", "value has 5001 digits; write a shorter number"]),
    ],
    ids=["nested 5000 deep", "integer of 5001 digits"],
)
def test_toml_that_python_cannot_parse(tmp_path, capsys, text, fragments):
    """tomllib raises RecursionError or int()'s ValueError on these, not its TOMLDecodeError."""
    task = tmp_path / "task.toml"
    task.write_text(text + "\n")
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_missing_task_file(tmp_path, capsys):
    task = tmp_path / "nope.toml"
    assert_one_line(*run_main(capsys, "plan", task), task, "cannot read the task file", "No such file")


def test_duplicate_key_is_bad_toml(tmp_path, capsys):
    task = write_task(tmp_path, raw='[robot]\nframe = "tool"\n')
    assert_one_line(*run_main(capsys, "plan", task), task, "not valid TOML")


@pytest.mark.parametrize("n", [MIN_GRIDPOINTS - 1, MAX_GRIDPOINTS + 1])
def test_gridpoints_option_out_of_range(tmp_path, capsys, n):
    task = write_task(tmp_path)
    assert_one_line(*run_main(capsys, "plan", task, "--gridpoints", n), task, f"gridpoints = {n} is out of range")


def test_gridpoints_option_not_an_integer(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(write_task(tmp_path)), "--gridpoints", "many"])
    assert exc.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "argument --gridpoints: must be a whole number of gridpoints, 10 to 50000, got many" in lines[0]


ROBOT_CASES = [
    ("URDF not found", {("robot", "urdf"): "missing.urdf"}, ["URDF file not found", "missing.urdf", "relative to the task file"]),
    ("URDF a folder", {("robot", "urdf"): "."}, ["is a folder, not a URDF file: give the .urdf file", "relative to the task file"]),
    ("unknown frame lists frames", {("robot", "frame"): "nozzle"}, ["no frame named 'nozzle'", "set [robot] frame to one of", "tool"]),
    ("frame fixed to the world", {("robot", "frame"): "universe"}, ["frame 'universe' is fixed to the world (no joint moves it)", "set [robot] frame to a frame of the arm", "tool"]),
    ("unknown example-robot-data robot", {("robot", "urdf"): DROP, ("robot", "example_robot_data"): "no_such_robot"}, ["example-robot-data has no robot 'no_such_robot'", "ur5"]),
]


@pytest.mark.parametrize("changes, fragments", [c[1:] for c in ROBOT_CASES], ids=[c[0] for c in ROBOT_CASES])
def test_robot_errors(tmp_path, capsys, changes, fragments):
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


CLI = [sys.executable, "-m", "toppra_contact.cli"]


@pytest.mark.parametrize(
    "urdf, fragment",
    [
        ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="a"/>'
         '<child link="b"/></joint></robot>', "Joint [j] is of type REVOLUTE but it does not specify limits"),
        ("this is not XML <<<", "XML_ERROR_PARSING"),
    ],
    ids=["invalid URDF", "not XML"],
)
def test_malformed_urdf_in_a_real_process(tmp_path, urdf, fragment):
    """The URDF parser writes several lines on the process's stderr; the CLI keeps one line."""
    (tmp_path / "bad.urdf").write_text(urdf)
    task = write_task(tmp_path, {("robot", "urdf"): "bad.urdf"})
    res = subprocess.run(CLI + ["plan", str(task)], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"toppra-contact: error: {task}: cannot load URDF") and fragment in lines[0]
    assert "fix the file" in lines[0]


def _paper_point(theta, radius=RADIUS):
    return on_circle(theta, radius)


GEOMETRY_CASES = [
    ("start inside the surface", {("path", "start"): [0.0, 1.4, 0.0], ("path", "end"): [0.4, 0.8, 0.0]},
     ["start point [0.0, 1.4, 0.0] m is not in free space", "move it off the surface"]),
    ("end inside the surface", {("path", "end"): [0.1, 1.5, 0.0]}, ["end point [0.1, 1.5, 0.0] m is not in free space"]),
    ("start on the surface (entry at the start)", {("path", "start"): _paper_point(THETA1), ("path", "end"): [0.4, 0.8, 0.0]},
     # phi(start) is 0 up to rounding: either it counts as on the surface or the approach is 0 m long
     [("start point [0.130306, 1.017278, 0.0] m is not in free space", "the approach segment (start to entry) is"),
      ("move it off the surface", "move the start point farther from the entry point")]),
    ("entry off the surface", {("path", "entry"): [0.1303, 1.05, 0.0]}, ["entry point [0.1303, 1.05, 0.0] m is 0.0315 m from the surface", "put it on the surface"]),
    ("exit off the surface", {("path", "exit"): [0.3716, 1.2, 0.0]}, ["exit point", "from the surface", "put it on the surface"]),
    ("entry equal to exit", {("path", "exit"): [0.1303, 1.0173, 0.0]}, ["entry and exit are the same point", "move the exit point"]),
    ("free segment cuts through the surface", {("path", "entry"): _paper_point(THETA1 + math.pi)},
     ["the approach segment cuts through the surface at s =", "p = [", "(phi = ", "move the start/end point"]),
    ("approach too short", {("path", "start"): _paper_point(THETA1, RADIUS + 5e-7), ("path", "end"): [0.4, 0.8, 0.0]},
     ["the approach segment (start to entry) is 5e-07 m long, shorter than the 1e-06 m"]),
    ("contact arc too short", {("path", "exit"): _paper_point(THETA1 + 1e-6)},
     ["the contact segment (entry to exit, ccw) is 5e-07 m long", "move the exit point farther from the entry point"]),
    ("retract too short", {("path", "exit"): [0.3716, 1.1654, 0.0], ("path", "end"): _paper_point(math.atan2(1.1654 - 1.5, 0.3716), RADIUS + 2e-7)},
     ["the retract segment (exit to end) is 2e-07 m long", "move the end point farther from the exit point"]),
]


@pytest.mark.parametrize("changes, fragments", [c[1:] for c in GEOMETRY_CASES], ids=[c[0] for c in GEOMETRY_CASES])
def test_geometry_errors(tmp_path, capsys, changes, fragments):
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_quadratic_blend_that_cuts_through(tmp_path, capsys):
    """A visible entry, but the tangent blend from (0.4, 1.6) bulges into the circle."""
    task = write_task(tmp_path, {("path", "start"): [0.7, 1.5, 0.0], ("path", "end"): [0.4, 0.8, 0.0]}, base=CASE2)
    assert_one_line(*run_main(capsys, "plan", task), task, "the approach segment cuts through the surface", "use another approach")


KINEMATICS_CASES = [
    ("point out of the robot's plane", {("path", "start"): [0.4, 0.8, 0.1], ("path", "end"): [0.4, 0.8, 0.0]},
     ["the contact point cannot reach p = [0.4, 0.8, 0.1]", "misses it by 0.1", "move the start point"]),
    ("beyond the URDF joint limits", {("surface", "center"): [12.0, 1.5, 0.0], ("path", "start"): [12.4, 0.8, 0.0],
                                      ("path", "entry"): [12.1303, 1.0173, 0.0], ("path", "exit"): [12.3716, 1.1654, 0.0],
                                      ("path", "end"): [12.4, 0.8, 0.0]},
     ["at s = 0 m joint 'x' would be at 12.4 m, outside its limits [-10, 10] m", "move the path"]),
    # the ccw arc of the circle about (5, 0) of radius 6 from (5, -6) to (5, 6) passes x = 11, beyond the
    # prismatic joint's limit 10; the cw arc would stay within it
    ("contact curve the direction cannot reach", {("surface", "center"): [5.0, 0.0, 0.0], ("surface", "radius"): 6.0,
                                                  ("path", "start"): [5.0, -7.0, 0.0], ("path", "entry"): [5.0, -6.0, 0.0],
                                                  ("path", "exit"): [5.0, 6.0, 0.0], ("path", "end"): [5.0, 7.0, 0.0],
                                                  ("path", "direction"): "ccw"},
     ["joint 'x' would be at", "outside its limits [-10, 10]", "move the path"]),
    # a cylinder about the x axis: from (0, 1, 0) to (0.3, 2, 0) the contact helix turns half round the
    # axis, out of the robot's plane z = 0, whichever way
    ("contact helix out of the robot's plane", {("surface", "axis"): [1.0, 0.0, 0.0], ("path", "start"): [0.0, 0.8, 0.0],
                                               ("path", "entry"): [0.0, 1.0, 0.0], ("path", "exit"): [0.3, 2.0, 0.0],
                                               ("path", "end"): [0.3, 2.8, 0.0], ("path", "direction"): "cw"},
     ["at s = 0.2 m the robot cannot move its contact point along the path", "leaves the directions the joints can move",
      "keep it where they can move the contact point"]),
]


@pytest.mark.parametrize("changes, fragments", [c[1:] for c in KINEMATICS_CASES], ids=[c[0] for c in KINEMATICS_CASES])
def test_kinematics_errors(tmp_path, capsys, changes, fragments):
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def held_at(theta, tau_x=1.0, tau_y=1.0):
    """Largest force SIGMA holds at rest at angle theta: T = t u - f n in the box iff f <= tau_x|cos| + tau_y|sin|."""
    return tau_x * abs(math.cos(theta)) + tau_y * abs(math.sin(theta))


def test_force_the_limits_cannot_hold_says_where_and_how_much(tmp_path, capsys):
    """At the entry (the circle's weakest point on this arc) at most |cos| + |sin| = 1.22606 N can be held."""
    task = write_task(tmp_path, {("contact", "normal_force"): 1.3})
    code, lines = run_main(capsys, "plan", task)
    assert_one_line(code, lines, task, "cannot hold the path at s = 0.34633", "even at rest", "1.3 N is asked",
                    "lower the normal force or raise the torque limits")
    held = float(lines[0].split("at most ")[1].split(" N")[0])
    p1 = np.array([0.1303, 1.0173, 0.0]) - CENTER
    assert held == pytest.approx(held_at(math.atan2(p1[1], p1[0])), rel=1e-4)


@pytest.mark.parametrize("base", [BASE, CASE2], ids=["line", "quadratic"])
def test_force_exactly_at_the_holdable_limit_at_an_interior_point_is_not_traversable(tmp_path, capsys, base):
    """cw from the paper's entry the arc passes theta = -pi/2, where |cos| + |sin| = 1 N exactly = the asked force.

    There the limits hold the tool only at rest: the speed limit is zero, and
    the error names that point, p = (0, 1, 0).
    """
    task = write_task(tmp_path, {("path", "direction"): "cw"}, base=base)
    code, lines = run_main(capsys, "plan", task)
    assert_one_line(code, lines, task, "the path is not traversable at s =", "p = [0.0, 1.0, 0.0]",
                    "only at rest", "speed limit is zero", "1 N is asked, at most 1 N")


def test_force_just_below_the_limit_at_that_point_plans(tmp_path, capsys):
    task = write_task(tmp_path, {("path", "direction"): "cw", ("contact", "normal_force"): 0.99, ("solver", "gridpoints"): 400})
    code, _ = run_main(capsys, "plan", task, "--json")
    assert code == 0


def test_a5_violated_at_entry(tmp_path, capsys):
    """A cylinder about the x axis touching the robot's plane z = 0 along y = 0: there its normal is -z,
    a direction the planar SIGMA cannot move in, so A(q) = D J M^-1 J^T D^T = 0 (A5)."""
    task = write_task(tmp_path, {
        ("surface", "center"): [0.0, 0.0, 0.5], ("surface", "axis"): [1.0, 0.0, 0.0],
        ("path", "start"): [0.0, 0.5, 0.0], ("path", "entry"): [0.2, 0.0, 0.0],
        ("path", "exit"): [0.6, 0.0, 0.0], ("path", "end"): [0.0, 0.5, 0.0],
    })
    assert_one_line(*run_main(capsys, "plan", task), task, "at the entry s = 0.538516 m, p = [0.2, 0.0, 0.0] m",
                    "A(q) = D J M^-1 J^T D^T =", "violates assumption A5", "choose another entry point or surface")


def test_speed_limits_too_small_to_resolve_say_so(tmp_path, capsys):
    """A velocity limit of 1e-300 m/s is positive, but its speed is 1e-300 of what the torques allow:
    TOPP-RA's speed is zero from the start and the plan would take forever. The error says where and
    names the limits (it used to say only 'try another gridpoint count')."""
    task = write_task(tmp_path, {("limits", "velocity"): [1e-300, 1e-300]})
    assert_one_line(*run_main(capsys, "plan", task), task, "the plan would take forever",
                    "speed is zero on [0, ", "p = [0.4, 0.8, 0.0]", "check the velocity and acceleration limits")


def test_acceleration_limit_too_small_for_toppras_margin_names_the_limits(tmp_path, capsys):
    """An acceleration limit of 1e-300 next to torque limits of 1: toppra's fixed margin (1e-8 on sd^2 per
    step) would take the whole of that limit's range; the error says so without a 1e298 % figure."""
    task = write_task(tmp_path, {("limits", "acceleration"): [1e-300, 1e-300]})
    assert_one_line(*run_main(capsys, "plan", task), task, "too short for toppra's fixed margin",
                    "100% or more of a limit's range", "check the limits")


def test_error_classes_through_the_api(tmp_path):
    """The same mistakes raise the documented subclass of ToppraContactError."""
    from toppra_contact import load_task, plan_contour

    cases = [
        ({("surface", "colour"): 3}, TaskError),
        ({("robot", "frame"): "nozzle"}, RobotError),
        ({("path", "exit"): [0.1303, 1.0173, 0.0]}, GeometryError),
        ({("path", "start"): [0.4, 0.8, 0.1], ("path", "end"): [0.4, 0.8, 0.0]}, KinematicsError),
        ({("contact", "normal_force"): 1.3}, DynamicsError),
        ({("limits", "torque"): [1.0, 1.0, 1.0]}, TaskError),
    ]
    for changes, error in cases:
        with pytest.raises(error):
            plan_contour(load_task(write_task(tmp_path, changes)), 100)
    with pytest.raises(SolverError, match="too few for a path of 3 pieces: use at least 7"):
        from toppra_contact.planning.planner import make_gridpoints

        make_gridpoints(np.array([0.0, 1.0, 2.0, 3.0]), 6)


def test_negative_or_nan_force_profile_through_the_api():
    """A force profile (API) that goes negative or NaN is refused at the first s where it does."""
    from toppra_contact import JointPath, Robot, contour_path, plan_path

    from .test_path import CIRCLE, P0, P1, P2

    joint = JointPath(Robot.from_urdf(SIGMA / "sigma.urdf", "tool"), contour_path(CIRCLE, P0, P1, P2))
    for bad in (lambda s: 1.0 - 10.0 * (s - 0.35), lambda s: np.where(s > 0.5, np.nan, 1.0)):
        with pytest.raises(TaskError, match=r"contact piece 1 asks for a normal force in .* at s = 0\.\d+ m: it must be >= 0"):
            plan_path(joint, np.array([1.0, 1.0]), bad, 200)
    with pytest.raises(DynamicsError, match="finite, increasing"):
        plan_path(joint, np.array([1.0, np.inf]), lambda s: np.ones_like(s), 200)


@pytest.mark.parametrize("key, value, text", [
    ("velocity_limit", [-0.05, -0.05], "velocity_limit must be a positive finite bound for every joint, got [-0.05, -0.05]"),
    ("velocity_limit", [0.05], "velocity_limit has 1 values for a robot with 2 joints: give one per joint"),
    ("velocity_limit", [0.05] * 3, "velocity_limit has 3 values for a robot with 2 joints: give one per joint"),
    ("velocity_limit", [0.0, 1.0], "velocity_limit must be a positive finite bound for every joint, got [0.0, 1.0]"),
    ("acceleration_limit", [1.0], "acceleration_limit has 1 values for a robot with 2 joints: give one per joint"),
    ("acceleration_limit", [np.nan, 1.0], "acceleration_limit must be a positive finite bound for every joint"),
    ("jerk_limit", [-1.0, -1.0], "jerk_limit must be a positive finite bound for every joint, got [-1.0, -1.0]"),
    ("torque_rate_limit", ["a", "b"], "torque_rate_limit must be a list of numbers, one per joint, got ['a', 'b']"),
])
def test_the_apis_joint_limits_are_checked_as_a_task_files(key, value, text):
    """plan_path's per-joint limits, as [limits] in a task file: one positive finite bound per joint, else a
    TaskError naming the argument (a negative velocity limit was squared away, one value broadcast to every
    joint, an acceleration limit's error said "torque")."""
    from toppra_contact import JointPath, Robot, contour_path, plan_path

    from .test_path import CIRCLE, P0, P1, P2

    joint = JointPath(Robot.from_urdf(SIGMA / "sigma.urdf", "tool"), contour_path(CIRCLE, P0, P1, P2))
    with pytest.raises(TaskError) as caught:
        plan_path(joint, np.array([1.0, 1.0]), lambda s: np.ones_like(s), 50, **{key: value})
    assert str(caught.value).startswith(text)


def test_the_apis_smaller_arguments_are_checked():
    """An acceleration box's error says acceleration (it said torque), a discretization that is no toppra
    DiscretizationType is said (toppra raised a non-exception), rate=True is no rate (it was 1 Hz), time_at of
    an s off the grid or nan is refused (it gave the nearest gridpoint's time, nan the start's)."""
    from toppra_contact import ExportError, JointAccelerationConstraint, JointPath, Robot, contour_path, plan_path
    from toppra_contact.planning.export import check_rate

    from .test_path import CIRCLE, P0, P1, P2

    with pytest.raises(DynamicsError, match=r"^acceleration limits must be a finite, increasing"):
        JointAccelerationConstraint([np.nan, 1.0])
    joint = JointPath(Robot.from_urdf(SIGMA / "sigma.urdf", "tool"), contour_path(CIRCLE, P0, P1, P2))
    with pytest.raises(SolverError, match=r"^discretization 'collocation': give a toppra DiscretizationType"):
        plan_path(joint, np.array([1.0, 1.0]), lambda s: np.ones_like(s), 50, discretization="collocation")
    with pytest.raises(ExportError, match=r"export rate \(--rate\) True is not a number"):
        check_rate(True, 1.0)
    plan = plan_path(joint, np.array([1.0, 1.0]), lambda s: np.ones_like(s), 50)
    assert plan.time_at(float(plan.gridpoints[7])) == plan.t_grid[7]
    for s in (0.5 * float(plan.gridpoints[7] + plan.gridpoints[8]), float("nan")):
        with pytest.raises(ExportError, match=r"s is not a gridpoint of the plan; for any time, plan\.at\(t\) gives s\(t\)$"):
            plan.time_at(s)


@pytest.mark.parametrize("make, text", [
    (lambda: ToolSpeed(-1.0, -1.0), "ToolSpeed.contact = -1.0 m/s: give a positive finite speed, or None for no cap"),
    (lambda: ToolSpeed(0.1, float("nan")), "ToolSpeed.free = nan m/s"),
    (lambda: Touchdown(0.0, 0.01), "Touchdown.speed = 0.0: give a positive finite number (m/s, m)"),
    (lambda: Touchdown(0.01, -1.0), "Touchdown.distance = -1.0"),
])
def test_process_limits_made_in_python_are_checked(make, text):
    """A tool-speed cap <= 0 made in Python was no cap at all (the plan as without it): refused, as in a task file."""
    with pytest.raises(TaskError) as caught:
        make()
    assert str(caught.value).startswith(text)


def test_direction_on_a_plane_is_refused(tmp_path, capsys):
    """A plane's contact curve is the segment from entry to exit: a direction cannot pick another one."""
    task = write_task(tmp_path, {
        ("surface", "center"): DROP, ("surface", "axis"): DROP, ("surface", "radius"): DROP, ("surface", "kind"): "plane",
        ("surface", "point"): [0.0, 1.0, 0.0], ("surface", "normal"): [0.0, -1.0, 0.0],
        ("path", "entry"): [0.1, 1.0, 0.0], ("path", "exit"): [0.3, 1.0, 0.0],
    })
    assert_one_line(*run_main(capsys, "plan", task), task, "[path] direction = 'ccw' is unknown",
                    "a plane has a unique contact curve and takes no direction: remove it")


def test_surface_keys_of_another_kind_are_refused(tmp_path, capsys):
    """A plane's 'normal' on a cylinder is an error, not ignored."""
    task = write_task(tmp_path, {("surface", "normal"): [0.0, 0.0, 1.0]})
    assert_one_line(*run_main(capsys, "plan", task), task, "[surface]: key(s) ['normal'] do not apply to kind = 'cylinder'")


NORMAL = {("path", "orientation"): "normal"}
# [path] tilt: refused at parsing, before the robot is loaded (so SIGMA's Case 1 serves)
TILT_CASES = [
    ("tilt without orientation", {("path", "tilt"): [5.0, 0.0]},
     ['[path] tilt needs orientation = "normal"', "got no orientation", 'set orientation = "normal" or remove tilt']),
    ("tilt with fixed orientation", {("path", "orientation"): "fixed", ("path", "tilt"): [5.0, 0.0]},
     ["[path] tilt needs orientation", "got orientation = 'fixed'"]),
    ("tilt of one angle", NORMAL | {("path", "tilt"): [5.0]}, ["[path] tilt: expected 2 angles [lead, side] in degrees, got 1"]),
    ("tilt of three angles", NORMAL | {("path", "tilt"): [5.0, 0.0, 1.0]}, ["[path] tilt: expected 2 angles", "got 3"]),
    ("tilt not a list", NORMAL | {("path", "tilt"): 5.0}, ["[path] tilt", "expected a list of numbers"]),
    ("tilt of strings", NORMAL | {("path", "tilt"): ["5", "0"]}, ["[path] tilt", "expected a number, got '5'"]),
    ("NaN tilt", NORMAL | {("path", "tilt"): [float("nan"), 0.0]}, ["[path] tilt", "not a finite number"]),
    ("lead at the bound", NORMAL | {("path", "tilt"): [60.0, 0.0]},
     ["[path] tilt: |lead| = 60 degrees is not below 60", "give a smaller angle, in degrees"]),
    ("side beyond the bound", NORMAL | {("path", "tilt"): [0.0, -75.0]}, ["[path] tilt: |side| = 75 degrees is not below 60"]),
    ("lead of 90 degrees", NORMAL | {("path", "tilt"): [90.0, 0.0]}, ["|lead| = 90 degrees"]),
]


@pytest.mark.parametrize("changes, fragments", [c[1:] for c in TILT_CASES], ids=[c[0] for c in TILT_CASES])
def test_tilt_errors(tmp_path, capsys, changes, fragments):
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_real_executable_exit_status_and_one_line(tmp_path):
    """The installed console script behaves as main(): a geometry and a dynamics error, status 2, one line."""
    for changes, fragment in (
        ({("path", "entry"): [0.1303, 1.05, 0.0]}, "entry point"),
        ({("contact", "normal_force"): 2.0}, "at most 1.22606 N"),
    ):
        task = write_task(tmp_path, changes)
        res = subprocess.run(CLI + ["plan", str(task)], capture_output=True, text=True)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and fragment in lines[0] and res.stdout == ""


@pytest.mark.parametrize(
    "option, target, fix",
    [("--out", "missing/plan.npz", "does not exist; make it, or give a file in a folder that does (nothing was written)"),
     ("--plot", "a_file", "it is a file, not a folder; give a folder for the outputs")],
    ids=["out", "plot"],
)
def test_output_that_cannot_be_written(tmp_path, capsys, option, target, fix):
    """An --out file in a missing directory, a --plot directory that is a file (found before planning):
    one line naming that path; the file is left as it was."""
    (tmp_path / "a_file").write_text("kept")
    task = write_task(tmp_path, {("solver", "gridpoints"): 50})
    code, lines = run_main(capsys, "plan", task, option, tmp_path / target)
    assert_one_line(code, lines, task, f"cannot write {tmp_path / target}", fix)
    assert (tmp_path / "a_file").read_text() == "kept" and not (tmp_path / "missing").exists()


# --- contact curves from points and meshes (docs/parts.md) -------------------------------------

THETAS = THETA1 + np.linspace(0.0, 0.6, 8)


def cam_rows(thetas=THETAS, normals=True) -> list[list[float]]:
    """Points (and outward normals) on Case 1's circle at the angles ``thetas``."""
    rows = []
    for theta in thetas:
        normal = [math.cos(theta), math.sin(theta), 0.0]
        rows.append(on_circle(theta) + (normal if normals else []))
    return rows


def write_curve(directory, rows, header="x,y,z,nx,ny,nz") -> str:
    path = directory / "stroke.csv"
    lines = ([header] if header else []) + [",".join(repr(float(x)) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def edited(rows, k, column, value):
    rows = [list(r) for r in rows]
    rows[k][column] = value
    return rows


def turned_back():
    """The arc forth, then back along itself: a turn of 180 degrees at its fifth point."""
    return cam_rows(np.concatenate([THETAS[:5], THETAS[3::-1] + 1e-3]))


def cornered():
    """Along the arc to its fourth point, then straight up the cylinder: a 90-degree corner there."""
    rows = cam_rows()[:4]
    return rows + [rows[-1][:2] + [0.01 * k] + rows[-1][3:] for k in (1, 2, 3)]


@pytest.mark.parametrize(
    "path, fragments",
    [
        ({"corners": "smooth"}, ["[path] corners = 'smooth' is unknown", "known: ['stop', 'round']"]),
        ({"corners": "round"}, ["corners = 'round' and corner_radius disagree", "give corner_radius = r"]),
        ({"corners": "stop", "corner_radius": 0.005}, ["corners = 'stop' and corner_radius disagree", "remove corners = 'stop'"]),
        ({"corner_radius": 0.5}, ["corner_radius = 0.5 m needs", "more than the strokes there have: give a smaller radius"]),
        ({"corner_radius": 0.0}, ["[path] corner_radius = 0: a fillet's radius is > 0 (m) and finite: give a positive radius"]),
    ],
    ids=["unknown corners", "round without radius", "stop with radius", "radius too large", "zero radius"],
)
def test_corner_errors(tmp_path, capsys, path, fragments):
    changes = {("path", k): DROP for k in ("entry", "exit", "direction")}
    changes |= {("path", "curve"): write_curve(tmp_path, cornered())} | {("path", k): v for k, v in path.items()}
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_corners_without_points(tmp_path, capsys):
    task = write_task(tmp_path, {("path", "corner_radius"): 0.01})
    assert_one_line(*run_main(capsys, "plan", task), task, "[path]: corner_radius applies to a curve fitted through points")


CURVE_CASES = [
    ("point off the surface", lambda: edited(cam_rows(), 2, 0, on_circle(THETAS[2])[0] + 0.01),
     ["[path] curve: stroke.csv line 4", "m from the surface", "put the points on the part's surface"]),
    ("normal not unit", lambda: edited(cam_rows(), 3, 3, 2.0), ["stroke.csv line 5", "not 1: give unit normals"]),
    ("normal into the part", lambda: [r[:3] + [-x for x in r[3:]] for r in cam_rows()],
     ["stroke.csv line 2", "points into the part", "give normals pointing into free space"]),
    ("normal off by degrees", lambda: [r[:3] + [r[3] * math.cos(0.05) - r[4] * math.sin(0.05), r[3] * math.sin(0.05) + r[4] * math.cos(0.05), 0.0] for r in cam_rows()],
     ["stroke.csv line 2", "degrees from the surface's", "at most 1", "check the CAM export"]),
    ("repeated point", lambda: cam_rows()[:3] + cam_rows()[2:], ["stroke.csv line 5 repeats stroke.csv line 4", "remove the repeated point"]),
    ("one point", lambda: cam_rows()[:1], ["at least 2 points, got 1", "give its entry and exit"]),
    ("doubles back", turned_back, ["stroke.csv line 6", "doubles back", "split it into two contact curves"]),
    ("bad columns", lambda: cam_rows()[:2] + [cam_rows()[2][:4]], ["stroke.csv line 4: 4 columns", "x, y, z or x, y, z, nx, ny, nz"]),
    ("not a number", lambda: cam_rows()[:2] + [["a"] * 6], ["stroke.csv line 4", "is not 6 numbers"]),
]


@pytest.mark.parametrize("rows, fragments", [c[1:] for c in CURVE_CASES], ids=[c[0] for c in CURVE_CASES])
def test_curve_file_errors(tmp_path, capsys, rows, fragments):
    rows = rows()
    path = tmp_path / "stroke.csv"
    path.write_text("x,y,z,nx,ny,nz\n" + "\n".join(",".join(str(x) for x in r) for r in rows) + "\n")
    changes = {("path", k): DROP for k in ("entry", "exit", "direction")} | {("path", "curve"): str(path)}
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_a_curve_file_not_in_utf8_names_its_line(tmp_path, capsys):
    """A CAM file with a stray Latin-1 byte on its third line: the error names the line (Python's decoder said
    only a byte offset) and what the file must hold."""
    rows = [",".join(repr(float(x)) for x in row) for row in cam_rows()]
    rows[2] += " \xe9"
    (tmp_path / "stroke.csv").write_bytes("\n".join(rows).encode("latin-1"))
    changes = {("path", k): DROP for k in ("entry", "exit", "direction")} | {("path", "curve"): "stroke.csv"}
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, "cannot read the curve file stroke.csv: line 3 is not UTF-8",
                    "give a CSV file of numbers, x, y, z[, nx, ny, nz] a line")


@pytest.mark.parametrize(
    "path, fragments",
    [
        ({"curve": "stroke.csv", "direction": "ccw"}, ["[path]: direction do not apply with curve", "remove them"]),
        ({"waypoints": [on_circle(THETA1), on_circle(THETA1 + 0.3)], "entry": on_circle(THETA1)}, ["entry do not apply with waypoints"]),
        ({"curve": "stroke.csv", "waypoints": [on_circle(THETA1), on_circle(THETA1 + 0.3)]}, ["both curve and waypoints are given: give one"]),
        ({"waypoints": [on_circle(THETA1), on_circle(THETA1 + 0.3, 0.52)]}, ["[path] waypoints: waypoints[1]", "m from the surface"]),
        ({"curve": "missing.csv"}, ["cannot read the curve file missing.csv"]),
        ({}, ["[path]: missing key 'entry'", "or give the contact curve's points (curve or waypoints)"]),
    ],
    ids=["direction with curve", "entry with waypoints", "curve and waypoints", "waypoint off", "no curve file", "no entry"],
)
def test_curve_key_errors(tmp_path, capsys, path, fragments):
    write_curve(tmp_path, cam_rows())
    changes = {("path", k): DROP for k in ("entry", "exit", "direction")}
    changes |= {("path", k): (str(tmp_path / v) if k == "curve" else v) for k, v in path.items()}
    task = write_task(tmp_path, changes)
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


@pytest.mark.parametrize("case", ["not watertight", "inward", "two bodies", "far point", "no normals", "no file", "no curve"])
def test_mesh_errors(tmp_path, capsys, case):
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=0.2, sections=360)
    mesh.apply_translation(CENTER)
    if case == "two bodies":  # a second solid overlapping the part: inside both read as free space
        block = trimesh.creation.box((0.3, 0.3, 0.3))
        block.apply_translation(CENTER + [0.5, 0.0, 0.0])
        mesh = trimesh.util.concatenate([mesh, block])
    if case == "not watertight":
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:-3], process=False)
    if case == "inward":
        mesh.invert()
    mesh.export(tmp_path / "part.stl")
    rows = cam_rows(normals=case != "no normals")
    if case == "far point":
        rows = edited(rows, 1, 0, rows[1][0] + 1e-3)
    curve = write_curve(tmp_path, rows, header="x,y,z" if case == "no normals" else "x,y,z,nx,ny,nz")
    surface = {"kind": "mesh", "file": "part.stl" if case != "no file" else "none.stl"}
    changes = {("path", k): DROP for k in ("entry", "exit", "direction")} | {("path", "curve"): curve}
    if case == "no curve":
        changes = {("path", "direction"): DROP}
    changes |= {"surface": DROP} | {("surface", k): v for k, v in surface.items()}
    task = write_task(tmp_path, changes)
    fragments = {
        "not watertight": ["[surface]: the mesh is not watertight", "give a closed mesh"],
        "inward": ["normals point inwards", "flip them"],
        "two bodies": ["[surface]: the mesh has 2 separate bodies (closed surfaces), and the bounding boxes of bodies 0 "
                       "and 1 meet", "merge them into one closed surface"],
        "far point": ["stroke.csv line 3", "from the mesh (mesh_tolerance 0.0001 m)"],
        "no normals": ["a curve on a mesh needs its normals"],
        "no file": ["[surface] file: no mesh file none.stl"],
        "no curve": ["a mesh has no contact curve of its own", "give the CAM points"],
    }[case]
    assert_one_line(*run_main(capsys, "plan", task), task, *fragments)


def test_waypoints_on_a_mesh_are_told_to_come_from_a_file(tmp_path, capsys):
    """Waypoints hold points only, and a curve on a mesh needs its normals: the error says to give a curve file
    with them (not "x, y, z, nx, ny, nz on every line", which waypoints cannot hold)."""
    text = (ROOT / "robots" / "ur5" / "sand_raster.toml").read_text()
    lines = [line for line in text.splitlines() if not line.startswith("curve")]
    text = "\n".join(lines).replace("[path]", "[path]\nwaypoints = [[0.5, 0.0, 0.3], [0.5, 0.1, 0.3]]", 1)
    task = tmp_path / "raster.toml"
    task.write_text(text)
    (tmp_path / "sand_part.stl").write_bytes((ROOT / "robots" / "ur5" / "sand_part.stl").read_bytes())
    assert_one_line(*run_main(capsys, "plan", task), task, "[path] waypoints: a curve on a mesh needs its normals",
                    'give the curve as a file, curve = "NAME.csv", with x, y, z, nx, ny, nz on every line')


def test_tilt_at_a_stop_corner_of_the_raster(tmp_path, capsys):
    """The shipped raster with its corners stopped, not rounded: a tilted tool would spin in place, said, not done."""
    text = (ROOT / "robots" / "ur5" / "sand_raster.toml").read_text()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("corner_radius"))
    task = tmp_path / "raster.toml"
    task.write_text(text)
    for name in ("sand_raster.csv", "sand_part.stl"):
        (tmp_path / name).write_bytes((ROOT / "robots" / "ur5" / name).read_bytes())
    assert_one_line(*run_main(capsys, "plan", task), task, "tilt at the corner s = ", "turn in place by 90 degrees",
                    "round the corner")


def test_normal_orientation_turning_too_far_along_a_fitted_curve(tmp_path, capsys):
    """Untilted along a fitted curve the tool turns by the smallest rotation from the entry normal: not past 150 degrees."""
    angles = np.radians(np.linspace(-80.0, 80.0, 33))
    points = [[0.55, 0.15 * math.sin(a), 0.1 + 0.15 * math.cos(a)] for a in angles]
    text = (ROOT / "docs" / "examples" / "panda_polish_sphere_second_order.toml").read_text()
    kept = [line for line in text.splitlines() if not line.startswith(("entry", "exit", "direction"))]
    text = "\n".join(kept).replace("[path]", f"[path]\nwaypoints = {points}", 1)
    task = tmp_path / "arc.toml"
    task.write_text(text)
    assert_one_line(*run_main(capsys, "plan", task), task, "its normal turns by 160 degrees from the piece's start",
                    "at most 150 without a tilt", "split the curve")
