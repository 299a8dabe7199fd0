"""From plan to robot: ``plan.at``, the two-sided ``--out`` rows, and the controller-rate export.

Every value written is checked against something computed here without the package's sampling:
Pinocchio's RNEA and frame Jacobians on the model itself (tau = RNEA(q, qd, qdd) - J^T n f, the tool
point on the table in contact), finite differences of q(t), the exact fractions k / rate, and the
field names and types of ROS 2's ``trajectory_msgs/msg/JointTrajectory``.
"""

from __future__ import annotations

import csv
import json
from fractions import Fraction

import numpy as np
import pinocchio as pin
import pytest
import yaml

from toppra_contact import ToppraContactError
from toppra_contact.cli import main
from toppra_contact import ExportError
from toppra_contact.planning.export import (
    EXTRA_KEY, FRAME_COLUMNS, MAX_RATE, OUT_INNER, check_rate, controller_times, write_samples,
)

from .conftest import SIGMA

#: The UR5 task's table z = 0.1 m, normal +z, and its tool point 5 cm along tool0's z-axis.
TABLE_Z, NORMAL, TOOL_FRAME, TOOL_OFFSET = 0.1, np.array([0.0, 0.0, 1.0]), "tool0", np.array([0.0, 0.0, 0.05])
KEYS = ("s", "sd", "sdd", "q", "qd", "qdd", "tau", "normal_force")


def assert_states_equal(a, b, rtol=1e-9, atol=1e-9):
    for key in KEYS:
        np.testing.assert_allclose(a[key], b[key], rtol=rtol, atol=atol, err_msg=key)
    np.testing.assert_array_equal(a["in_contact"], b["in_contact"])


def pinocchio_torques(robot, q, qd, qdd, force):
    """tau = RNEA(q, qd, qdd) - J^T n f at each row, the tool point's Jacobian built from tool0 and the offset."""
    model = robot.model
    data = model.createData()
    frame = model.getFrameId(TOOL_FRAME)
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        tau = pin.rnea(model, data, q[k], qd[k], qdd[k]).copy()
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        J6 = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        arm = data.oMf[frame].rotation @ TOOL_OFFSET
        J = J6[:3] - pin.skew(arm) @ J6[3:]  # v_tool = v_frame + w x arm
        out[k] = tau - J.T @ NORMAL * force[k]
    return out


def tool_height(robot, q):
    model, data = robot.model, robot.model.createData()
    frame = model.getFrameId(TOOL_FRAME)
    z = []
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        z.append((data.oMf[frame].act(TOOL_OFFSET))[2])
    return np.array(z)


# --- plan.at -------------------------------------------------------------------------------------


def test_at_is_sample_at_the_same_times(case2_plan):
    samples = case2_plan.sample()
    assert_states_equal(case2_plan.at(samples["t"]), samples)
    one = case2_plan.at(1.0)
    assert one["t"] == 1.0 and one["q"].shape == (2,) and one["tau"].shape == (2,)


def test_at_is_exact_on_the_ur5_by_pinocchio_and_finite_differences(ur5_plan):
    """Mid-interval times, where nothing jumps: RNEA - J^T n f gives the torques, the tool point is on
    the table in contact, and central differences of q(t) and qd(t) give qd and qdd."""
    robot = ur5_plan.joint_path.robot
    grid = ur5_plan.t_grid
    t = 0.5 * (grid[:-1] + grid[1:])[::3]
    st = ur5_plan.at(t)
    tau = pinocchio_torques(robot, st["q"], st["qd"], st["qdd"], st["normal_force"])
    limit = ur5_plan.torque_limit[:, 1]
    assert np.abs(st["tau"] - tau).max() / limit.min() <= 1e-9
    inside = st["in_contact"]
    assert inside.sum() > 20 and np.all(st["normal_force"][inside] == 20.0) and np.all(st["normal_force"][~inside] == 0.0)
    assert np.abs(tool_height(robot, st["q"][inside]) - TABLE_Z).max() <= 1e-9
    h = (np.diff(grid)[::3]) * 1e-3
    plus, minus = ur5_plan.at(t + h), ur5_plan.at(t - h)
    scale = np.abs(st["qd"]).max()
    np.testing.assert_allclose((plus["q"] - minus["q"]) / (2 * h[:, None]), st["qd"], atol=1e-6 * scale)
    np.testing.assert_allclose(
        (plus["qd"] - minus["qd"]) / (2 * h[:, None]), st["qdd"], atol=1e-6 * np.abs(st["qdd"]).max()
    )


def _sides(plan, k):
    """at(t_k) from both sides, the interval-wise limits there, and at(t_k -+ 1e-9 s)."""
    t = plan.t_grid[k]
    left, right = plan.at(t, side="left"), plan.at(t, side="right")
    before, after = plan.states(np.array([k - 1]), np.array([1.0])), plan.states(np.array([k]), np.array([0.0]))
    near = plan.at(np.array([t - 1e-9, t + 1e-9]))
    return left, right, before, after, near


def test_at_sides_at_the_entry_breakpoint(ur5_plan):
    """At touch-down the force steps from 0 to 20 N: left and right differ, each is its interval's
    limit, and the motion a nanosecond before and after is next to the left and right values."""
    k = int(np.flatnonzero(ur5_plan.gridpoints == ur5_plan.transitions[0].s)[0])
    left, right, before, after, near = _sides(ur5_plan, k)
    assert left["normal_force"] == 0.0 and right["normal_force"] == 20.0
    assert not left["in_contact"] and right["in_contact"]
    jump = np.abs(right["tau"] - left["tau"]).max()
    assert jump > 1.0  # N m: J^T n 20 N
    for one, limit in ((left, before), (right, after)):
        for key in KEYS:
            np.testing.assert_array_equal(one[key], limit[key][0], err_msg=key)
    assert np.abs(near["tau"][0] - left["tau"]).max() < 1e-3 * jump
    assert np.abs(near["tau"][1] - right["tau"]).max() < 1e-3 * jump


def test_at_sides_at_a_switching_point(ur5_plan):
    """Where s'' jumps most between two intervals off the breakpoints, so do qdd and the torques."""
    sdd = ur5_plan.sdd
    breaks = np.isin(ur5_plan.gridpoints, ur5_plan.joint_path.cartesian.breakpoints)
    change = np.abs(np.diff(sdd))
    change[breaks[1:-1]] = 0.0
    k = int(np.argmax(change)) + 1
    left, right, before, after, near = _sides(ur5_plan, k)
    assert left["sdd"] == sdd[k - 1] and right["sdd"] == sdd[k] and left["sdd"] != right["sdd"]
    # q and qd are continuous (to rounding: the left one is s(t) at the end of the interval before)
    np.testing.assert_allclose(left["q"], right["q"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(left["qd"], right["qd"], rtol=1e-12, atol=1e-12)
    jump = np.abs(right["tau"] - left["tau"]).max()
    assert jump > 1.0
    for one, limit in ((left, before), (right, after)):
        np.testing.assert_array_equal(one["tau"], limit["tau"][0])
    assert np.abs(near["tau"][0] - left["tau"]).max() < 1e-3 * jump
    assert np.abs(near["tau"][1] - right["tau"]).max() < 1e-3 * jump


@pytest.mark.parametrize("t, side", [(-1e-3, "right"), (np.inf, "right"), (np.nan, "left"), ("end", "right"), (0.5, "middle")])
def test_at_rejects_times_outside_the_plan(case2_plan, t, side):
    t = case2_plan.tf * (1 + 1e-9) if t == "end" else t
    with pytest.raises(ExportError, match="outside the plan's|side must be"):
        case2_plan.at(t, side)


# --- --out: two-sided rows -------------------------------------------------------------------------


def _interpolate(rows, t, key):
    """Piecewise-linear interpolation of the rows, each time between two rows of distinct times."""
    T = rows["t"]
    j = np.clip(np.searchsorted(T, t, "right") - 1, 0, T.size - 2)
    w = (t - T[j]) / np.where(T[j + 1] > T[j], T[j + 1] - T[j], 1.0)
    return rows[key][j] + w[:, None] * (rows[key][j + 1] - rows[key][j])


def test_out_rows_are_two_sided_and_interpolate_the_jumps(ur5_plan, tmp_path):
    out = tmp_path / "plan.npz"
    rows = write_samples(ur5_plan, out)
    z = np.load(out)
    n = ur5_plan.gridpoints.size - 1
    per = OUT_INNER + 2  # each interval's two ends and its inner points
    assert z["t"].shape == (per * n,) and z["q"].shape == (per * n, 6)
    for key in (*KEYS, "t", "in_contact"):
        np.testing.assert_array_equal(z[key], rows[key])
    names = ur5_plan.joint_path.robot.model.names.tolist()[1:]
    assert z["joint_names"].tolist() == names
    units = dict(z["units"])
    assert units["t"] == "s" and units["q"] == "rad" and units["tau"] == "N m" and units["normal_force"] == "N"
    assert set(units) == {*KEYS, "t", "in_contact"}
    # two rows at every interior gridpoint, left-hand limit first
    same = np.flatnonzero(np.diff(z["t"]) == 0.0)
    np.testing.assert_array_equal(same, per * np.arange(1, n) - 1)
    np.testing.assert_array_equal(z["t"][same], ur5_plan.t_grid[1:-1])
    for rows_at, side in ((same, "left"), (same + 1, "right")):
        limits = ur5_plan.at(z["t"][same], side)
        assert_states_equal({k: z[k][rows_at] for k in limits}, limits, rtol=0, atol=0)
    # linear interpolation of these rows follows the exact torques; of one-sided rows it does not
    exact = ur5_plan.at(np.linspace(0.0, ur5_plan.tf, 20001))
    limit = ur5_plan.torque_limit[:, 1]
    two_sided = np.abs(_interpolate(z, exact["t"], "tau") - exact["tau"]) / limit
    one_sided = np.abs(_interpolate(ur5_plan.sample(), exact["t"], "tau") - exact["tau"]) / limit
    assert two_sided.max() < 5e-3 < 0.1 < one_sided.max()


def test_out_csv_holds_the_same_rows(case2_plan, tmp_path):
    npz, table = tmp_path / "plan.npz", tmp_path / "plan.csv"
    write_samples(case2_plan, npz)
    write_samples(case2_plan, table)
    z = np.load(npz)
    with open(table, newline="") as stream:
        reader = csv.DictReader(stream)
        columns = reader.fieldnames
        got = list(reader)
    assert columns == ["t", "s", "sd", "sdd"] + [f"{k}_{j}" for k in ("q", "qd", "qdd", "tau") for j in ("x", "y")] + [
        "normal_force", "in_contact"
    ]
    assert len(got) == z["t"].size
    for key in ("t", "s", "sd", "sdd", "normal_force"):
        np.testing.assert_array_equal([float(r[key]) for r in got], z[key])
    np.testing.assert_array_equal([[float(r[f"tau_{j}"]) for j in ("x", "y")] for r in got], z["tau"])
    np.testing.assert_array_equal([int(r["in_contact"]) for r in got], z["in_contact"].astype(int))
    assert dict(z["units"])["q"] == "m" and dict(z["units"])["tau"] == "N"  # SIGMA's axes are prismatic


@pytest.mark.parametrize("name", ["plan.dat", "plan", "plan.npz.txt"])
@pytest.mark.parametrize("option", ["--out", "--export"])
def test_an_output_format_no_suffix_names_is_an_error_and_writes_nothing(tmp_path, capsys, option, name):
    task = SIGMA / "case2.toml"
    code = main(["plan", str(task), "--gridpoints", "100", option, str(tmp_path / name)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f"{option} {tmp_path / name}" in err[0] and "end the file name in" in err[0]
    assert list(tmp_path.iterdir()) == []


# --- --export: a controller's rate -----------------------------------------------------------------


def test_controller_times_are_k_over_rate_up_to_the_first_at_or_after_tf():
    """Every row on the controller's clock: k / rate for k = 0 ... ceil(tf rate), never tf itself."""
    t, ns = controller_times(0.5, 1000.0)
    assert t.size == 501 and t[-1] == 0.5  # tf on the clock: the last row is at tf
    np.testing.assert_array_equal(t, np.arange(501) / 1000.0)
    np.testing.assert_array_equal(ns, np.arange(501) * 1_000_000)
    tf = 0.8489999  # 5.94 steps of 1/7 s: the last row at 6/7 s
    t, ns = controller_times(tf, 7.0)
    np.testing.assert_array_equal(t, np.arange(7) / 7.0)
    assert ns.tolist() == [round(Fraction(k, 7) * 10**9) for k in range(7)]
    for tf, rate in ((0.849036, 1000.0), (1e-4, 1000.0), (3.0, 3.0), (0.1 + 0.2, 10.0)):
        t, _ = controller_times(tf, rate)
        assert t[-2] < tf <= t[-1] and t[-1] == (t.size - 1) / rate


@pytest.fixture(scope="module")
def ur5_exports(ur5_plan, tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    written = {fmt: ur5_plan.export(folder / f"wipe.{fmt}", 1000.0) for fmt in ("csv", "json", "yaml")}
    return folder, written


def test_export_csv_rows_at_1_khz_obey_pinocchio(ur5_plan, ur5_exports):
    folder, written = ur5_exports
    robot = ur5_plan.joint_path.robot
    names = robot.model.names.tolist()[1:]
    with open(folder / "wipe.csv", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == (["t"] + [f"{k}_{j}" for k in ("q", "qd", "qdd", "tau") for j in names] + list(FRAME_COLUMNS)
                      + ["normal_force", "in_contact"])
    table = np.loadtxt(folder / "wipe.csv", delimiter=",", skiprows=1)
    t = table[:, 0]
    k = int(np.ceil(ur5_plan.tf * 1000.0))  # tf = 0.849... s: the last row at 0.850 s
    assert table.shape == (k + 1, 1 + 4 * 6 + 10 + 2) and written["csv"]["rows"] == k + 1
    np.testing.assert_array_equal(t, np.arange(k + 1) / 1000.0)
    assert t[-2] < ur5_plan.tf < t[-1]
    q, qd, qdd, tau = (table[:, 1 + 6 * j : 7 + 6 * j] for j in range(4))
    # the last row holds the final state at rest: q(tf), no velocity or acceleration, and the
    # torque that holds the arm there, g(q) by Pinocchio's RNEA (the end is in free space)
    np.testing.assert_array_equal(q[-1], ur5_plan.at(ur5_plan.tf)["q"])
    assert np.all(qd[-1] == 0.0) and np.all(qdd[-1] == 0.0)
    model = robot.model
    np.testing.assert_allclose(tau[-1], pin.rnea(model, model.createData(), q[-1], qd[-1], qdd[-1]), rtol=0, atol=1e-9)
    force, contact = table[:, -2], table[:, -1].astype(bool)
    limit = ur5_plan.torque_limit[:, 1]
    assert np.abs(tau - pinocchio_torques(robot, q, qd, qdd, force)).max() / limit.min() <= 1e-9
    assert contact.sum() > 200 and np.all(force[contact] == 20.0) and np.all(force[~contact] == 0.0)
    assert np.abs(tool_height(robot, q[contact]) - TABLE_Z).max() <= 1e-9
    assert np.all(np.abs(tau) <= limit * (1 + 1e-6))


def test_export_carries_the_contact_normal_and_the_tool_pose(ur5_plan, ur5_exports):
    """Each row's n is the table's +z, its pose tool0's placement by Pinocchio with the 5 cm offset; the same in JSON."""
    folder, _ = ur5_exports
    robot = ur5_plan.joint_path.robot
    model, data = robot.model, robot.model.createData()
    frame = model.getFrameId(TOOL_FRAME)
    table = np.loadtxt(folder / "wipe.csv", delimiter=",", skiprows=1)
    q, frames = table[:, 1:7], table[:, 25:35]
    normal, position, quaternion = frames[:, :3], frames[:, 3:6], frames[:, 6:]
    contact = table[:, -1].astype(bool)
    np.testing.assert_array_equal(normal, np.tile(NORMAL, (len(q), 1)))  # one plane: its normal on every row
    for k in range(len(q)):
        pin.framesForwardKinematics(model, data, q[k])
        placement = data.oMf[frame]
        np.testing.assert_allclose(position[k], placement.act(TOOL_OFFSET), rtol=0, atol=1e-12)
        x, y, z, w = quaternion[k]
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
        np.testing.assert_allclose(rotation, placement.rotation, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(quaternion, axis=1), 1.0, rtol=0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", quaternion[1:], quaternion[:-1]) > 0.0)  # one sign: no flip between rows
    assert np.abs(position[contact, 2] - TABLE_Z).max() <= 1e-9
    # orientation = "normal": the pad's axis (tool0's z) into the table in contact
    axes = np.array([pin.Quaternion(w, x, y, z).toRotationMatrix()[:, 2] for x, y, z, w in quaternion[contact]])
    np.testing.assert_allclose(axes, np.tile(-NORMAL, (contact.sum(), 1)), rtol=0, atol=1e-9)
    extra = json.loads((folder / "wipe.json").read_text())[EXTRA_KEY]
    assert "gravity_compensated" not in extra and extra["frame_id"] == "world"
    np.testing.assert_array_equal(extra["contact_normal"], normal)
    np.testing.assert_array_equal([[p["position"][a] for a in "xyz"] for p in extra["tool_pose"]], position)
    np.testing.assert_array_equal([[p["orientation"][a] for a in "xyzw"] for p in extra["tool_pose"]], quaternion)
    np.testing.assert_array_equal(extra["normal_force"], table[:, -2])
    assert extra["in_contact"] == contact.tolist()


def test_export_json_and_yaml_are_a_joint_trajectory(ur5_plan, ur5_exports):
    folder, written = ur5_exports
    message = json.loads((folder / "wipe.json").read_text())
    assert yaml.safe_load((folder / "wipe.yaml").read_text()) == message
    names = ur5_plan.joint_path.robot.model.names.tolist()[1:]
    # std_msgs/Header header, string[] joint_names, JointTrajectoryPoint[] points
    assert list(message) == ["header", "joint_names", "points", EXTRA_KEY]  # ours beside ROS's fields
    assert message["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert message["joint_names"] == names
    points = message["points"]
    k = int(np.ceil(ur5_plan.tf * 1000.0))
    assert len(points) == k + 1
    for point in points:
        assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
        for field in ("positions", "velocities", "accelerations", "effort"):
            assert len(point[field]) == 6 and all(type(x) is float for x in point[field])
        duration = point["time_from_start"]
        assert set(duration) == {"sec", "nanosec"} and all(type(v) is int for v in duration.values())
        assert 0 <= duration["nanosec"] < 10**9 and 0 <= duration["sec"] < 2**31
    ns = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"] for p in points]
    assert ns == [j * 10**6 for j in range(k + 1)]
    table = np.loadtxt(folder / "wipe.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal([p["positions"] for p in points], table[:, 1:7])
    np.testing.assert_array_equal([p["effort"] for p in points], table[:, 19:25])
    start, end = ur5_plan.at(0.0)["q"], ur5_plan.at(ur5_plan.tf)["q"]
    summary = ur5_plan.summary()
    assert summary["q_start"] == points[0]["positions"] == written["json"]["q_start"] == start.tolist()
    assert summary["q_end"] == points[-1]["positions"] == written["json"]["q_end"] == end.tolist()


def test_export_through_the_command_line(tmp_path, capsys):
    out = tmp_path / "c2.json"
    code = main(["plan", str(SIGMA / "case2.toml"), "--gridpoints", "200", "--export", str(out), "--rate", "250", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    message = json.loads(out.read_text())
    assert message["joint_names"] == ["x", "y"]
    checks = summary["export"].pop("checks")  # the file as its controller reads it (test_command_check.py)
    assert summary["export"] == {"path": str(out), "format": "json", "rate": 250.0, "rows": len(message["points"])}
    assert checks["passed"] is True and 0.99 < checks["max_torque_ratio"] <= 1.0 + 1e-6
    assert summary["q_start"] == message["points"][0]["positions"] and summary["q_end"] == message["points"][-1]["positions"]
    nanos = [p["time_from_start"]["nanosec"] + 10**9 * p["time_from_start"]["sec"] for p in message["points"]]
    assert nanos == [4_000_000 * j for j in range(len(nanos))]
    assert message["points"][-1]["velocities"] == [0.0, 0.0] and message["points"][-1]["accelerations"] == [0.0, 0.0]
    extra = message["toppra_contact"]
    assert "effort_command" not in extra  # SIGMA adds no gravity of its own
    # the circle (5.2), free space outside: n = (p - c) / |p - c| at the planned point, in contact and off it
    # (there the coming circle's normal at the tool point: what an early touch-down meets)
    p = np.array([[x["position"][a] for a in "xyz"] for x in extra["tool_pose"]])
    np.testing.assert_allclose(p[:, :2], [x["positions"] for x in message["points"]], rtol=0, atol=1e-12)
    radial = p - [0.0, 1.5, 0.0]
    np.testing.assert_allclose(extra["contact_normal"], radial / np.linalg.norm(radial, axis=1)[:, None], rtol=0, atol=1e-9)
    assert 0 < sum(extra["in_contact"]) < len(nanos)


@pytest.mark.parametrize("rate", ["0", "-5", "nan", "inf", "1e6", "abc"])
def test_a_bad_rate_is_an_error(tmp_path, capsys, rate):
    out = tmp_path / "x.csv"
    try:
        code = main(["plan", str(SIGMA / "case2.toml"), "--export", str(out), f"--rate={rate}", "--json"])
    except SystemExit as exc:  # what argparse rejects exits, as argparse does
        code = exc.code
    answer = json.loads(capsys.readouterr().out)
    assert code == 2 and "--rate" in answer["error"] and not out.exists()
    assert answer["type"] == ("UsageError" if rate in ("abc", "nan", "inf") else "ExportError")  # not a rate, or out of range


@pytest.mark.parametrize("rate", ["0.1", "1e-9"])
def test_a_rate_too_low_for_the_plan_writes_nothing(tmp_path, capsys, rate):
    """Case 1 (tf = 4.7 s) at 0.1 Hz was two rows, at 0 and 10 s, none in contact, and passed check: now one line
    naming its shortest stretch (the 1.04 s approach) and the rate to give, status 2, and no file, --out's neither."""
    out, samples = tmp_path / "e.csv", tmp_path / "s.npz"
    code = main(["plan", str(SIGMA / "case1.toml"), "--gridpoints", "100", "--out", str(samples), "--export", str(out),
                 "--rate", rate])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"toppra-contact: error: {SIGMA / 'case1.toml'}: export rate (--rate) {float(rate):g} Hz "
                             "does not resolve the motion: the approach (t = 0 to 1.03"), err[0]
    assert ": give --rate 1.93 or more (2 / 1.03" in err[0], err[0]
    assert not out.exists() and not samples.exists()


def test_rate_bounds():
    assert check_rate(MAX_RATE, 1.0) == MAX_RATE
    with pytest.raises(ExportError, match="more than"):
        check_rate(MAX_RATE, 100.0)  # ten million rows
    assert issubclass(ExportError, ToppraContactError)


def test_rate_without_export_is_an_error(capsys):
    assert main(["plan", str(SIGMA / "case2.toml"), "--rate", "500"]) == 2
    assert "--rate 500 is given without --export" in capsys.readouterr().err
