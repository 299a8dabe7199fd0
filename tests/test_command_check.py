"""``toppra-contact check`` and ``check_trajectory``: a trajectory as a controller sees its command stream.

The closed forms: a position sequence built by summing a chosen jerk sequence three times has
exactly that jerk as its third backward difference, so its jerk, acceleration and velocity at
every row are known by hand (an S-curve: jerk +J for n rows, -J for n rows, ... gives
acceleration k J h and velocity J h^2 k (k + 1) / 2 over its first n rows); torques are checked
against g(q) from Pinocchio's RNEA called here.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from toppra_contact import JointLimits, Robot, TrajectoryError, check_trajectory, load_task, plan_contour
from toppra_contact.exceptions import TaskError
from toppra_contact.analysis.command_check import TOLERANCE
from toppra_contact.cli import main
from toppra_contact.constraints.presets import preset
from toppra_contact.planning.export import joint_trajectory

from .conftest import PANDA_TASK, SIGMA

RATE, H = 1000.0, 1e-3
J = 2000.0  # rad/s^3 of the synthetic S-curve
N_RAMP = 20  # rows of +J: the acceleration reaches N_RAMP J h = 40 rad/s^2


def integrate(jerk: np.ndarray, q0: float = 0.0) -> np.ndarray:
    """q whose backward differences at step H are this jerk (row 0 at rest: jerk[0] = 0)."""
    a = H * np.cumsum(jerk)
    v = H * np.cumsum(a)
    return q0 + H * np.cumsum(v)


def s_curve(cruise: int = 10) -> np.ndarray:
    """Rest, jerk +J, -J (acceleration up and down), cruise, -J, +J: back to rest, from row 0 to the last."""
    up = np.r_[0.0, np.full(N_RAMP, J), np.full(N_RAMP, -J)]
    jerk = np.r_[up, np.zeros(cruise), -up[1:]]
    return integrate(jerk)


def panda_rest() -> tuple[Robot, np.ndarray]:
    p = preset("franka_panda")
    robot = Robot.from_example_robot_data(p.example_robot_data, p.frame)
    return robot, robot.q_reference.copy()


def gravity(robot: Robot, q: np.ndarray) -> np.ndarray:
    return pin.rnea(robot.model, robot.model.createData(), q, np.zeros_like(q), np.zeros_like(q)).copy()


def on_joint(values: np.ndarray, q0: np.ndarray, joint: int) -> np.ndarray:
    """Rows of q: q0 everywhere, ``values`` added on one joint."""
    q = np.tile(q0, (values.size, 1))
    q[:, joint] += values
    return q


def limits(**given) -> JointLimits:
    return JointLimits(torque=np.full(7, 1e6), **given)


# --- closed forms --------------------------------------------------------------------------------


def test_the_s_curves_jerk_acceleration_and_velocity_are_the_closed_forms():
    robot, q0 = panda_rest()
    q = on_joint(s_curve(), q0, 1)
    peaks = check_trajectory({"t": np.arange(q.shape[0]) * H, "q": q}, limits(jerk=np.full(7, J)), robot)
    assert peaks.passed and peaks.rate == pytest.approx(RATE, rel=1e-12)
    assert abs(peaks.peaks["jerk"].value) == pytest.approx(J, rel=1e-6) and peaks.peaks["jerk"].joint == "panda_joint2"
    # just below the jerk: the first row that moves fails, at t = h, with the value J
    first = check_trajectory({"rate": RATE, "q": q}, limits(jerk=np.full(7, J * (1 - 1e-4))), robot).first_violation
    assert (first.quantity, first.joint, first.t) == ("jerk", "panda_joint2", pytest.approx(H, abs=1e-15))
    assert first.value == pytest.approx(J, rel=1e-6) and first.limit == J * (1 - 1e-4)
    # acceleration k J h on rows k <= N_RAMP: a limit of 7.5 J h is first broken at row 8, by 8 J h
    first = check_trajectory({"rate": RATE, "q": q}, limits(acceleration=np.full(7, 7.5 * J * H)), robot).first_violation
    assert first.quantity == "acceleration" and first.t == pytest.approx(8 * H, abs=1e-15)
    assert first.value == pytest.approx(8 * J * H, rel=1e-6)
    # velocity J h^2 k (k + 1) / 2: a limit of 50 J h^2 lies between rows 9 (45) and 10 (55)
    first = check_trajectory({"rate": RATE, "q": q}, limits(velocity=np.full(7, 50 * J * H**2)), robot).first_violation
    assert first.quantity == "velocity" and first.t == pytest.approx(10 * H, abs=1e-15)
    assert first.value == pytest.approx(55 * J * H**2, rel=1e-6)


def test_the_stop_after_the_last_row_is_checked():
    """A file that ends moving: the controller holds the last q, so q'' = -v / h one tick after the last row."""
    robot, q0 = panda_rest()
    half = np.r_[0.0, np.full(N_RAMP, J), np.full(N_RAMP, -J)]  # up to a cruise speed, and the file ends
    q = on_joint(integrate(half), q0, 3)
    speed = N_RAMP**2 * J * H**2  # the velocity the ramp ends at
    result = check_trajectory({"rate": RATE, "q": q}, limits(acceleration=np.full(7, N_RAMP * J * H * 1.01)), robot)
    first = result.first_violation
    assert first.quantity == "acceleration" and first.joint == "panda_joint4"
    assert first.t == pytest.approx(q.shape[0] * H, abs=1e-12)  # one tick after the last row
    assert first.value == pytest.approx(-speed / H, rel=1e-6)


def test_positions_beyond_the_joint_limits():
    robot, q0 = panda_rest()
    upper = preset("franka_panda").position[0, 1]
    q = on_joint(np.linspace(0.0, 1.0, 101), q0, 0)
    q[:, 0] = np.linspace(upper - 0.5, upper + 0.5, 101)  # crosses q_max at row 50
    q[50, 0] = upper  # at the bound: within
    # at 10 Hz, 0.1 rad/s and 1 rad/s^2 from rest: only the position breaks a limit
    first = check_trajectory({"rate": 10.0, "q": q}, "franka_panda", robot).first_violation
    assert first.quantity == "position" and first.joint == "panda_joint1" and first.t == pytest.approx(5.1)
    assert first.limit == upper and first.value == q[51, 0]


def test_the_tolerance_is_a_ratio_of_one_plus_a_millionth():
    robot, q0 = panda_rest()
    q = on_joint(s_curve(), q0, 1)
    inside = check_trajectory({"rate": RATE, "q": q}, limits(jerk=np.full(7, J / (1 + 0.5 * TOLERANCE))), robot)
    outside = check_trajectory({"rate": RATE, "q": q}, limits(jerk=np.full(7, J / (1 + 2 * TOLERANCE))), robot)
    assert TOLERANCE == 1e-6 and inside.passed and not outside.passed


def test_rounding_of_the_values_is_no_violation_but_a_real_excess_is():
    """A small jerk limit (2 m/s^3, SIGMA's scale) at 1 kHz: 8 ulps of rounding in q, amplified by the third
    difference (8 x 8 eps |q| / h^3 = 1.4e-5 m/s^3, 7e-6 of the limit, beyond 1 + TOLERANCE), pass within
    the rounding floor; a jerk 1e-4 beyond the limit fails."""
    robot, q0 = panda_rest()
    small = 2.0
    up = np.r_[0.0, np.full(N_RAMP, small), np.full(N_RAMP, -small)]
    clean = integrate(np.r_[up, np.zeros(10), -up[1:]], q0=1.0)  # rest to rest, as s_curve()
    rng = np.random.default_rng(0)
    noisy = clean + rng.choice([-8.0, 8.0], clean.size) * np.spacing(clean)
    ratio = np.abs(np.diff(np.r_[np.full(3, noisy[0]), noisy], n=3) / H**3).max() / small
    assert ratio > 1.0 + TOLERANCE  # the noise alone is beyond the ratio's tolerance
    assert check_trajectory({"rate": RATE, "q": on_joint(noisy, q0, 1)}, limits(jerk=np.full(7, small)), robot).passed
    beyond = check_trajectory({"rate": RATE, "q": on_joint(clean, q0, 1)}, limits(jerk=np.full(7, small / (1 + 1e-4))), robot)
    assert not beyond.passed and beyond.first_violation.quantity == "jerk"


def test_torque_rate_from_the_holding_torque_before_the_first_row():
    """Not gravity compensated (UR5): the command before the first row is g(q0); holding still is no change."""
    p = preset("universal_robots_ur5")
    robot = Robot.from_example_robot_data(p.example_robot_data, p.frame)
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    g = gravity(robot, q0)
    rest = {"rate": RATE, "q": np.tile(q0, (5, 1)), "tau": np.tile(g, (5, 1))}
    rate_limit = JointLimits(torque=p.limits["torque"], torque_rate=np.full(6, 1000.0))
    assert check_trajectory(rest, rate_limit, robot).passed
    ramp = dict(rest, tau=np.tile(g, (5, 1)) + np.outer(np.arange(5), [0, 2.0, 0, 0, 0, 0]))  # +2 N m a tick
    first = check_trajectory(ramp, rate_limit, robot).first_violation
    assert (first.quantity, first.joint, first.t) == ("torque_rate", "shoulder_lift_joint", pytest.approx(H))
    assert first.value == pytest.approx(2000.0, rel=1e-9)
    # the preset itself has no torque-rate limit (UR publishes none): only the torque is checked
    result = check_trajectory(dict(rest, tau=np.zeros((5, 6))), "universal_robots_ur5", robot)
    assert result.passed and "torque_rate" in result.unchecked and result.peaks["torque"].value == 0.0


def test_gravity_compensated_command_starts_at_zero():
    """A Franka takes tau - g(q), from a zero command: holding still is tau = g(q); tau = 0 commands -g(q) at once."""
    robot, q0 = panda_rest()
    g = gravity(robot, q0)
    assert np.all(np.abs(g) < preset("franka_panda").limits["torque"])  # so the torque itself passes
    q = np.tile(q0, (4, 1))
    assert check_trajectory({"rate": RATE, "q": q, "tau": np.tile(g, (4, 1))}, "franka_panda", robot).passed
    first = check_trajectory({"rate": RATE, "q": q, "tau": np.zeros((4, 7))}, "franka_panda", robot).first_violation
    joint = int(np.flatnonzero(np.abs(g) * RATE > 1000.0 * (1 + TOLERANCE))[0])
    assert (first.quantity, first.t, first.joint) == ("torque_rate", 0.0, f"panda_joint{joint + 1}")
    assert first.value == pytest.approx(-g[joint] * RATE, rel=1e-9)
    # a tau_cmd column is the command itself: zero, whatever tau says
    cmd = {"rate": RATE, "q": q, "tau": np.zeros((4, 7)), "tau_cmd": np.zeros((4, 7))}
    assert check_trajectory(cmd, "franka_panda", robot).passed


# --- files: the same trajectory as CSV, JSON and YAML ---------------------------------------------


def write_csv(path, t, names, q, tau=None):
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["t"] + [f"q_{n}" for n in names] + ([f"tau_{n}" for n in names] if tau is not None else []))
        for k in range(t.size):
            writer.writerow([repr(float(t[k]))] + q[k].tolist() + (tau[k].tolist() if tau is not None else []))
    return path


@pytest.fixture
def s_curve_files(tmp_path):
    robot, q0 = panda_rest()
    q = on_joint(s_curve(), q0, 1)
    g = np.array([gravity(robot, row) for row in q])
    names = list(preset("franka_panda").joints)
    t = np.arange(q.shape[0]) / RATE
    ns = np.arange(q.shape[0]) * 1_000_000
    message = joint_trajectory(names, {"q": q, "qd": 0 * q, "qdd": 0 * q, "tau": g}, ns)
    (tmp_path / "s.json").write_text(json.dumps(message))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(message))
    write_csv(tmp_path / "s.csv", t, names, q, g)
    return tmp_path


@pytest.mark.parametrize("suffix", ["csv", "json", "yaml"])
def test_every_format_gives_the_same_check(s_curve_files, suffix):
    result = check_trajectory(s_curve_files / f"s.{suffix}", "franka_panda")
    assert result.rows == 2 * 2 * N_RAMP + 10 + 1 and result.rate == pytest.approx(RATE, rel=1e-12)
    assert not result.passed and result.first_violation.quantity == "acceleration"  # 40 rad/s^2 > 7.5
    assert abs(result.peaks["jerk"].value) == pytest.approx(J, rel=1e-6)  # +J or -J: a tie
    assert result.peaks["torque"].value == pytest.approx(0.0, abs=1e-9)  # tau = g(q): a zero command
    reference = check_trajectory(s_curve_files / "s.csv", "franka_panda")
    assert result.first_violation == reference.first_violation


def test_joints_in_another_order_are_reordered(s_curve_files):
    message = json.loads((s_curve_files / "s.json").read_text())
    order = [6, 0, 1, 2, 3, 4, 5]
    message["joint_names"] = [message["joint_names"][k] for k in order]
    for point in message["points"]:
        for key in ("positions", "effort"):
            point[key] = [point[key][k] for k in order]
    (s_curve_files / "r.json").write_text(json.dumps(message))
    assert check_trajectory(s_curve_files / "r.json", "franka_panda") == dataclasses.replace(
        check_trajectory(s_curve_files / "s.json", "franka_panda"), source=str(s_curve_files / "r.json")
    )


# --- the command line: every exit status --------------------------------------------------------


def run(capsys, *args):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err.strip().splitlines()


def test_exit_0_for_an_exported_plan_against_its_own_task(tmp_path, capsys, case2_plan):
    """Our export round-trips: SIGMA's plan, at 250 Hz, keeps its own 1 N limits row by row."""
    for suffix in ("csv", "json", "yaml"):
        path = tmp_path / f"c2.{suffix}"
        case2_plan.export(path, 250.0)
        code, out, err = run(capsys, "check", path, "--task", SIGMA / "case2.toml")
        assert code == 0 and err == [], err
        assert f"{path}: {int(np.ceil(case2_plan.tf * 250)) + 1} rows at 250 Hz, within the limits" in out
    code, out, _ = run(capsys, "check", tmp_path / "c2.csv", "--task", SIGMA / "case2.toml", "--json")
    answer = json.loads(out)
    assert code == 0 and answer["passed"] and answer["first_violation"] is None
    assert answer["peaks"]["torque"]["ratio"] <= 1 + TOLERANCE and answer["peaks"]["torque"]["ratio"] > 0.99
    assert set(answer["unchecked"]) == {"velocity", "acceleration", "jerk", "torque_rate"}


def test_exit_3_names_the_first_violation_in_one_line(s_curve_files, capsys):
    code, out, err = run(capsys, "check", s_curve_files / "s.csv", "--limits", "franka_panda")
    assert code == 3 and len(err) == 1, err
    # acceleration k J h = 2 k rad/s^2 on panda_joint2 first exceeds 7.5 rad/s^2 at row 4, t = 4 ms
    assert err[0] == (
        f"toppra-contact: warning: {s_curve_files / 's.csv'}: breaks the limits of franka_panda first at t = 0.004 s: "
        "acceleration of panda_joint2 = 8 rad/s^2, limit 7.5 rad/s^2 (1.067 of it): the robot would abort this motion"
    )
    assert "NOT within the limits of franka_panda" in out
    code, out, err = run(capsys, "check", s_curve_files / "s.yaml", "--limits", "franka_panda", "--json")
    answer = json.loads(out)
    assert code == 3 and not answer["passed"] and answer["first_violation"]["t"] == pytest.approx(0.004)


def bad_files(tmp_path):
    names = list(preset("franka_panda").joints)
    q = np.zeros((5, 7))
    t = np.arange(5) / RATE
    cases = {}
    cases["no q columns"] = (write_csv(tmp_path / "noq.csv", t, [], np.zeros((5, 0))), "no q_<joint> columns")
    (tmp_path / "not.csv").write_text("t,q_panda_joint1\n0.0,abc\n")
    cases["not a number"] = (tmp_path / "not.csv", "line 2, column q_panda_joint1: 'abc' is not a number")
    uneven = t.copy()
    uneven[3] += 2e-4
    cases["non-uniform rate"] = (write_csv(tmp_path / "uneven.csv", uneven, names, q), "not at a uniform rate: row 3 (line 5 of the file) at t = 0.0032 s")
    # a row dropped from a 1 kHz stream: the row after the gap is named, with its step and the file's
    gap = np.delete(np.arange(200) / RATE, 100)
    cases["a row missing"] = (write_csv(tmp_path / "gap.csv", gap, names, np.zeros((199, 7))),
                              "not at a uniform rate: row 100 (line 102 of the file) at t = 0.101 s comes 0.002 s after "
                              "the one before it, where the file's step is 0.001 s (1000 Hz)")
    cases["wrong joints"] = (write_csv(tmp_path / "six.csv", t, names[:6], q[:, :6]), "are not the robot's")
    (tmp_path / "not_t.csv").write_text("time,q_a\n0,1\n")
    cases["no t column"] = (tmp_path / "not_t.csv", "no column 't'")
    cases["missing file"] = (tmp_path / "missing.csv", "cannot read the trajectory file")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00")
    cases["binary file"] = (tmp_path / "binary.csv", "not a text file")
    (tmp_path / "t.txt").write_text("")
    cases["unknown suffix"] = (tmp_path / "t.txt", "names no trajectory format")
    (tmp_path / "bad.json").write_text("{")
    cases["bad JSON"] = (tmp_path / "bad.json", "not valid JSON")
    (tmp_path / "nopoints.yaml").write_text("joint_names: [a]\n")
    cases["no points"] = (tmp_path / "nopoints.yaml", "no 'points' list")
    write_csv(tmp_path / "one.csv", t[:1], names, q[:1])
    cases["one row"] = (tmp_path / "one.csv", "1 row(s): a rate needs two times or more")
    return cases


CASES = ["no q columns", "not a number", "non-uniform rate", "a row missing", "wrong joints", "no t column", "missing file", "binary file",
         "unknown suffix", "bad JSON", "no points", "one row"]


@pytest.mark.parametrize("case", CASES)
def test_exit_2_for_a_bad_file_in_one_line_naming_it(tmp_path, capsys, case):
    path, fragment = bad_files(tmp_path)[case]
    code, out, err = run(capsys, "check", path, "--limits", "franka_panda")
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"toppra-contact: error: {path}"), err[0]
    assert fragment in err[0], err[0]
    assert "np." not in err[0], err[0]  # numbers as numbers, not NumPy's repr


def spoiled_csv(source, target, line: int, column: str, cell: str, extra: str | None = None):
    """A copy of a CSV with the cell at ``line`` (counted from 1, the header's included) of ``column`` set to ``cell``;
    with ``extra``, a column of that name (zeros) added first, one a controller gets but check has no limit for."""
    rows = list(csv.reader(source.read_text().splitlines()))
    if extra is not None:
        rows = [rows[0] + [extra]] + [row + ["0.0"] for row in rows[1:]]
    rows[line - 1][rows[0].index(column)] = cell
    with open(target, "w", newline="") as stream:
        csv.writer(stream).writerows(rows)
    return target


NOT_FINITE = "is not a finite number: every value of a trajectory for a robot must be one; re-export the plan or fix that"


@pytest.mark.parametrize("column, line, cell, extra", [
    ("q_panda_joint2", 3, "nan", None),  # one joint of one row: the rows all-nan alone were found (an IndexError)
    ("tau_panda_joint4", 5, "inf", None),
    ("q_panda_joint7", 61, "-inf", None),  # the last row
    ("t", 3, "nan", None),  # it said "t at column 1", a row counted from 0
    ("qd_panda_joint1", 4, "nan", "qd_panda_joint1"),  # not checked against a limit, but run streams it
    ("normal_force", 2, "inf", "normal_force"),
])
def test_exit_2_for_one_non_finite_cell_naming_its_line_and_column(s_curve_files, capsys, column, line, cell, extra):
    """One nan or inf among finite values, in any column: one line naming the file's line and the column, status 2."""
    path = spoiled_csv(s_curve_files / "s.csv", s_curve_files / "bad.csv", line, column, cell, extra)
    code, out, err = run(capsys, "check", path, "--limits", "franka_panda")
    assert code == 2 and out == "", out
    assert err == [f"toppra-contact: error: {path} line {line}, column {column}: '{cell}' {NOT_FINITE} row"]
    with pytest.raises(TrajectoryError, match=rf"^{re.escape(str(path))} line {line}, column {column}: '{cell}' is not a finite"):
        check_trajectory(path, "franka_panda")


def test_the_line_named_is_the_files_with_blank_lines_skipped(s_curve_files, capsys):
    """Blank lines are no rows, but they are lines of the file: the one named is the line an editor shows."""
    lines = (s_curve_files / "s.csv").read_text().splitlines()
    cells = lines[3].split(",")
    lines[3] = ",".join([cells[0], "nan", *cells[2:]])  # line 4: q_panda_joint1
    (s_curve_files / "blank.csv").write_text("\n".join([lines[0], "", *lines[1:]]) + "\n")
    code, _, err = run(capsys, "check", s_curve_files / "blank.csv", "--limits", "franka_panda")
    assert code == 2 and err == [f"toppra-contact: error: {s_curve_files / 'blank.csv'} line 5, column q_panda_joint1: "
                                 f"'nan' {NOT_FINITE} row"]


@pytest.mark.parametrize("suffix, spoil, place", [
    ("json", lambda m: m["points"][3]["positions"].__setitem__(1, float("nan")), "point 3, positions[1] (panda_joint2): nan"),
    ("yaml", lambda m: m["points"][7]["effort"].__setitem__(0, float("inf")), "point 7, effort[0] (panda_joint1): inf"),
    ("json", lambda m: m["points"][0]["velocities"].__setitem__(6, float("-inf")),  # not checked, but a controller's
     "point 0, velocities[6] (panda_joint7): -inf"),
    ("json", lambda m: m.setdefault("toppra_contact", {}).__setitem__("normal_force", [0.0] * 5 + [float("nan")]),
     "point 5, toppra_contact.normal_force: nan"),
])
def test_exit_2_for_one_non_finite_value_of_a_ros_message_naming_its_point_and_field(s_curve_files, capsys, suffix, spoil,
                                                                                     place):
    """JSON's NaN and Infinity, YAML's .nan and .inf: one line naming the point (counted from 0, as ``points``) and field."""
    message = json.loads((s_curve_files / "s.json").read_text())
    spoil(message)
    path = s_curve_files / f"bad.{suffix}"
    path.write_text(json.dumps(message) if suffix == "json" else yaml.safe_dump(message))
    code, out, err = run(capsys, "check", path, "--limits", "franka_panda")
    assert code == 2 and out == "", out
    assert err == [f"toppra-contact: error: {path} {place} {NOT_FINITE} value"]


def test_exit_2_for_an_unknown_preset_or_a_bad_task_or_no_limits(s_curve_files, tmp_path, capsys):
    code, _, err = run(capsys, "check", s_curve_files / "s.csv", "--limits", "kuka_iiwa")
    assert code == 2 and len(err) == 1 and '--limits = "kuka_iiwa" is unknown; known presets: franka_fr3, franka_panda' in err[0]
    (tmp_path / "task.toml").write_text("[robot\n")
    code, _, err = run(capsys, "check", s_curve_files / "s.csv", "--task", tmp_path / "task.toml")
    assert code == 2 and len(err) == 1 and err[0].startswith(f"toppra-contact: error: {tmp_path / 'task.toml'}: not valid TOML")
    with pytest.raises(SystemExit) as exc:
        main(["check", str(s_curve_files / "s.csv")])
    assert exc.value.code == 2 and "one of the arguments --task --limits is required" in capsys.readouterr().err


# --- the shipped Panda task, planned second order, against the Panda's published limits -------------


@pytest.fixture(scope="module")
def shipped_panda_check(tmp_path_factory):
    path = tmp_path_factory.mktemp("panda") / "polish.csv"
    plan_contour(load_task(PANDA_TASK)).export(path, 1000.0)
    return check_trajectory(path, "franka_panda")


def test_the_shipped_panda_plan_fails_the_panda_at_1_khz(shipped_panda_check):
    """Issue 22's table: the bang-bang plan's first command already breaks the Panda's limits.

    At t = 0 the command tau - g(q) = M q'' on joint 2 is 109 N m (limit 87: the plan bounds tau,
    not the command); its acceleration peaks near 64 rad/s^2 (8.6 x 7.5), its jerk near 40 700
    rad/s^3 (11 x 3750) and its torque rate near 144 000 N m/s (144 x 1000), all on joint 2.
    """
    result = shipped_panda_check
    first = result.first_violation
    assert (first.t, first.quantity, first.joint) == (0.0, "torque", "panda_joint2")
    assert 1.15 < first.ratio < 1.35
    peaks = result.peaks
    assert {peaks[k].joint for k in ("acceleration", "jerk", "torque_rate")} == {"panda_joint2"}
    assert 7.0 < peaks["acceleration"].ratio < 10.0
    assert 8.0 < peaks["jerk"].ratio < 14.0
    assert 100.0 < peaks["torque_rate"].ratio < 200.0
    assert peaks["velocity"].ratio <= 1 + TOLERANCE and peaks["position"].ratio < 1.0  # what it plans for, it keeps


def test_the_panda_plan_with_its_published_lower_order_limits_fails_only_third_order(tmp_path):
    """Franka's torque (on the command), velocity and acceleration planned, second order: those pass, jerk and
    torque rate do not (issue 22: about 6200 rad/s^3 and 20 300 N m/s at the default grid)."""
    task = dataclasses.replace(load_task(PANDA_TASK), preset="franka_panda", torque_limit=preset("franka_panda").limits["torque"],
                               acceleration_limit=preset("franka_panda").limits["acceleration"])
    plan = plan_contour(task, 400)
    assert plan.gravity_compensated
    plan.export(tmp_path / "f.csv", 1000.0)
    result = check_trajectory(tmp_path / "f.csv", "franka_panda")
    for quantity in ("position", "velocity", "acceleration", "torque"):
        assert result.peaks[quantity].ratio <= 1 + TOLERANCE, result.peaks[quantity]
    assert result.first_violation.quantity in ("jerk", "torque_rate")
    assert 1.2 < result.peaks["jerk"].ratio < 3.0
    assert 10.0 < result.peaks["torque_rate"].ratio < 40.0


def test_a_file_from_another_planner_without_torques_gets_its_motion_checked(tmp_path):
    """Only q and t, as a path planner without dynamics writes them: the torque checks say why they are skipped."""
    robot, q0 = panda_rest()
    q = on_joint(s_curve(), q0, 1)
    write_csv(tmp_path / "other.csv", np.arange(q.shape[0]) / RATE, list(preset("franka_panda").joints), q)
    result = check_trajectory(tmp_path / "other.csv", "franka_panda")
    assert result.unchecked == {"torque": "no torque columns in the file", "torque_rate": "no torque columns in the file"}
    assert abs(result.peaks["jerk"].value) == pytest.approx(J, rel=1e-6)  # +J or -J: a tie


def test_a_bad_array_is_a_trajectory_error():
    with pytest.raises(TrajectoryError, match="q has shape"):
        check_trajectory({"rate": RATE, "q": np.zeros(5)}, "franka_panda")


# --- the FR3's velocity bounds that depend on the position -------------------------------------


def fr3_rest() -> tuple[Robot, np.ndarray]:
    p = preset("franka_fr3")
    robot = p.load_robot()
    return robot, 0.5 * (p.position[:, 0] + p.position[:, 1])


def test_fr3_velocity_bounds_are_frankas_formula_by_hand():
    """Joint 1 of the FR3 at q = 2.7 rad: min(2.62, -0.30 + sqrt(12 (2.7501 - 2.7))) = 0.475371 rad/s up,
    max(-2.62, 0.30 - sqrt(12 (2.7501 + 2.7))) = -2.62 down (libfranka 0.15.0, rate_limiting.h); in the
    middle of every range the constant maxima; at the upper end of its range (the published position limit)
    a joint is all but stopped (under 0.005 rad/s: the formula's zero lies up to 8 mrad beyond it)."""
    p = preset("franka_fr3")
    q = p.position.mean(axis=1)
    q[0] = 2.7
    lower, upper = p.velocity_bounds.at(q)
    assert upper[0] == pytest.approx(-0.30 + np.sqrt(12.0 * 0.0501), rel=1e-12) and lower[0] == -2.62
    assert np.array_equal(upper[1:], p.limits["velocity"][1:]) and np.array_equal(lower[1:], -p.limits["velocity"][1:])
    lower, upper = p.velocity_bounds.at(p.position[:, 1])
    assert np.all(upper < 0.005) and np.all(lower < -2.0)


def test_fr3_check_refuses_a_speed_near_the_end_of_a_range_that_it_passes_in_the_middle():
    """The same S-curve on joint 1 (peak 0.88 rad/s, a third of the constant 2.62): in the middle of the range
    it passes; ending at 2.7 rad, where the bound is 0.475 rad/s and falls to 0 at 2.7501, it fails on velocity,
    the limit reported being the bound at that row, below the constant maximum."""
    robot, middle = fr3_rest()
    motion = s_curve(cruise=400)
    peak = np.diff(motion).max() / H
    assert 0.8 < peak < 0.9
    given = limits(velocity=np.full(7, 2.62), jerk=np.full(7, J), acceleration=np.full(7, 50.0))
    bounds = preset("franka_fr3").velocity_bounds
    free = dataclasses.replace(given, velocity_bounds=bounds)
    q = on_joint(motion, middle, 0)
    assert check_trajectory({"rate": RATE, "q": q}, free, robot).passed
    near = on_joint(motion - motion[-1] + 2.7, middle, 0)
    result = check_trajectory({"rate": RATE, "q": near}, free, robot)
    first = result.first_violation
    assert (first.quantity, first.joint) == ("velocity", "fr3_joint1")
    assert first.limit < 0.9 and first.value > first.limit * (1.0 + TOLERANCE)
    assert check_trajectory({"rate": RATE, "q": near}, given, robot).passed  # the constant limit alone lets it by


def test_check_limits_franka_fr3_holds_the_velocity_bounds():
    """Through the preset's name, as `check --limits franka_fr3`: a move of joint 1 within the FR3's jerk
    (1000 of 5000 rad/s^3) and acceleration (10 rad/s^2) to 0.9 rad/s and back to rest passes in the middle
    of the range and fails on velocity ending at 2.7 rad (bound 0.475 rad/s there)."""
    robot, middle = fr3_rest()
    ramp = np.r_[np.full(10, 1000.0), np.zeros(80), np.full(10, -1000.0)]  # acceleration up to 10, held, down
    motion = integrate(np.r_[0.0, ramp, np.zeros(50), -ramp])
    assert np.diff(motion).max() / H == pytest.approx(0.9, rel=0.02)
    assert check_trajectory({"rate": RATE, "q": on_joint(motion, middle, 0)}, "franka_fr3", robot).passed
    first = check_trajectory({"rate": RATE, "q": on_joint(motion - motion[-1] + 2.7, middle, 0)}, "franka_fr3",
                             robot).first_violation
    assert (first.quantity, first.joint) == ("velocity", "fr3_joint1") and first.limit < 0.9


# --- arrays and JointLimits from Python: held to what a file and a task are held to -----------------------------


@pytest.fixture(scope="module")
def case1():
    """SIGMA's Case 1 task (two joints x, y; |F| <= 1) and a trajectory at rest in its workspace, 20 rows at 100 Hz."""
    return load_task(SIGMA / "case1.toml"), np.tile([0.3, 0.5], (20, 1))


@pytest.mark.parametrize("given, says", [
    ({"torque": np.array([-1.0, -1.0])}, "JointLimits torque (|tau_i| <= torque_i; or a [lower, upper] pair per joint) "
                                         "must be a positive finite bound for every joint, got [-1.0, -1.0]"),
    ({"torque": [np.nan, np.nan]}, "must be a positive finite bound for every joint, got [nan, nan]"),
    ({"torque": [1.0, np.inf]}, "must be a positive finite bound for every joint"),
    ({"torque": [1.0, 1.0], "velocity": [0.0, 0.0]}, "JointLimits velocity must be a positive finite bound for every joint"),
    ({"torque": [1.0, 1.0], "jerk": [1.0, -1.0]}, "JointLimits jerk must be a positive finite bound"),
    ({"torque": [1.0, 1.0], "torque_rate": [np.nan, 1.0]}, "JointLimits torque_rate must be a positive finite bound"),
    ({"torque": [1.0, 1.0], "acceleration": [1.0, 1.0, 1.0]}, "JointLimits acceleration has 3 values for 2 joints"),
    ({"torque": [[1.0, -1.0], [-1.0, 1.0]]}, "JointLimits torque as a [lower, upper] box per joint must be finite with "
                                            "lower < upper"),
    ({"torque": [[[1.0]]]}, "JointLimits torque must be one bound per joint, shape (nq,), or a [lower, upper] pair"),
    ({"torque": ["1", "1"]}, "JointLimits torque must be a list of numbers, one per joint"),
    ({"torque": None}, "JointLimits torque must be a list of numbers, one per joint"),
    ({"torque": [1.0, 1.0], "position": [[0.0, 1.0]]}, "JointLimits position has shape (1, 2): give a [lower, upper] pair"),
    ({"torque": [1.0, 1.0], "position": [[1.0, 0.0], [0.0, 1.0]]}, "JointLimits position must be [lower, upper] with "
                                                                  "lower <= upper"),
    ({"torque": [1.0, 1.0], "position": [[np.nan, 1.0], [0.0, 1.0]]}, "JointLimits position must be"),
    ({"torque": [1.0, 1.0], "gravity_compensated": "no"}, "JointLimits gravity_compensated must be True or False"),
])
def test_joint_limits_refuse_bounds_that_would_pass_anything(given, says):
    """The audit's cases: torque -1 passed a trajectory at 100 N with a ratio of -100, torque nan passed it
    (inf > nan is false), velocity 0 passed with divide-by-zero warnings. Now a TaskError when they are made."""
    with pytest.raises(TaskError) as error:
        JointLimits(**given)
    assert says in str(error.value)


def test_joint_limits_take_lists_and_a_torque_box(case1):
    """A list becomes an array (``JointLimits(torque=[1, 1])`` was an AttributeError in check_trajectory); a torque
    box [lower, upper] per joint is checked as a box, as plan_path takes one."""
    task, q = case1
    listed = JointLimits(torque=[1, 1], velocity=(2, 2))
    assert isinstance(listed.torque, np.ndarray) and listed.torque.dtype == float and listed.nq == 2
    assert check_trajectory({"q": q, "rate": 100, "tau": np.full((20, 2), 0.5)}, listed, task.load_robot()).passed
    box = JointLimits(torque=[[0.0, 1.0], [0.6, 0.9]])
    first = check_trajectory({"q": q, "rate": 100, "tau": np.full((20, 2), 0.5)}, box, task.load_robot()).first_violation
    assert (first.quantity, first.joint, first.limit, first.t) == ("torque", "y", 0.6, 0.0)
    with pytest.raises(TaskError, match="the JointLimits are for 3 joints, the robot sigma.urdf has 2"):
        check_trajectory({"q": q, "rate": 100}, JointLimits(torque=[1, 1, 1]), task.load_robot())


def test_a_margin_keeps_the_limits_valid():
    """A Margin scales JointLimits through dataclasses.replace, which checks them again: (0, 1] keeps them positive."""
    from toppra_contact.constraints.margin import Margin

    scaled = Margin.read("[limits] margin", 0.5).scaled(JointLimits(torque=[2.0, 4.0], acceleration=[1.0, 1.0]))
    assert scaled.torque.tolist() == [1.0, 2.0] and scaled.acceleration.tolist() == [0.5, 0.5]


def test_a_ratio_that_is_nan_fails():
    """The comparison that finds a violation fails a NaN: ``ratio > allowed`` was false for one."""
    from toppra_contact.analysis.command_check import _peaks_and_first

    values = np.array([[0.5, 0.5], [0.5, 0.5]])
    checks = [("torque", values, np.array([1.0, 1.0]), ["N", "N"], np.array([np.nan, 0.0]))]  # a NaN allowance
    _, first = _peaks_and_first(checks, np.array([0.0, 0.01]), ["x", "y"])
    assert first is not None and (first.t, first.joint) == (0.0, "x")


def test_a_one_sided_position_range_is_still_checked():
    """A joint with one finite position bound (the other +-inf) had no finite half range, and its ratio was 0 even
    beyond the bound: now beyond it is a failure, within it 0 as before."""
    q = np.tile([0.3, 0.5], (20, 1))
    one_sided = JointLimits(torque=[1.0, 1.0], position=[[-np.inf, 0.2], [-np.inf, np.inf]])
    first = check_trajectory({"q": q, "rate": 100}, one_sided).first_violation
    assert (first.quantity, first.joint, first.limit) == ("position", "joint 1", 0.2)
    assert check_trajectory({"q": q, "rate": 100}, dataclasses.replace(one_sided, position=[[-np.inf, 0.6]] * 2)).passed


def test_a_row_off_the_rate_is_named_by_its_line_in_a_csv_and_its_point_in_a_message(tmp_path):
    """``uniform_rate`` named "row k", counted from 0 among the data rows, which an editor showing the file
    puts on line k + 2 (the header line 1), later still past a blank line (the reader skips it); a ROS
    message's rows are its points, counted from 0 as points[k]."""
    from toppra_contact.analysis.trajectory_file import read_trajectory, uniform_rate

    t = np.arange(6) / RATE
    t[4] += 3e-4
    body = "".join(f"{float(x)!r},0.0\n" + ("\n" if k == 1 else "") for k, x in enumerate(t))  # a blank line 4
    (tmp_path / "blank.csv").write_text("t,q_a\n" + body)
    with pytest.raises(TrajectoryError, match=re.escape("not at a uniform rate: row 4 (line 7 of the file) at t = 0.0043 s")):
        uniform_rate(read_trajectory(tmp_path / "blank.csv"))
    assert (tmp_path / "blank.csv").read_text().splitlines()[6].startswith("0.0043")  # line 7, as an editor numbers it
    points = [{"positions": [0.0], "time_from_start": {"sec": 0, "nanosec": round(x * 1e9)}} for x in t]
    (tmp_path / "odd.json").write_text(json.dumps({"joint_names": ["a"], "points": points}))
    with pytest.raises(TrajectoryError, match=re.escape("not at a uniform rate: point 4 (points[4], from 0) at t = 0.0043 s")):
        uniform_rate(read_trajectory(tmp_path / "odd.json"))
    (tmp_path / "one.yaml").write_text(yaml.safe_dump({"joint_names": ["a"], "points": points[:1]}))
    with pytest.raises(TrajectoryError, match=re.escape("1 point(s): a rate needs two times or more")):
        read_trajectory(tmp_path / "one.yaml")


def test_a_nan_time_is_a_trajectory_error_naming_its_row(case1):
    """The audit's case: t[7] = nan passed (``off > slack`` is false for a NaN)."""
    task, q = case1
    t = np.arange(20) / 100.0
    t[7] = np.nan
    with pytest.raises(TrajectoryError, match=r"^arrays: t\[7\] \(row 7\) is nan, not a finite number"):
        check_trajectory({"q": q, "t": t}, task)
    from toppra_contact.analysis.trajectory_file import Trajectory, uniform_rate

    with pytest.raises(TrajectoryError, match=r"row 7 has t = nan, not a finite time"):
        uniform_rate(Trajectory(t, q))  # its own guard, for a Trajectory made by hand


@pytest.mark.parametrize("key, row, column, joint", [("q", 5, 1, "y"), ("tau", 4, 0, "x"), ("tau_cmd", 19, 1, "y")])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_value_that_is_not_finite_is_a_trajectory_error_naming_row_and_column(case1, key, row, column, joint, value):
    """A NaN in q or tau was a failed position or torque check "(inf of it)"; now refused as a file's would be, by
    row and column (the robot's joint, or joint_names' where given)."""
    task, q = case1
    arrays = {"q": q.copy(), "rate": 100, "tau": np.zeros((20, 2)), "tau_cmd": np.zeros((20, 2))}
    arrays[key][row, column] = value
    expected = rf"^arrays: {key}\[{row}, {column}\] \(row {row}, joint {joint}\) is {value!r}, not a finite number"
    with pytest.raises(TrajectoryError, match=expected):
        check_trajectory(arrays, task)
    with pytest.raises(TrajectoryError, match=rf"\(row {row}, joint {'ab'[column]}\)"):
        check_trajectory(dict(arrays, joint_names=["a", "b"]), JointLimits(torque=[1.0, 1.0]))


DROP = object()  # a key taken out of the arrays


@pytest.mark.parametrize("changes, says", [
    ({"q": DROP}, "arrays: no 'q': give the joint positions, one row per time, shape (N, nq)"),
    ({"rate": DROP}, "arrays: neither 't' (s, one per row) nor 'rate' (Hz): give one"),
    ({"rate": "fast"}, "arrays: rate must be a positive finite number (Hz), got 'fast'"),
    ({"rate": 0.0}, "arrays: rate must be a positive finite number (Hz), got 0.0"),
    ({"rate": np.nan}, "arrays: rate must be a positive finite number (Hz), got nan"),
    ({"rate": True}, "arrays: rate must be a positive finite number (Hz), got True"),
    ({"q": np.zeros((0, 2))}, "arrays: q has 0 row(s), fewer than two: a rate needs two times or more"),
    ({"q": np.zeros((1, 2))}, "arrays: q has 1 row(s), fewer than two: a rate needs two times or more"),
    ({"q": np.zeros((20, 0))}, "arrays: q has shape (20, 0): give one row of joint positions per time"),
    ({"q": [["a", "b"]] * 20}, "arrays: q is not an array of numbers"),
    ({"q": [[0.3, 0.5], [0.3]]}, "arrays: q is not an array of numbers"),
    ({"tau": np.zeros((20, 3))}, "arrays: tau has shape (20, 3), q (20, 2): give one torque per joint and row of q"),
    ({"tau": np.zeros(20)}, "arrays: tau has shape (20,), q (20, 2)"),
    ({"tau_cmd": np.zeros((19, 2))}, "arrays: tau_cmd has shape (19, 2), q (20, 2)"),
    ({"t": np.arange(19) / 100.0, "rate": DROP}, "arrays: t has shape (19,), q has 20 rows: give one time per row"),
    ({"t": np.arange(20) / 1000.0}, "arrays: rate = 100 Hz, but t runs at 1000 Hz: give one of them, or both agreeing"),
    ({"joint_names": "xy"}, "arrays: joint_names must be a list of strings, one per column of q (2), got 'xy'"),
    ({"joint_names": ["x"]}, "arrays: joint_names has 1 names for the 2 columns of q: give one per column"),
    ({"joint_names": ["x", "x"]}, "arrays: joint_names names x more than once"),
    ({"joint_names": [1, 2]}, "arrays: joint_names must be a list of strings"),
    ({"qd": np.zeros((20, 2))}, "arrays: unknown key(s) 'qd': a trajectory as arrays takes 'q' and 't' or 'rate'"),
])
def test_bad_arrays_are_trajectory_errors_saying_what_to_give(case1, changes, says):
    """The audit's raw errors on the array path (KeyError, ValueError, IndexError, a broadcast error, "xy" matched
    character by character, one row called "times do not increase"): each a TrajectoryError saying what is wrong."""
    task, q = case1
    given = {key: value for key, value in {"q": q, "rate": 100, **changes}.items() if value is not DROP}
    with pytest.raises(TrajectoryError) as error:
        check_trajectory(given, task)
    assert says in str(error.value)


@pytest.mark.parametrize("trajectory", [[np.tile([0.3, 0.5], (20, 1))], None, 3.0])
def test_a_trajectory_of_another_kind_is_a_trajectory_error(case1, trajectory):
    task, _ = case1
    with pytest.raises(TrajectoryError, match=r"the trajectory must be a file \(.csv, .json, .yaml\), a Trajectory or a "
                                              r"mapping of arrays"):
        check_trajectory(trajectory, task)


@pytest.mark.parametrize("limits", [None, 3, np.array([1.0, 1.0])])
def test_limits_of_another_kind_are_a_task_error(case1, limits):
    """``limits=None`` raised a TypeError on purpose, outside the package's base class."""
    from toppra_contact.exceptions import ToppraContactError

    _, q = case1
    with pytest.raises(TaskError, match=r"limits must be a preset's name \(e.g. \"franka_panda\"\), a Preset, a Task or "
                                        r"JointLimits, got ") as error:
        check_trajectory({"q": q, "rate": 100}, limits)
    assert isinstance(error.value, ToppraContactError)


def test_a_trajectory_made_by_hand_is_held_to_the_same(case1):
    """A Trajectory built in Python (not read from a file) is checked as arrays are: lists taken, a NaN refused."""
    from toppra_contact.analysis.trajectory_file import Trajectory

    task, q = case1
    t = np.arange(20) / 100.0
    assert check_trajectory(Trajectory(t.tolist(), q.tolist()), task).passed
    spoiled = q.copy()
    spoiled[3, 0] = np.nan
    with pytest.raises(TrajectoryError, match=r"q\[3, 0\] \(row 3, joint x\) is nan"):
        check_trajectory(Trajectory(t, spoiled, source="mine"), task)


def test_good_arrays_still_pass_with_t_rate_or_both(case1):
    task, q = case1
    t = np.arange(20) / 100.0
    for arrays in ({"q": q, "rate": 100}, {"q": q, "t": t}, {"q": q, "t": t, "rate": 100.0},
                   {"q": q, "rate": np.int64(100), "joint_names": ("y", "x"), "tau": None}):
        result = check_trajectory(arrays, task)
        assert result.passed and result.rate == pytest.approx(100.0, rel=1e-12) and result.rows == 20
