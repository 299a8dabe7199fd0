"""``[robot] tool_rotation``: the contact frame turned in the frame's axes, as a URDF fixed joint's ``<origin rpy>``.

The contact frame is ``frame`` * SE3(R, tool_offset) with R = Rz(yaw) Ry(pitch) Rx(roll)
(degrees in the file, radians from Python). The references are independent of that code: a
URDF that carries the same placement in a fixed joint (parsed by urdfdom, not by
``pin.rpy``), and SciPy's extrinsic x-y-z Euler angles. The UR5 case holds tool0's x-axis
into the table (``tool_rotation = [0, 90, 0]``, tool0's x-axis down at q0); its plan must be
the plan on the URDF's rotated frame, its tool axis on every dense contact sample -n (or the
CAM axis with a tilt), and zero angles must change no bit of the plan without the key.
"""

from __future__ import annotations

import dataclasses
import tomllib
from os.path import join
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from toppra_contact import Robot, RobotError, TaskError, check_plan, parse_task, plan_contour, simulate_plan
from toppra_contact.analysis.checks import failed_checks
from toppra_contact.analysis.impedance import CartesianImpedance
from toppra_contact.analysis.perturbation import Perturbation
from toppra_contact.planning.export import contact_frames

from .conftest import ROOT

WIPE = ROOT / "robots" / "ur5" / "wipe_table.toml"
#: tool0's x-axis straight down (wrist 2 at -1.57 rad, away from the UR5's wrist singularity at 0)
Q0_X_DOWN = [0.0, -1.57, 1.57, 0.0, -1.57, -1.57]
#: pitch 90 degrees: the contact frame's z-axis (the tool axis) is the frame's x-axis
X_TO_Z = [0.0, 90.0, 0.0]
PAD = [0.05, 0.0, 0.0]  # 5 cm along tool0's x-axis, in tool0's axes


def ur5_urdf() -> Path:
    """example-robot-data's UR5 URDF (the file ``example_robot_data = "ur5"`` reads)."""
    from example_robot_data import robots_loader
    from example_robot_data.utils import getModelPath

    loader = robots_loader.ROBOTS["ur5"]
    relative = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return Path(getModelPath(relative)) / relative


def with_tool_frame(folder: Path, xyz, rpy_degrees, name: str = "ur5_tool.urdf") -> Path:
    """The UR5 URDF with a link ``tool`` on ``tool0`` by a fixed joint ``<origin xyz rpy>`` (rpy in radians)."""
    text = ur5_urdf().read_text(encoding="utf-8")
    rpy = " ".join(repr(float(x)) for x in np.radians(rpy_degrees))
    joint = (
        '  <link name="tool"/>\n  <joint name="tool_joint" type="fixed">\n    <parent link="tool0"/>\n'
        f'    <child link="tool"/>\n    <origin xyz="{" ".join(repr(float(x)) for x in xyz)}" rpy="{rpy}"/>\n'
        "  </joint>\n</robot>\n"
    )
    path = folder / name
    path.write_text(text[: text.rindex("</robot>")] + joint, encoding="utf-8")
    return path


def wipe(folder: Path, robot: dict, tilt=None, orientation="normal", gridpoints=None, q0=Q0_X_DOWN):
    """The shipped UR5 wipe with another [robot] (urdf relative to ``folder``), q0, orientation and tilt."""
    data = tomllib.loads(WIPE.read_text(encoding="utf-8"))
    data["robot"] = robot | {"q0": q0}
    data["path"]["orientation"] = orientation
    if tilt is not None:
        data["path"]["tilt"] = tilt
    if gridpoints is not None:
        data["solver"] = {"gridpoints": gridpoints}
    return parse_task(data, folder / "task.toml")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """The plain UR5 URDF and the one whose link ``tool`` is tool0 moved by PAD and turned by X_TO_Z."""
    folder = tmp_path_factory.mktemp("tool_rotation")
    (folder / "ur5.urdf").write_text(ur5_urdf().read_text(encoding="utf-8"), encoding="utf-8")
    with_tool_frame(folder, PAD, X_TO_Z)
    return folder


# --- the convention: a URDF <origin rpy>, SciPy's extrinsic x-y-z -------------------------------


@pytest.mark.parametrize("rpy", [X_TO_Z, [30.0, -50.0, 70.0], [-120.0, 10.0, 200.0]])
def test_the_contact_frame_is_the_urdf_fixed_joints_origin(tmp_path, rpy):
    """Placement and 6-D Jacobian of the contact frame, at random q, are those of the URDF's frame."""
    xyz = [0.05, 0.01, -0.02]
    urdf = with_tool_frame(tmp_path, xyz, rpy)
    rotated = Robot.from_urdf(ur5_urdf(), "tool0", tool_offset=xyz, tool_rotation=np.radians(rpy))
    reference = Robot.from_urdf(urdf, "tool")
    plain = Robot.from_urdf(ur5_urdf(), "tool0")
    expected_rotation = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()  # extrinsic: Rz Ry Rx
    rng = np.random.default_rng(7)
    for q in rng.uniform(-np.pi, np.pi, (5, rotated.nq)):
        assert np.allclose(rotated.frame_rotation(q), reference.frame_rotation(q), atol=1e-12)
        assert np.allclose(rotated.frame_position(q), reference.frame_position(q), atol=1e-12)
        assert np.allclose(rotated.frame_jacobian_6d(q), reference.frame_jacobian_6d(q), atol=1e-12)
        flange = plain.frame_rotation(q)
        assert np.allclose(rotated.frame_rotation(q), flange @ expected_rotation, atol=1e-12)
        # the offset stays in the frame's own axes, not the turned ones
        assert np.allclose(rotated.frame_position(q), plain.frame_position(q) + flange @ xyz, atol=1e-12)
    assert np.array_equal(rotated.tool_rotation, np.radians(rpy))


def test_a_task_files_degrees_are_the_apis_radians(folder):
    task = wipe(folder, {"urdf": "ur5.urdf", "frame": "tool0", "tool_offset": PAD, "tool_rotation": X_TO_Z})
    assert np.array_equal(task.tool_rotation, np.radians(X_TO_Z))
    robot = task.load_robot()
    q = np.array(Q0_X_DOWN)
    assert np.allclose(robot.frame_rotation(q)[:, 2], Robot.from_urdf(folder / "ur5.urdf", "tool0").frame_rotation(q)[:, 0],
                       atol=1e-15)


# --- the plan: the rotated URDF's, its tool axis into the surface ----------------------------------


@pytest.fixture(scope="module")
def plans(folder):
    """(with the key, on the URDF's frame) for each tilt, default gridpoints."""
    out = {}
    for tilt in (None, (5.0, 3.0)):
        key = plan_contour(wipe(folder, {"urdf": "ur5.urdf", "frame": "tool0", "tool_offset": PAD,
                                         "tool_rotation": X_TO_Z}, tilt and list(tilt)))
        urdf = plan_contour(wipe(folder, {"urdf": "ur5_tool.urdf", "frame": "tool"}, tilt and list(tilt)))
        out[tilt] = key, urdf
    return out


@pytest.mark.parametrize("tilt", [None, (5.0, 3.0)])
def test_plan_with_tool_rotation_is_the_plan_on_the_rotated_urdf(plans, tilt):
    """tf, the joint path, the export's pose columns, on dense samples."""
    key, urdf = plans[tilt]
    assert key.tf == pytest.approx(urdf.tf, rel=0, abs=1e-9)
    a, b = key.sample(), urdf.sample()
    assert np.array_equal(a["in_contact"], b["in_contact"])
    assert np.abs(a["t"] - b["t"]).max() < 1e-9
    assert np.abs(a["q"] - b["q"]).max() < 1e-9
    assert np.abs(a["tau"] - b["tau"]).max() < 1e-6  # N m, of up to 150
    fa, fb = contact_frames(key, a), contact_frames(urdf, b)
    assert np.abs(fa["position"] - fb["position"]).max() < 1e-9
    assert np.abs(fa["quaternion"] - fb["quaternion"]).max() < 1e-9


@pytest.mark.parametrize("tilt", [None, (5.0, 3.0)])
def test_tool0s_x_axis_is_held_into_the_table(plans, folder, tilt):
    """On every dense contact sample tool0's x-axis (the contact z-axis) is -n, or -a (the CAM axis) with a tilt."""
    plan = plans[tilt][0]
    samples = plan.sample()
    flange = Robot.from_urdf(folder / "ur5.urdf", "tool0")
    contact = np.flatnonzero(samples["in_contact"])
    assert contact.size > 300
    lead, side = np.radians(tilt) if tilt else (0.0, 0.0)
    # the stroke: T = +y on the table, n = +z, B = n x T = -x
    axis = np.array([np.cos(lead) * np.sin(side), np.sin(lead), np.cos(lead) * np.cos(side)])
    x_axes = np.array([flange.frame_rotation(samples["q"][k])[:, 0] for k in contact])
    assert np.abs(x_axes + axis).max() < 1e-9
    # the contact point is 5 cm along that axis from the flange, on the table
    tips = np.array([flange.frame_position(samples["q"][k]) for k in contact]) + 0.05 * x_axes
    assert np.abs(tips[:, 2] - 0.1).max() < 1e-9


@pytest.mark.parametrize("tilt", [None, (5.0, 3.0)])
def test_dense_checks_hold(plans, tilt):
    plan = plans[tilt][0]
    checks = check_plan(plan, plan.sample())
    assert failed_checks(checks) == []
    assert checks["max_contact_distance"] < 1e-9
    assert checks["max_torque_ratio"] > 0.999  # the limits bind: a real time-optimal plan, not a crawl


def test_fixed_orientation_does_not_depend_on_the_tool_rotation(folder):
    """"fixed" holds the contact frame's q0 orientation: R_f(q) R = R_f(q0) R is R_f(q) = R_f(q0), any R."""
    common = {"urdf": "ur5.urdf", "frame": "tool0", "tool_offset": PAD}
    turned = plan_contour(wipe(folder, common | {"tool_rotation": [30.0, -50.0, 70.0]}, orientation="fixed",
                               gridpoints=400))
    plain = plan_contour(wipe(folder, common, orientation="fixed", gridpoints=400))
    assert turned.tf == pytest.approx(plain.tf, rel=0, abs=1e-9)
    assert np.abs(turned.sample()["q"] - plain.sample()["q"]).max() < 1e-9
    # while "normal" turns the rotated tool axis, not tool0's z-axis, into the table: another motion
    normal = plan_contour(wipe(folder, common | {"tool_rotation": X_TO_Z}, gridpoints=400))
    untouched = plan_contour(wipe(folder, common, gridpoints=400))
    assert abs(normal.tf - untouched.tf) > 1e-3


def test_verify_runs_the_rotated_frame_as_the_urdfs(folder):
    """The impedance controller holds the contact frame's orientation: with a payload the runs are one."""
    key = plan_contour(wipe(folder, {"urdf": "ur5.urdf", "frame": "tool0", "tool_offset": PAD, "tool_rotation": X_TO_Z},
                            gridpoints=400))
    urdf = plan_contour(wipe(folder, {"urdf": "ur5_tool.urdf", "frame": "tool"}, gridpoints=400))
    until = key.t_entry + 0.1
    runs = [simulate_plan(plan, perturbation=Perturbation(payload=0.5), controller=CartesianImpedance(), until=until)
            for plan in (key, urdf)]
    a, b = (run.report() for run in runs)
    assert a["max_path_deviation"] > 1e-6  # the payload moves the tool: the controller works
    for name in ("max_path_deviation", "max_joint_deviation"):
        assert a[name] == pytest.approx(b[name], rel=1e-6, abs=1e-12)


# --- zero angles: no bit changes ---------------------------------------------------------------------


def test_zero_rotation_is_bit_identical_to_no_key(shipped_plan):
    plain = shipped_plan("ur5/wipe_table.toml")
    data = tomllib.loads(WIPE.read_text(encoding="utf-8"))
    data["robot"]["tool_rotation"] = [0.0, -0.0, 0]
    task = parse_task(data, WIPE)
    zero = plan_contour(task)
    robot = zero.joint_path.robot
    assert np.array_equal(robot.model.frames[robot.frame_id].placement.homogeneous,
                          plain.joint_path.robot.model.frames[plain.joint_path.robot.frame_id].placement.homogeneous)
    assert zero.tf == plain.tf
    a, b = zero.sample(), plain.sample()
    assert a.keys() == b.keys()
    for name in a:
        assert np.array_equal(a[name], b[name]), name


# --- bad values ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, message",
    [
        ([0.0, 90.0], r"\[robot\] tool_rotation: expected 3 angles \[roll, pitch, yaw\] in degrees, got 2"),
        ([0.0, 90.0, 0.0, 0.0], r"\[robot\] tool_rotation: expected 3 angles \[roll, pitch, yaw\] in degrees, got 4"),
        ([0.0, float("nan"), 0.0], r"\[robot\] tool_rotation: nan is not a finite number"),
        ([0.0, 0.0, float("inf")], r"\[robot\] tool_rotation: inf is not a finite number"),
        (["x", 0.0, 0.0], r"\[robot\] tool_rotation: expected a number, got 'x'"),
        (90.0, r"\[robot\] tool_rotation: expected a list of numbers, got 90.0"),
        ([0.0, 400.0, 0.0], r"\[robot\] tool_rotation: 400 degrees is beyond 360: give roll, pitch and yaw in degrees"),
    ],
)
def test_bad_task_values_are_refused_naming_the_key(value, message):
    data = tomllib.loads(WIPE.read_text(encoding="utf-8"))
    data["robot"]["tool_rotation"] = value
    with pytest.raises(TaskError, match=message):
        parse_task(data, WIPE)


@pytest.mark.parametrize("value", [[0.0, 1.0], [0.0, float("nan"), 0.0], [[0.0, 0.0, 0.0]], "x", [0.0, None, 0.0]])
def test_bad_api_values_are_refused_naming_the_argument(value):
    with pytest.raises(RobotError, match=r"^ur5: tool_rotation must be 3 finite numbers \(roll, pitch, yaw in radians, "
                                         r"as a URDF <origin rpy>\)"):
        Robot.from_example_robot_data("ur5", "tool0", tool_rotation=value)
