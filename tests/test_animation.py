"""The animation page: its scene against the plan, offline, and rendered by a real browser.

The scene's keyframes are checked against the paper's circle (5.2) in closed
form, and its parts from data (meshcat's commands decoded, the simple shapes against Pinocchio's
forward kinematics, the surfaces, the arrow, the camera); the page is checked for network references in its text and, in headless
Chromium with every host name unresolvable, for failed loads and JavaScript
errors (the check itself shown to see a planted one); pictures at #t=0 and #t=tf/2 show that the
robot is drawn (against the same page with ``&robot=0``) and that it moves, and ``#t=X`` pauses the
page at X (the animator stopped there, the picture unchanged ten frames later).
"""

from __future__ import annotations

import io
import re
import shutil

import numpy as np
import pytest
import umsgpack
from matplotlib.image import imread

from toppra_contact import animate_plan
from toppra_contact.planning.animation import ARROW_FRACTION, _visualizer, scene_commands

from .cli_runner import run_cli
from .conftest import ROOT

SHIPPED = ["case1", "case2", "two_circles", "ur5", "panda"]
#: The browser's window: small, so that software WebGL renders fast.
WINDOW = (480, 360)
#: A pixel "differs" when one of its channels differs by more than this (of 1).
PIXEL_TOLERANCE = 0.05


def plan_of(request, name):
    return request.getfixturevalue(f"{name}_plan")


@pytest.fixture(scope="module")
def pages(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("animation")
    return {name: animate_plan(plan_of(request, name), out / f"{name}.html") for name in SHIPPED}


def animation_tracks(commands):
    """{node path: {track name: (times, values)}} of the scene's set_animation command."""
    (animation,) = [c for c in map(umsgpack.unpackb, commands) if c["type"] == "set_animation"]
    return {
        a["path"]: {t["name"]: (np.array([k["time"] for k in t["keys"]]), np.array([k["value"] for k in t["keys"]]))
                    for t in a["clip"]["tracks"]}
        for a in animation["animations"]
    }


def test_keyframes_follow_the_plan_in_seconds(case2_plan, case2_task):
    """SIGMA Case 2: the tool (p = q for SIGMA) starts at the start point and ends at the end point at
    t = tf, in seconds (real time); the force arrow ends on the circle (5.2), points along its outward
    normal and has one length, that of 1 N, in contact, and none outside."""
    commands, f_max = scene_commands(case2_plan)
    tracks = animation_tracks(commands)
    t, tool = tracks["/meshcat/robot/visuals/tool_tip"][".position"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(case2_plan.tf, rel=1e-12)
    assert np.all(np.diff(t) > 0) and np.diff(t).max() <= 1 / 50
    np.testing.assert_allclose(tool[0], case2_task.start, atol=1e-9)
    np.testing.assert_allclose(tool[-1], case2_task.end, atol=1e-9)
    ft, position = tracks["/meshcat/scene/force"][".position"]
    _, quaternion = tracks["/meshcat/scene/force"][".quaternion"]
    _, scale = tracks["/meshcat/scene/force"][".scale"]
    np.testing.assert_array_equal(ft, t)
    inside = (t > case2_plan.t_entry + 1e-9) & (t < case2_plan.t_exit - 1e-9)
    outside = (t < case2_plan.t_entry - 1e-9) | (t > case2_plan.t_exit + 1e-9)
    assert inside.sum() > 30 and outside.sum() > 100
    p = position[inside]
    np.testing.assert_allclose(p[:, 0] ** 2 + (p[:, 1] - 1.5) ** 2, 0.25, atol=1e-9)
    # the arrow's y-axis, rotated by its quaternion (x, y, z, w), is the outward normal (p - c) / r
    x, y, z, w = quaternion[inside].T
    y_axis = np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)])
    np.testing.assert_allclose(y_axis, (p - [0.0, 1.5, 0.0]) / 0.5, atol=1e-9)
    assert f_max == pytest.approx(1.0)
    np.testing.assert_allclose(scale[inside, 1], scale[inside, 1][0], rtol=1e-12)
    assert scale[inside, 1][0] > 100 * ARROW_FRACTION * 1e-6
    np.testing.assert_allclose(scale[outside, 1], 1e-6)


def test_page_has_no_network_reference(pages):
    """No URL but XML namespace names, no src/href attribute, no fetch() outside meshcat's own bundle."""
    for name, path in pages.items():
        text = path.read_text(encoding="utf-8")
        assert 1e5 < len(text) < 2e7, name
        urls = set(re.findall(r"https?://[^\s\"'<>)]*", text))
        assert urls <= {"http://www.w3.org/1999/xhtml"}, (name, urls)
        assert not re.search(r"\b(src|href)\s*=", _outside_bundle(text)), name
        assert "fetch(" not in _outside_bundle(text), name


def _outside_bundle(text):
    """The page without meshcat's inlined bundle (the first <script> element)."""
    start = text.index("<script>")
    end = text.index("</script>", start)
    return text[:start] + text[end:]


def test_cli_writes_the_page(tmp_path):
    """``plan --animate`` writes the page and names it; ``verify --animate`` adds the simulated robot."""
    task = str(ROOT / "robots/sigma/case1.toml")
    res = run_cli("plan", task, "--gridpoints", "100", "--animate", tmp_path / "p.html")
    assert res.returncode == 0, res.stderr
    assert f"animation {tmp_path / 'p.html'}" in res.stdout
    res = run_cli("verify", task, "--gridpoints", "100", "--json", "--animate", tmp_path / "v.html")
    assert res.returncode == 0, res.stderr
    assert '"animation"' in res.stdout
    plan_page, verify_page = (tmp_path / "p.html").read_text(), (tmp_path / "v.html").read_text()
    assert ">simulated</span>" in verify_page and ">simulated</span>" not in plan_page


# --------------------------------------------------------------------------- the scene's parts, from data
def decoded(commands):
    """{node path: {command type: its last command}} of meshcat commands (msgpack), in order."""
    out = {}
    for command in map(umsgpack.unpackb, commands):
        out.setdefault(command["path"], {})[command["type"]] = command
    return out


def drawn(node):
    """A node's set_object: (its geometry, its material), as meshcat lowered them."""
    obj = node["set_object"]["object"]
    (geometry,), (material,) = obj["geometries"], obj["materials"]
    return geometry, material


def pose_of(node):
    """A node's set_transform as a 4 x 4 matrix (meshcat sends it column-major)."""
    return np.array(node["set_transform"]["matrix"]).reshape(4, 4).T


def rgba(color):
    return [((color >> k) & 255) / 255 for k in (16, 8, 0)] + [1.0]


def hand_built_robot(tool_offset=(0.02, -0.01, 0.05)):
    """Five joints of every one-axis kind: RX, PY, RZ at its parent's origin (no link), an unaligned
    revolute and an unaligned prismatic one, each placed with a rotation; the tool on the last."""
    import pinocchio as pin

    from toppra_contact.robot.model import Robot

    model = pin.Model()
    joints = [pin.JointModelRX(), pin.JointModelPY(), pin.JointModelRZ(),
              pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
              pin.JointModelPrismaticUnaligned(np.array([0.48, 0.6, -0.64]))]
    translations = [[0.1, 0.0, 0.3], [0.0, 0.25, 0.1], [0.0, 0.0, 0.0], [0.2, -0.1, 0.15], [0.0, 0.3, 0.0]]
    for k, (joint, translation) in enumerate(zip(joints, translations)):
        rotation = pin.rpy.rpyToMatrix(0.3 * k, -0.2, 0.1 + 0.4 * k)
        model.addJoint(k, joint, pin.SE3(rotation, np.array(translation)), f"j{k + 1}")
    model.addFrame(pin.Frame("flange", 5, 0, pin.SE3(pin.rpy.rpyToMatrix(0.5, 0, 0), np.array([0.0, 0.0, 0.12])),
                             pin.FrameType.OP_FRAME))
    return Robot(model, "flange", list(tool_offset), "hand-built")


def test_simple_shapes_are_the_kinematics(case2_plan):
    """Each link a cylinder of radius 0.6 r (r = 0.025 x size) from its parent joint's origin to the
    joint's (Pinocchio's forward kinematics at a q), a revolute joint a cylinder of radius 1.3 r and
    length 3 r on its axis (the joint's motion subspace), a prismatic one a rail of radius 0.5 r on its
    parent along its axis from min(travel, 0) - 2 r to max(travel, 0) + 2 r (the joint's origin there,
    by forward kinematics) and a cube of side 2.2 r on the moving body; the tool a link to the contact
    point and a sphere of radius 1.2 r there; all grey (SHAPE_COLOR), opaque. A link of no length is
    left out. SIGMA's two prismatic joints get their rails and blocks too."""
    import coal
    import pinocchio as pin

    from toppra_contact.planning.animation import SHAPE_COLOR, simple_shapes

    robot = hand_built_robot()
    model, data = robot.model, robot.model.createData()
    size, r = 1.6, 0.025 * 1.6
    q = np.array([[0.3, -0.05, 1.0, -0.7, 0.1], [0.1, 0.2, 0.4, 0.2, 0.25], [-0.5, 0.15, -0.3, 0.9, 0.05]])
    geometry = simple_shapes(robot, q, size)
    objects = {o.name: o for o in geometry.geometryObjects}
    assert sorted(objects) == sorted(["link_1", "axis_1", "link_2", "rail_2", "block_2", "axis_3", "link_4",
                                      "axis_4", "link_5", "rail_5", "block_5", "tool", "tool_tip"])
    for o in objects.values():
        np.testing.assert_array_equal(o.meshColor, rgba(SHAPE_COLOR))
    q0 = q[1]
    pin.forwardKinematics(model, data, q0)
    origin = [m.translation.copy() for m in data.oMi]

    def ends(o):
        """The world positions of a cylinder's two end centres, at q0."""
        assert isinstance(o.geometry, coal.Cylinder), o.name
        placed = data.oMi[o.parentJoint] * o.placement
        half = o.geometry.halfLength * placed.rotation[:, 2]
        return placed.translation - half, placed.translation + half

    def axis_of(j):
        """Joint j's axis in the world from its motion subspace (angular part, or linear if prismatic)."""
        s = np.asarray(data.joints[j].S).ravel()
        return data.oMi[j].rotation @ (s[3:] if np.linalg.norm(s[3:]) > 0 else s[:3])

    for j in (1, 2, 4, 5):
        o = objects[f"link_{j}"]
        parent = model.parents[j]
        assert o.parentJoint == parent and o.geometry.radius == pytest.approx(0.6 * r, rel=1e-12)
        a, b = ends(o)
        np.testing.assert_allclose(a, origin[parent], atol=1e-12)
        zero = data.oMi[parent] * model.jointPlacements[j]  # joint j's origin at its zero
        np.testing.assert_allclose(b, zero.translation, atol=1e-12)
        if j in (1, 4):  # revolute: that is the joint's origin
            np.testing.assert_allclose(b, origin[j], atol=1e-12)
    for j in (1, 3, 4):
        o = objects[f"axis_{j}"]
        assert o.parentJoint == j
        assert (o.geometry.radius, 2 * o.geometry.halfLength) == pytest.approx((1.3 * r, 3.0 * r), rel=1e-12)
        a, b = ends(o)
        np.testing.assert_allclose((a + b) / 2, origin[j], atol=1e-12)
        np.testing.assert_allclose(np.cross(b - a, axis_of(j)), 0.0, atol=1e-12)
    for j in (2, 5):
        travel = q[:, j - 1]
        lo, hi = min(travel.min(), 0.0) - 2 * r, max(travel.max(), 0.0) + 2 * r
        rail, block = objects[f"rail_{j}"], objects[f"block_{j}"]
        assert rail.parentJoint == model.parents[j] and rail.geometry.radius == pytest.approx(0.5 * r, rel=1e-12)
        at = []
        for x in (lo, hi):  # the joint's origin with its coordinate at the rail's ends
            qx = q0.copy()
            qx[j - 1] = x
            pin.forwardKinematics(model, data, qx)
            at.append(data.oMi[j].translation.copy())
        pin.forwardKinematics(model, data, q0)
        np.testing.assert_allclose(ends(rail), at, atol=1e-12)
        assert block.parentJoint == j and isinstance(block.geometry, coal.Box)
        np.testing.assert_allclose(block.geometry.halfSide, 1.1 * r, rtol=1e-12)
        assert block.placement.isIdentity()
    tool, tip = objects["tool"], objects["tool_tip"]
    contact = robot.frame_position(q0)
    assert tool.parentJoint == tip.parentJoint == 5
    np.testing.assert_allclose(ends(tool), [origin[5], contact], atol=1e-12)
    assert isinstance(tip.geometry, coal.Sphere) and tip.geometry.radius == pytest.approx(1.2 * r, rel=1e-12)
    np.testing.assert_allclose((data.oMi[5] * tip.placement).translation, contact, atol=1e-12)

    # SIGMA: two prismatic joints, no meshes
    sigma = case2_plan.joint_path.robot
    names = {o.name for o in simple_shapes(sigma, case2_plan.at(case2_plan.t_grid)["q"], 1.0).geometryObjects}
    assert {"rail_1", "block_1", "rail_2", "block_2", "tool_tip"} <= names


def test_joint_axis_of_each_kind():
    """Pinocchio's aligned joints by their letter, unaligned ones by their axis (the concrete joint or
    the model's generic one holding it), z for a joint of another kind."""
    import pinocchio as pin

    from toppra_contact.planning.animation import _joint_axis

    model = pin.Model()
    cases = [(pin.JointModelRX(), [1, 0, 0]), (pin.JointModelPY(), [0, 1, 0]), (pin.JointModelRZ(), [0, 0, 1]),
             (pin.JointModelRUBY(), [0, 1, 0]),
             (pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])), [0.0, 0.6, 0.8]),
             (pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, -0.8])), [0.6, 0.0, -0.8]),
             (pin.JointModelTranslation(), [0, 0, 1])]
    for k, (joint, axis) in enumerate(cases):
        model.addJoint(k, joint, pin.SE3.Identity(), f"j{k}")
        np.testing.assert_array_equal(_joint_axis(joint), axis, err_msg=joint.shortname())
        np.testing.assert_array_equal(_joint_axis(model.joints[k + 1]), axis, err_msg=joint.shortname())
        assert _joint_axis(joint).dtype == float


def test_example_robot_data_meshes_only_for_that_robot(case2_plan):
    """UR5 planned without meshes gets example-robot-data's (the same objects as loading it with
    them); a robot of that name with a joint moved by 5 cm, or with a joint renamed, gets none; SIGMA,
    not one of example-robot-data's robots, none."""
    import pinocchio as pin

    from toppra_contact.planning.animation import _example_robot_data_visuals
    from toppra_contact.robot.model import Robot

    ur5 = Robot.from_example_robot_data("ur5", "tool0", [0.0, 0.0, 0.1])
    assert ur5.visual_model is None
    visuals = _example_robot_data_visuals(ur5)
    reference = Robot.from_example_robot_data("ur5", "tool0", geometry=True).visual_model
    assert visuals is not None and visuals.ngeoms == reference.ngeoms > 0
    for a, b in zip(visuals.geometryObjects, reference.geometryObjects):
        assert (a.name, a.parentJoint, a.meshPath) == (b.name, b.parentJoint, b.meshPath)
        assert a.placement.isApprox(b.placement, 1e-12)
    moved = ur5.model.copy()
    moved.jointPlacements[3] = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])) * moved.jointPlacements[3]
    assert _example_robot_data_visuals(Robot(moved, "tool0", None, "ur5")) is None
    renamed = ur5.model.copy()
    renamed.names[2] = "elbow"
    assert _example_robot_data_visuals(Robot(renamed, "tool0", None, "ur5")) is None
    assert _example_robot_data_visuals(case2_plan.joint_path.robot) is None


def test_frame_times_are_the_fewest_within_a_frame():
    """From 0 to tf, evenly, ceil(tf x FRAMES_PER_SECOND) steps (each at most 1 / FRAMES_PER_SECOND), and
    at least the two ends."""
    from toppra_contact.planning.animation import FRAMES_PER_SECOND, _frame_times

    for tf in (0.004, 1.0, 2.3456):
        t = _frame_times(tf)
        steps = max(1, int(np.ceil(tf * FRAMES_PER_SECOND)))
        assert t.size == steps + 1 and t[0] == 0.0 and t[-1] == tf, tf
        np.testing.assert_allclose(np.diff(t), tf / steps, rtol=1e-9)
        assert tf / steps <= 1 / FRAMES_PER_SECOND + 1e-15 and (steps == 1 or tf / (steps - 1) > 1 / FRAMES_PER_SECOND)


def test_plan_at_is_the_plans_state(case2_plan):
    """At the frame times, at the gridpoints' times (their right-hand side, as ``plan.at``) and between
    them, the state is ``plan.at``'s; before 0 and after tf, the ends'."""
    from toppra_contact.planning.animation import _frame_times, plan_at

    plan = case2_plan
    grid = plan.t_grid
    t = np.concatenate([_frame_times(plan.tf), grid, (grid[:-1] + grid[1:]) / 2])
    mine, theirs = plan_at(plan, t), plan.at(t)
    for key in ("s", "sd", "sdd", "q", "qd", "qdd", "normal_force"):
        np.testing.assert_allclose(mine[key], theirs[key], rtol=1e-9, atol=1e-12, err_msg=key)
    ends = plan_at(plan, [-1.0, plan.tf + 1.0])
    np.testing.assert_allclose(ends["q"], plan.at(np.array([0.0, plan.tf]))["q"], atol=1e-12)


def test_materials_and_lines_as_documented():
    """A material of the colour given, opaque by default, transparent exactly when its opacity is
    below 1; a line through the points given (as float32), of the colour and width given, 3 by default."""
    from toppra_contact.planning.animation import _line, _material

    vis = _visualizer()  # meshcat imported as the module does (without its server's warning)
    for args, (opacity, transparent) in (((0x123456,), (1.0, False)), ((0x123456, 1.0), (1.0, False)),
                                          ((0x123456, 0.55), (0.55, True))):
        m = _material(*args).lower({})  # as sent
        assert (m["type"], m["color"], m["opacity"], m["transparent"]) == (
            "MeshLambertMaterial", 0x123456, opacity, transparent), args
    points = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.5], [-1.0, 0.25, 0.0]])
    vis["a"].set_object(_line(points, 0xFF00AA, 2.5))
    vis["b"].set_object(_line(points, 0x00AA00))
    nodes = decoded(vis.window.commands)
    for name, color, width in (("a", 0xFF00AA, 2.5), ("b", 0x00AA00, 3.0)):
        geometry, material = drawn(nodes[f"/meshcat/{name}"])
        position = geometry["data"]["attributes"]["position"]
        assert position["type"] == "Float32Array"
        np.testing.assert_array_equal(np.frombuffer(position["array"].data, np.float32).reshape(-1, 3), points)
        assert (material["type"], material["color"], material["linewidth"]) == ("LineBasicMaterial", color, width)


def test_surfaces_around_the_path():
    """A plane: a box 0.01 x size thick, its top face on the plane (its z the normal), centred at the mean
    of the points projected onto it, as wide as they spread there plus 0.6 x size; a sphere: itself; a
    cylinder: along its axis, from 0.1 x size below the points' lowest projection on it to their
    highest; all grey (SURFACE_COLOR) at SURFACE_OPACITY."""
    from toppra_contact.geometry.surfaces import Cylinder, Plane, Sphere
    from toppra_contact.planning.animation import SURFACE_COLOR, SURFACE_OPACITY, _surface

    n = np.array([0.0, 0.6, 0.8])
    plane = Plane(np.array([0.1, 0.2, 1.0]), n)
    rng = np.random.default_rng(3)
    points = rng.normal(size=(12, 3))  # off the plane: drawn where they project onto it
    center, axis = np.array([0.3, -0.2, 0.5]), np.array([0.48, 0.6, -0.64])
    size = 2.0
    vis = _visualizer()
    _surface(vis, "p", plane, points, size)
    _surface(vis, "s", Sphere(center, 0.4), points, size)
    _surface(vis, "c", Cylinder(center, axis, 0.3), points, size)
    nodes = decoded(vis.window.commands)
    for name in "psc":
        _, material = drawn(nodes[f"/meshcat/scene/surfaces/{name}"])
        assert (material["type"], material["color"]) == ("MeshLambertMaterial", SURFACE_COLOR), name
        assert (material["opacity"], material["transparent"]) == (SURFACE_OPACITY, True), name

    box, _ = drawn(nodes["/meshcat/scene/surfaces/p"])
    pose = pose_of(nodes["/meshcat/scene/surfaces/p"])
    rotation = pose[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotation[:, 2], n, atol=1e-12)
    onto = points - np.outer((points - plane.point) @ n, n)
    assert box["type"] == "BoxGeometry" and box["depth"] == pytest.approx(0.01 * size, rel=1e-12)
    top = pose[:3, 3] + n * box["depth"] / 2
    np.testing.assert_allclose(top, onto.mean(axis=0), atol=1e-12)
    local = (onto - top) @ rotation
    np.testing.assert_allclose(local[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose([box["width"], box["height"]], np.ptp(local[:, :2], axis=0) + 0.6 * size, rtol=1e-12)

    sphere, _ = drawn(nodes["/meshcat/scene/surfaces/s"])
    assert sphere["type"] == "SphereGeometry" and sphere["radius"] == 0.4
    np.testing.assert_allclose(pose_of(nodes["/meshcat/scene/surfaces/s"]), [[1, 0, 0, 0.3], [0, 1, 0, -0.2],
                                                                             [0, 0, 1, 0.5], [0, 0, 0, 1]])

    cylinder, _ = drawn(nodes["/meshcat/scene/surfaces/c"])
    pose = pose_of(nodes["/meshcat/scene/surfaces/c"])
    along = (points - center) @ axis
    lo, hi = along.min() - 0.1 * size, along.max()
    assert cylinder["type"] == "CylinderGeometry"
    assert cylinder["radiusTop"] == cylinder["radiusBottom"] == 0.3
    assert cylinder["height"] == pytest.approx(hi - lo, rel=1e-12)
    np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(pose[:3, 1], axis, atol=1e-12)  # meshcat's cylinder is along its y
    np.testing.assert_allclose(pose[:3, 3], center + axis * (lo + hi) / 2, atol=1e-12)


def test_page_holds_the_scene_the_title_and_the_simulation(case2_plan, tmp_path):
    """``animate_plan`` into a folder not yet made: the page's title and caption are the title given,
    its commands the scene's, simulation included (its robot and trace), meshcat's bundle inlined, TF
    the plan's tf; without a title, the caption names the robot and tf."""
    import base64
    import json
    from pathlib import Path
    from types import SimpleNamespace

    from toppra_contact.planning.animation import _meshcat, animation_html

    meshcat = _meshcat()  # imported as the module does (without its server's warning)

    plan = case2_plan
    t = np.linspace(0.0, plan.tf, 7)
    states = plan.at(t)
    tool = np.array([plan.joint_path.robot.frame_position(q) for q in states["q"]])
    run = SimpleNamespace(t=t, q=states["q"], p=tool)
    path = animate_plan(plan, tmp_path / "new" / "folder" / "page.html", run, "Case <2>")
    assert path == tmp_path / "new" / "folder" / "page.html"
    text = path.read_text(encoding="utf-8")
    assert "<title>Case &lt;2&gt;</title>" in text and "Case &lt;2&gt;<br>" in text
    bundle = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")
    assert bundle in text
    assert f"var TF = {plan.tf};" in text
    (listed,) = re.findall(r"var commands = (\[.*?\]);", text)
    commands = [base64.b64decode(c) for c in json.loads(listed)]
    nodes = decoded(commands)
    assert "/meshcat/scene/trace/simulated" in nodes and any(p.startswith("/meshcat/simulated/") for p in nodes)
    expected, _ = scene_commands(plan, run)
    assert [umsgpack.unpackb(c)["path"] for c in commands] == [umsgpack.unpackb(c)["path"] for c in expected]
    plain = animation_html(plan)
    assert f"<title>{plan.joint_path.robot.name}: tf = {plan.tf:.4f} s</title>" in plain


def test_force_arrow_is_a_unit_arrow_along_minus_y():
    """The arrow's shaft (radius r, the argument) from the node's origin to y = -0.75, its head a cone of
    radius 2.5 r from there to its tip at y = -1 (three.js's cone points along +y: turned over about x),
    both FORCE_COLOR, opaque: a unit arrow for the keyframes' scale along y."""
    from toppra_contact.planning.animation import FORCE_COLOR, _arrow

    vis = _visualizer()
    _arrow(vis, 1.0, 0.02)
    nodes = decoded(vis.window.commands)
    shaft, head = nodes["/meshcat/scene/force/shaft"], nodes["/meshcat/scene/force/head"]
    for node in (shaft, head):
        _, material = drawn(node)
        assert (material["type"], material["color"], material["opacity"], material["transparent"]) == (
            "MeshLambertMaterial", FORCE_COLOR, 1.0, False)

    def along_y(node, height):
        """Where the node's shape's ends (y = -h/2 and +h/2 in its own frame) are, and its +y axis."""
        pose = pose_of(node)
        ends = [pose @ [0.0, y, 0.0, 1.0] for y in (-height / 2, height / 2)]
        return [e[:3] for e in ends], pose[:3, :3] @ [0.0, 1.0, 0.0]

    cylinder, _ = drawn(shaft)
    assert cylinder["type"] == "CylinderGeometry" and cylinder["radiusTop"] == cylinder["radiusBottom"] == 0.02
    (bottom, top), y = along_y(shaft, cylinder["height"])
    np.testing.assert_allclose([bottom, top], [[0.0, -0.75, 0.0], [0.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(y, [0.0, 1.0, 0.0], atol=1e-12)
    cone, _ = drawn(head)
    assert cone["type"] == "ConeGeometry" and cone["radius"] == pytest.approx(2.5 * 0.02, rel=1e-12)
    (base, tip), y = along_y(head, cone["height"])  # the cone's tip at +h/2 of its own y
    np.testing.assert_allclose([base, tip], [[0.0, -0.75, 0.0], [0.0, -1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(y, [0.0, -1.0, 0.0], atol=1e-12)


def test_scene_is_the_plan_and_the_simulation(case2_plan):
    """SIGMA Case 2 with a simulated run (the plan's own states at 7 times): each path piece a line
    through 200 points of it (contact red, free blue, width 4), a surface only for the contact piece;
    the tool's trace through its positions at 20 times the frames' count (green, width 2) and the run's
    (orange); the entry and exit markers (radius 0.015 x the scene's size) at the tool's position at
    t_entry and t_exit, on the circle; both robots first at q(0) by forward kinematics, the simulated
    one orange at opacity 0.4, keyed at the run's q interpolated to the frame times, the planned one at
    the plan's q; the camera aimed at the scene's centre from 1.7 x its size; played on opening,
    LOOPS times."""
    from types import SimpleNamespace

    import pinocchio as pin

    from toppra_contact.planning.animation import (
        CONTACT_COLOR, FREE_COLOR, LOOPS, SHAPE_COLOR, SIMULATED_COLOR, TRACE_COLOR, _frame_times,
    )

    plan = case2_plan
    robot, cartesian = plan.joint_path.robot, plan.joint_path.cartesian
    t_run = np.linspace(0.0, plan.tf, 7)
    run_q = plan.at(t_run)["q"] * [1.0, 1.01]  # a run a little off the plan
    run = SimpleNamespace(t=t_run, q=run_q, p=np.array([robot.frame_position(q) for q in run_q]))
    commands, _ = scene_commands(plan, run)
    nodes = decoded(commands)

    def points(node):
        geometry, material = drawn(node)
        data = geometry["data"]["attributes"]["position"]["array"].data
        return np.frombuffer(data, np.float32).reshape(-1, 3), material

    pieces = []
    for k, (segment, surface) in enumerate(zip(cartesian.segments, cartesian.surfaces)):
        drawn_points, material = points(nodes[f"/meshcat/scene/path/{k}"])
        expected = segment(np.linspace(segment.s_start, segment.s_end, 200), 0)
        np.testing.assert_allclose(drawn_points, expected, atol=1e-6)
        assert (material["color"], material["linewidth"]) == ((CONTACT_COLOR if surface else FREE_COLOR), 4.0)
        assert (f"/meshcat/scene/surfaces/{k}" in nodes) == (surface is not None)
        pieces.append(expected)
    times = _frame_times(plan.tf)
    dense = np.linspace(0.0, plan.tf, 20 * times.size)
    tool = np.array([robot.frame_position(q) for q in plan.at(dense)["q"]])
    trace, material = points(nodes["/meshcat/scene/trace/planned"])
    np.testing.assert_allclose(trace, tool, atol=1e-6)
    assert (material["color"], material["linewidth"]) == (TRACE_COLOR, 2.0)
    trace, material = points(nodes["/meshcat/scene/trace/simulated"])
    np.testing.assert_allclose(trace, run.p, atol=1e-6)
    assert (material["color"], material["linewidth"]) == (SIMULATED_COLOR, 2.0)

    center, size = scene_extent(plan)
    for name, t, color in (("entry", plan.t_entry, 0x2CA02C), ("exit", plan.t_exit, 0x8C564B)):
        node = nodes[f"/meshcat/scene/{name}/0"]
        sphere, material = drawn(node)
        assert sphere["radius"] == pytest.approx(0.015 * size, rel=1e-9) and material["color"] == color
        p = pose_of(node)[:3, 3]
        np.testing.assert_allclose(p, robot.frame_position(plan.at(np.array([t]))["q"][0]), atol=1e-6)
        assert p[0] ** 2 + (p[1] - 1.5) ** 2 == pytest.approx(0.25, abs=1e-9)
    assert not any(path.startswith(("/meshcat/scene/entry/1", "/meshcat/scene/exit/1")) for path in nodes)

    # SIGMA's rails span the plan's travel and the run's (here beyond the plan's on y)
    travel = np.vstack([plan.at(times)["q"], run.q])
    r = 0.025 * size
    for j in (1, 2):
        rail, _ = drawn(nodes[f"/meshcat/robot/visuals/rail_{j}"])
        lo, hi = min(travel[:, j - 1].min(), 0.0) - 2 * r, max(travel[:, j - 1].max(), 0.0) + 2 * r
        assert rail["height"] == pytest.approx(hi - lo, rel=1e-9), j

    q0 = plan.at(np.array([0.0]))["q"][0]
    pin.forwardKinematics(robot.model, robot.data, q0)
    tracks = animation_tracks(commands)
    q_run = np.column_stack([np.interp(times, run.t, qj) for qj in run.q.T])
    for root, color, opacity, q_keyed in (("robot", SHAPE_COLOR, 1.0, plan.at(times)["q"]),
                                          ("simulated", SIMULATED_COLOR, 0.4, q_run)):
        tip = nodes[f"/meshcat/{root}/visuals/tool_tip"]
        _, material = drawn(tip)
        assert (material["color"], material["opacity"], material["transparent"]) == (color, opacity, opacity < 1)
        np.testing.assert_allclose(pose_of(tip)[:3, 3], robot.frame_position(q0), atol=1e-9)
        t, keyed = tracks[f"/meshcat/{root}/visuals/tool_tip"][".position"]
        np.testing.assert_allclose(t, times, rtol=1e-12)
        np.testing.assert_allclose(keyed, [robot.frame_position(q) for q in q_keyed], atol=1e-9)
    (animation,) = [c for c in map(umsgpack.unpackb, commands) if c["type"] == "set_animation"]
    assert animation["options"] == {"play": True, "repetitions": LOOPS}
    assert {a["clip"]["fps"] for a in animation["animations"]} == {1}  # keyed in seconds

    # the force arrow: 0.008 x size thick, its head 2.5 times that (a unit arrow, scaled along y by the keys)
    shaft, _ = drawn(nodes["/meshcat/scene/force/shaft"])
    head, _ = drawn(nodes["/meshcat/scene/force/head"])
    assert shaft["radiusTop"] == pytest.approx(0.008 * size, rel=1e-9) and shaft["height"] == 0.75
    assert head["radius"] == pytest.approx(2.5 * 0.008 * size, rel=1e-9) and head["height"] == 0.25

    check_camera(nodes, center, size)


def scene_extent(plan):
    """The scene's centre and size (its largest side): the path, the tool's trace (20 times the frames'
    count), the joints' origins (forward kinematics) at about ten frames (every (frames // 10)-th from the
    first: the camera's framing needs no more) and the world's origin."""
    import pinocchio as pin

    from toppra_contact.planning.animation import _frame_times

    robot, cartesian = plan.joint_path.robot, plan.joint_path.cartesian
    times = _frame_times(plan.tf)
    pieces = [seg(np.linspace(seg.s_start, seg.s_end, 200), 0) for seg in cartesian.segments]
    tool = [robot.frame_position(q) for q in plan.at(np.linspace(0.0, plan.tf, 20 * times.size))["q"]]
    origins = []
    for q in plan.at(times[:: max(1, times.size // 10)])["q"]:
        pin.forwardKinematics(robot.model, robot.data, q)
        origins += [m.translation.copy() for m in robot.data.oMi]
    everything = np.vstack(pieces + [np.array(tool), np.array(origins), np.zeros((1, 3))])
    return (everything.min(axis=0) + everything.max(axis=0)) / 2, np.ptp(everything, axis=0).max()


def check_camera(nodes, center, size):
    """The camera aimed at the centre, from 1.7 x the size (at least 0.3) to the front right, above."""
    np.testing.assert_allclose(pose_of(nodes["/Cameras/default"])[:3, 3], center, atol=1e-12)
    offset = 1.7 * max(size, 0.3) * np.array([1.0, -1.1, 0.7]) / np.linalg.norm([1.0, -1.1, 0.7])
    camera = nodes["/Cameras/default/rotated/<object>"]["set_property"]
    assert camera["property"] == "position"
    np.testing.assert_allclose(camera["value"], [offset[0], offset[2], -offset[1]], atol=1e-12)  # three.js: y up


def test_ur5_scene_draws_its_meshes_and_frames_it(ur5_plan):
    """UR5, planned without meshes, is drawn with example-robot-data's (their objects' names, not simple
    shapes), and the camera frames its scene, whose extent differs on each axis."""
    from toppra_contact.planning.animation import _example_robot_data_visuals

    commands, _ = scene_commands(ur5_plan)
    nodes = decoded(commands)
    drawn_names = {path.rsplit("/", 1)[1] for path, node in nodes.items()
                   if path.startswith("/meshcat/robot/visuals/") and "set_object" in node}
    visuals = _example_robot_data_visuals(ur5_plan.joint_path.robot)
    assert drawn_names == {o.name for o in visuals.geometryObjects}
    check_camera(nodes, *scene_extent(ur5_plan))


def test_force_arrow_keys_follow_the_force(two_circles_plan):
    """The two circles (the force 0.3 to 1 N): in contact, the arrow's length is ARROW_FRACTION x the
    scene's size x f / f_max (f_max the largest force of the frames); outside, 1e-6 (invisible),
    pointing along z; never scaled across (x, z scale 1); the scale keyed as a vector3."""
    plan = two_circles_plan
    commands, f_max = scene_commands(plan)
    from toppra_contact.planning.animation import _frame_times

    states = plan.at(_frame_times(plan.tf))
    f, inside = states["normal_force"], states["in_contact"]
    assert f_max == pytest.approx(np.abs(f).max(), rel=1e-12) and np.ptp(f[inside]) > 0.5
    _, size = scene_extent(plan)
    (animation,) = [c for c in map(umsgpack.unpackb, commands) if c["type"] == "set_animation"]
    (force,) = [a for a in animation["animations"] if a["path"] == "/meshcat/scene/force"]
    assert {t["name"]: t["type"] for t in force["clip"]["tracks"]}[".scale"] == "vector3"
    tracks = animation_tracks(commands)["/meshcat/scene/force"]
    _, scale = tracks[".scale"]
    np.testing.assert_allclose(scale[inside, 1], ARROW_FRACTION * size * f[inside] / f_max, rtol=1e-9)
    np.testing.assert_allclose(scale[~inside, 1], 1e-6)
    np.testing.assert_array_equal(scale[:, [0, 2]], 1.0)
    x, y, z, w = tracks[".quaternion"][1][~inside].T
    y_axis = np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)])
    np.testing.assert_allclose(y_axis, np.tile([0.0, 0.0, 1.0], (len(x), 1)), atol=1e-12)


# --------------------------------------------------------------------------- in a browser
def _browser(profile):
    """A headless Chromium driven by selenium through Debian's chromedriver, or a skip saying what is missing."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if chromium is None or driver is None:
        pytest.skip("no headless browser: install Debian's chromium and chromium-driver (.ci/run does)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                f"--user-data-dir={profile}",  # a new, empty one
                # software WebGL
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                # any network access fails, and shows in the log as a failed load
                "--host-resolver-rules=MAP * ~NOTFOUND"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    browser = webdriver.Chrome(service=Service(driver), options=options)
    browser.set_window_size(*WINDOW)
    return browser


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    driver = _browser(tmp_path_factory.mktemp("chromium-profile"))
    yield driver
    driver.quit()


def picture(browser, url):
    """The page at url rendered: its screenshot (RGB floats) after two animation frames."""
    browser.get(url)
    browser.execute_async_script(
        "var done = arguments[arguments.length - 1]; requestAnimationFrame(() => requestAnimationFrame(done));"
    )
    return imread(io.BytesIO(browser.get_screenshot_as_png()))[..., :3]


def errors(browser):
    """Browser log entries that are errors: failed loads, uncaught exceptions, console.error."""
    return [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"]


def differ(a, b):
    return np.abs(a - b).max(axis=-1) > PIXEL_TOLERANCE


@pytest.mark.parametrize("name", SHIPPED)
def test_browser_draws_the_robot_and_it_moves(browser, pages, name, request):
    tf = plan_of(request, name).tf
    url = pages[name].as_uri()
    empty = picture(browser, f"{url}#t=0&robot=0")
    start = picture(browser, f"{url}#t=0")
    middle = picture(browser, f"{url}#t={tf / 2:.6f}")
    assert errors(browser) == []
    robot = differ(start, empty)  # where the robot is at t = 0
    assert robot.mean() > 0.002, f"{name}: the robot covers {robot.mean():.2%} of the picture"
    moved = differ(start, middle)[robot].mean()
    assert moved > 0.1, f"{name}: {moved:.1%} of the robot's pixels change between t = 0 and t = tf/2"


def test_hash_time_pauses_the_page_there(browser, pages, case2_plan):
    """``#t=X``: the animation paused, at X seconds (clamped to [0, tf]), the picture still a few frames on."""
    url = pages["case2"].as_uri()
    tf = case2_plan.tf
    for asked, expected in ((1.25, 1.25), (tf + 5.0, tf), (-1.0, 0.0)):
        first = picture(browser, f"{url}#t={asked}")
        playing, time = browser.execute_script("return [viewer.animator.playing, viewer.animator.time];")
        assert playing is False and time == pytest.approx(expected, abs=1e-9), (asked, playing, time)
        browser.execute_async_script(  # ten more frames: a playing animation would have moved the robot
            "var done = arguments[arguments.length - 1], n = 0;"
            "(function next() { if (++n > 10) done(); else requestAnimationFrame(next); })();"
        )
        later = imread(io.BytesIO(browser.get_screenshot_as_png()))[..., :3]
        assert not differ(first, later).any(), asked
    assert errors(browser) == []


def test_javascript_errors_are_seen(browser, tmp_path):
    """The error check itself: an uncaught exception, console.error and a failed load each show in the log."""
    page = tmp_path / "broken.html"
    page.write_text("<html><body><script>console.error('planted'); setTimeout(function () { null.x; }, 0);</script>"
                    "<img src='http://example.invalid/x.png'></body></html>")
    browser.get(page.as_uri())
    browser.execute_async_script("var done = arguments[arguments.length - 1]; setTimeout(done, 200);")
    found = " ".join(errors(browser))
    assert "planted" in found and "null" in found and "example.invalid" in found, found


def test_unwritable_page_is_one_error_line(tmp_path):
    """``--animate`` naming a directory: status 2, one line that names it and says what to do; a name
    without ``.html`` is refused before planning (issue 26)."""
    (tmp_path / "page.html").mkdir()
    for target, fix in ((tmp_path / "page.html", "it is a folder; give a file name"),
                        (tmp_path, "no suffix names its format; end the file name in .html")):
        res = run_cli("plan", ROOT / "robots/sigma/case2.toml", "--gridpoints", "50", "--animate", target)
        assert res.returncode == 2
        (line,) = res.stderr.splitlines()
        assert f"--animate {target}" in line or f"cannot write {target}" in line, line
        assert fix in line, line


def test_plan_animate_is_animate_plan(case2_plan, tmp_path, monkeypatch):
    """``plan.animate(path, simulation)`` (the API of issue 16) hands the plan to ``animate_plan``, whose
    page the tests above check; a page is written where asked."""
    import toppra_contact.planning.animation as animation

    calls = []
    original = animation.animate_plan
    monkeypatch.setattr(animation, "animate_plan", lambda *args: calls.append(args) or original(*args))
    written = case2_plan.animate(tmp_path / "case2.html")
    assert calls == [(case2_plan, tmp_path / "case2.html", None)]
    assert written == tmp_path / "case2.html" and written.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
