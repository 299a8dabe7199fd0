"""URDFs as arms come: frames sharing a name, mimic joints, continuous joints, a floating base.

Each case is a small hand-written arm in ``tmp_path`` (three revolute joints, z, y, y, a tool link on a
fixed joint) changed in one way, planned or refused through the command line: a refusal is one line
naming what is wrong, where and what to do (``tests/test_errors.py``'s rule), a plan is the same plan
as the plain arm's where the change does not change the robot.
"""

from __future__ import annotations

import pytest

from toppra_contact import Robot, RobotError
from toppra_contact.cli import main

from .test_errors import assert_one_line, run_main

JOINT_LIMIT = '<limit lower="-3" upper="3" effort="50" velocity="2"/>'


def _link(name: str, length: float) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def arm_urdf(kinds=("revolute",) * 3, extra: str = "", tool_joint: str = "tool_joint", mimic: str = "",
             floating: bool = False) -> str:
    """The three-joint arm (z, y, y; links 0.2, 0.4, 0.35 m), ``kinds`` its joints' types, the tool link
    on the fixed joint ``tool_joint``, ``mimic`` a <mimic> element of joint j3, ``extra`` more elements."""
    axes, lengths, z = ("0 0 1", "0 1 0", "0 1 0"), (0.2, 0.4, 0.35), 0.1
    parts = ['<robot name="arm">']
    if floating:
        parts.append('<link name="world"/><joint name="float" type="floating"><parent link="world"/>'
                     '<child link="base"/></joint>')
    parts.append(_link("base", 0.1))
    parent = "base"
    for i, (kind, axis, length) in enumerate(zip(kinds, axes, lengths), start=1):
        limit = JOINT_LIMIT if kind != "continuous" else '<limit effort="50" velocity="2"/>'
        parts += [_link(f"l{i}", length),
                  f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
                  f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{limit}{mimic if i == 3 else ""}</joint>']
        parent, z = f"l{i}", length
    parts += [_link("tool", 0.0),
              f'<joint name="{tool_joint}" type="fixed"><parent link="{parent}"/><child link="tool"/>'
              f'<origin xyz="0 0 {z}"/></joint>', extra, "</robot>"]
    return "\n".join(parts)


TASK = """[robot]
urdf = "arm.urdf"
frame = "{frame}"
q0 = {q0}
[limits]
torque = "urdf"
velocity = "urdf"
[surface]
kind = "plane"
point = [0.0, 0.0, 0.1]
normal = [0.0, 0.0, 1.0]
[path]
start = [0.45, 0.0, 0.25]
entry = [0.5, 0.0, 0.1]
exit = [0.5, 0.1, 0.1]
approach = "quadratic"
[contact]
normal_force = 5.0
[solver]
gridpoints = 200
"""


def write_arm(tmp_path, urdf: str, frame: str = "tool", q0=(0.0, 1.2, 1.3)):
    (tmp_path / "arm.urdf").write_text(urdf)
    task = tmp_path / "task.toml"
    task.write_text(TASK.format(frame=frame, q0=list(q0)))
    return task


def plan_tf(capsys, task) -> float:
    assert main(["plan", str(task)]) == 0
    return float(capsys.readouterr().out.split("tf = ")[1].split()[0])


def test_a_fixed_joint_named_as_its_link_is_that_frame(tmp_path, capsys):
    """Z1 of example-robot-data names a fixed joint as the link it carries (``gripperStator``): Pinocchio
    has two frames of that name, at the same place; ``getFrameId`` refused the name (a traceback)."""
    plain = plan_tf(capsys, write_arm(tmp_path, arm_urdf()))
    task = write_arm(tmp_path, arm_urdf(tool_joint="tool"))
    robot = Robot.from_urdf(tmp_path / "arm.urdf", "tool")
    assert [f.name for f in robot.model.frames].count("tool") == 2
    assert plan_tf(capsys, task) == plain


def test_an_unknown_frame_lists_a_name_two_frames_share_once(tmp_path):
    (tmp_path / "arm.urdf").write_text(arm_urdf(tool_joint="tool"))  # frames 'tool' (the joint's and the link's)
    with pytest.raises(RobotError, match="no frame named 'nozzle'") as caught:
        Robot.from_urdf(tmp_path / "arm.urdf", "nozzle")
    listed = str(caught.value).split("one of: ")[1].split(", ")
    assert "tool" in listed and len(listed) == len(set(listed))


def test_two_frames_of_one_name_at_different_places_are_refused_by_name(tmp_path, capsys):
    # a second link named like the tool's fixed joint, carried by joint j2
    extra = (_link("tool_joint", 0.1) + '<joint name="side" type="fixed"><parent link="l2"/>'
             '<child link="tool_joint"/><origin xyz="0.1 0 0"/></joint>')
    task = write_arm(tmp_path, arm_urdf(extra=extra), frame="tool_joint")
    assert_one_line(*run_main(capsys, "plan", task), task, "arm.urdf: 2 frames are named 'tool_joint'",
                    "on joint j3", "on joint j2", "not at the same place", "rename one of them in the URDF")
    with pytest.raises(RobotError, match="2 frames are named 'tool_joint'"):
        Robot.from_urdf(tmp_path / "arm.urdf", "tool_joint")


def test_a_robot_name_mapped_to_another_robots_loader_is_refused(tmp_path, capsys, monkeypatch):
    """example-robot-data maps "ur3" to UR5Loader (ur5_robot.urdf): the task planned a UR5 as "ur3"."""
    from example_robot_data import robots_loader

    # as example-robot-data 5.0.0 has it; set here so that the test holds whatever a later release does
    monkeypatch.setitem(robots_loader.ROBOTS, "ur3", robots_loader.ROBOTS["ur5"])
    task = tmp_path / "task.toml"
    task.write_text(TASK.format(frame="tool0", q0=[0.0, -1.57, 1.57, -1.57, -1.57, 0.0]).replace(
        'urdf = "arm.urdf"', 'example_robot_data = "ur3"'))
    assert_one_line(*run_main(capsys, "plan", task), task, "example-robot-data maps 'ur3' to UR5Loader",
                    "the loader of 'ur5' (ur5_robot.urdf)", "would plan the ur5, not the ur3",
                    "example_robot_data to one of ur3_gripper, ur3_limited", "[robot] urdf")
    assert Robot.from_example_robot_data("ur5", "tool0").nq == 6


def test_a_mimic_joint_that_moves_the_contact_point_is_refused(tmp_path, capsys):
    """Pinocchio's parser makes a <mimic> joint an independent one: the plan drove j3 on its own (and
    was returned), where the arm couples it to j2."""
    task = write_arm(tmp_path, arm_urdf(mimic='<mimic joint="j2" multiplier="1.0" offset="0"/>'))
    assert_one_line(*run_main(capsys, "plan", task), task, "arm.urdf: joint j3 mimics joint j2 (its URDF <mimic>)",
                    "moves frame 'tool'", "drive it as a joint of its own", "make it a fixed joint in the URDF",
                    "set [robot] frame to a frame before it")


def test_a_mimic_joint_off_the_contact_chain_is_locked(tmp_path, capsys):
    """A gripper's mimic finger (the Panda's) cannot move the contact point: locked, the plan is the arm's."""
    finger = (_link("finger", 0.0) + '<joint name="finger_joint" type="prismatic"><parent link="l1"/>'
              '<child link="finger"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/>'
              '<mimic joint="j1"/></joint>')
    # the same finger fixed where it is locked (its reference, 0): the same arm
    plain = plan_tf(capsys, write_arm(tmp_path, arm_urdf(extra=finger.replace('"prismatic"', '"fixed"'))))
    task = write_arm(tmp_path, arm_urdf(extra=finger))
    assert plan_tf(capsys, task) == pytest.approx(plain, rel=1e-12)
    assert Robot.from_urdf(tmp_path / "arm.urdf", "tool").locked_joints == ["finger_joint"]


def test_continuous_joints_are_planned_as_angles(tmp_path, capsys):
    """A URDF continuous joint is Pinocchio's (cos, sin) joint, nq = 2, nv = 1 (the Kinova's, the Bravo's):
    it was refused (nq != nv). As a revolute joint of unbounded angle it is the same robot: the plain arm's
    plan where its limits [-3, 3] rad do not bind, and a stroke whose base angle passes pi is planned."""
    plain = plan_tf(capsys, write_arm(tmp_path, arm_urdf()))
    task = write_arm(tmp_path, arm_urdf(kinds=("continuous", "revolute", "continuous")))
    assert plan_tf(capsys, task) == pytest.approx(plain, rel=1e-9)
    robot = Robot.from_urdf(tmp_path / "arm.urdf", "tool")
    assert robot.nq == robot.model.nv == 3
    assert robot.model.lowerPositionLimit[0] == -float("inf") and robot.model.upperPositionLimit[2] == float("inf")
    # behind the robot: j1 from about 3.04 rad through pi to 3.24 rad
    behind = task.read_text().replace("[0.45, 0.0, 0.25]", "[-0.45, -0.02, 0.25]").replace(
        "[0.5, 0.0, 0.1]", "[-0.5, -0.05, 0.1]").replace("[0.5, 0.1, 0.1]", "[-0.5, 0.05, 0.1]").replace(
        "q0 = [0.0,", "q0 = [3.1,")
    task.write_text(behind)
    assert plan_tf(capsys, task) > 0
    write_arm(tmp_path, arm_urdf())  # the revolute j1 stops at 3 rad
    task.write_text(behind.replace("q0 = [3.1,", "q0 = [2.95,"))
    code, lines = run_main(capsys, "plan", task)
    assert code == 2 and "joint 'j1' would be at" in lines[0] and "outside its limits [-3, 3] rad" in lines[0]


def test_continuous_joints_as_angles_are_the_same_kinematics_and_dynamics(tmp_path):
    """Frame placements, RNEA and the mass matrix of the angle model equal the (cos, sin) model's, the
    reference configuration mapped to θ = atan2(sin, cos)."""
    import numpy as np
    import pinocchio as pin

    from toppra_contact.robot.model import _angle_joints

    (tmp_path / "arm.urdf").write_text(arm_urdf(kinds=("continuous", "revolute", "continuous")))
    model = pin.buildModelFromUrdf(str(tmp_path / "arm.urdf"))
    model.armature[:] = [0.1, 0.2, 0.3]
    theta = np.array([2.5, -0.7, -3.0])
    q = np.array([np.cos(2.5), np.sin(2.5), -0.7, np.cos(-3.0), np.sin(-3.0)])
    angles, reference = _angle_joints(model, q)
    assert (angles.nq, angles.nv) == (3, 3) and np.allclose(reference, theta, atol=1e-15)
    assert [f.name for f in angles.frames] == [f.name for f in model.frames]
    assert np.array_equal(angles.armature, model.armature) and np.array_equal(angles.effortLimit, model.effortLimit)
    data, data_angles = model.createData(), angles.createData()
    rng = np.random.default_rng(1)
    v, a = rng.normal(size=3), rng.normal(size=3)
    pin.framesForwardKinematics(model, data, q)
    pin.framesForwardKinematics(angles, data_angles, theta)
    for f in range(model.nframes):
        assert data.oMf[f].isApprox(data_angles.oMf[f], 1e-12)
    assert np.allclose(pin.rnea(model, data, q, v, a), pin.rnea(angles, data_angles, theta, v, a), atol=1e-12)
    assert np.allclose(pin.crba(model, data, q), pin.crba(angles, data_angles, theta), atol=1e-12)


def test_a_floating_base_is_refused_by_its_joint(tmp_path, capsys):
    """example-robot-data loads the SO-100 with a free flyer; the message said 'lock them', which no key does."""
    task = write_arm(tmp_path, arm_urdf(floating=True))
    assert_one_line(*run_main(capsys, "plan", task), task, "arm.urdf: joint float (FreeFlyer) moves frame 'tool'",
                    "nq = 10, nv = 9", "a floating base (free-flyer)", "give a fixed-base URDF")


def test_a_reference_configuration_outside_the_limits_is_not_called_the_tasks_q0(tmp_path, capsys):
    """example-robot-data's Kinova: its SRDF posture has joint 3 at -1.571 rad, its URDF limits [0.33, 5.95];
    without [robot] q0 the error named "[robot] q0[2]", which the task does not have."""
    task = write_arm(tmp_path, arm_urdf().replace(JOINT_LIMIT, JOINT_LIMIT.replace('lower="-3"', 'lower="0.5"'), 1))
    task.write_text("\n".join(line for line in task.read_text().splitlines() if not line.startswith("q0")))
    assert_one_line(*run_main(capsys, "plan", task), task, "[robot] q0 is not given",
                    "the model's reference configuration has j1 at 0, outside its position limits [0.5, 3]",
                    "give [robot] q0 within them")
