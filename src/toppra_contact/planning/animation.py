"""The plan played in the browser: one self-contained HTML page drawn with meshcat.

The robot is drawn by Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer`
from its visual geometry (example-robot-data's or the URDF's meshes; a robot
without meshes, like SIGMA, as simple shapes built from its kinematics, see
:func:`simple_shapes`), and the scene around it: the surface, the path (free
pieces blue, contact curves red), the entry and exit points, the tool point's
trace, and the contact force :math:`f_n` as an arrow from the contact point
along :math:`-n` into the translucent surface, its length proportional to :math:`f_n`. A simulation, if
given, is a second, translucent robot over the planned one.

Nothing is served: the scene's meshcat commands are recorded in the process
(:class:`_Recorder` stands in for meshcat's server) and written, with
meshcat's JavaScript bundle, into the page, so it opens from the file with no
network. Its motion is a meshcat animation keyed in seconds, played in real
time by three.js; meshcat's panel has play, pause, the time slider and
``timeScale`` (the speed). The URL fragment ``#t=SECONDS`` opens the page
paused at that time, and ``&robot=0`` hides the robots (both for repeatable
pictures).

The page is one of the plan's own outputs, as the export is: it lives in planning, so that
:meth:`~toppra_contact.planning.trajectory.ContourPlan.animate` delegates down the stages. A
simulation is any run with times, joint positions and tool positions (:class:`SimulatedRun`), as
:class:`~toppra_contact.analysis.simulate.Simulation` is.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from ..files import PAGE_SUFFIXES, check_writable, output_suffix, write_text
from ..geometry.surfaces import Cylinder, Plane, Sphere, Surface
from ..robot.model import Robot
from .plan_types import Plan

#: Keyframes per second of the animation (three.js interpolates between them).
FRAMES_PER_SECOND = 60
#: How many times the page plays the motion before it stops (by then, a user has paused it).
LOOPS = 1_000_000
#: The largest force's arrow, as a fraction of the scene's size.
ARROW_FRACTION = 0.25
#: Surfaces are translucent: the force arrow is drawn inside them.
SURFACE_OPACITY = 0.55
#: Colours (RGB).
FREE_COLOR, CONTACT_COLOR, TRACE_COLOR, SIMULATED_COLOR = 0x1F77B4, 0xD62728, 0x2CA02C, 0xFF7F0E
SURFACE_COLOR, FORCE_COLOR, SHAPE_COLOR = 0xB0B0B0, 0x9467BD, 0x708090


class SimulatedRun(Protocol):
    """A run drawn over the plan: times ``t`` (N,), joint positions ``q`` (N, nq), tool positions ``p`` (N, 3)."""

    t: np.ndarray
    q: np.ndarray
    p: np.ndarray


class _Recorder:
    """A meshcat window that keeps the commands instead of sending them to a server.

    ``meshcat.Visualizer(window=_Recorder())`` is a full visualizer: Pinocchio's
    ``MeshcatVisualizer`` and meshcat's animation API work on it unchanged.
    """

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command: Any) -> None:
        import umsgpack

        self.commands.append(umsgpack.packb(command.lower()))


def _meshcat():
    """meshcat, and Pinocchio's viewer of it, imported without the warning of meshcat's unused server."""
    import warnings

    with warnings.catch_warnings():  # meshcat imports its server's deprecated zmq event loop
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import pinocchio.visualize  # noqa: F401
    return meshcat


def _visualizer():
    """A meshcat visualizer on a :class:`_Recorder`."""
    return _meshcat().Visualizer(window=_Recorder())


# --------------------------------------------------------------------------- the robot's geometry
def _example_robot_data_visuals(robot: Robot) -> pin.GeometryModel | None:
    """example-robot-data's meshes for a robot planned without them, if it is that robot.

    Planning reads no meshes (:meth:`Robot.from_example_robot_data`); they are
    loaded here again by name, and used only if the model loaded with them has
    the same joints at the same placements, so that a URDF robot that merely
    shares a name gets simple shapes instead.
    """
    from example_robot_data import robots_loader

    from ..exceptions import RobotError

    if robot.name not in robots_loader.ROBOTS:
        return None
    try:
        loaded = Robot.from_example_robot_data(
            robot.name, robot.frame, robot.tool_offset, geometry=True, tool_rotation=robot.tool_rotation
        )
    except RobotError:
        return None
    same = list(loaded.model.names) == list(robot.model.names) and all(
        a.isApprox(b, 1e-9) for a, b in zip(loaded.model.jointPlacements, robot.model.jointPlacements)
    )
    return loaded.visual_model if same else None


def simple_shapes(robot: Robot, q: np.ndarray, size: float) -> pin.GeometryModel:
    """The robot drawn from its kinematics alone, for a model without meshes.

    A revolute joint is a short cylinder on its axis; a prismatic joint a rail
    on its parent along its axis, as long as the joint's travel in ``q`` (the
    configurations shown), and a block on the moving body; links are
    cylinders from each joint to the next and to the contact point. ``size``:
    the scene's extent, which sets the shapes' thickness.
    """
    import coal

    model = robot.model
    geometry = pin.GeometryModel()
    radius = 0.025 * size

    def add(name: str, joint: int, shape: Any, placement: pin.SE3) -> None:
        obj = pin.GeometryObject(name, joint, placement, shape)
        obj.meshColor = np.array([((SHAPE_COLOR >> k) & 255) / 255 for k in (16, 8, 0)] + [1.0])
        geometry.addGeometryObject(obj)

    def along(axis: np.ndarray, center: np.ndarray) -> pin.SE3:
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).toRotationMatrix()
        return pin.SE3(rotation, center)

    def link(name: str, joint: int, a: np.ndarray, b: np.ndarray) -> None:
        length = float(np.linalg.norm(b - a))
        if length > 1e-6 * size:
            add(name, joint, coal.Cylinder(0.6 * radius, length), along((b - a) / length, (a + b) / 2))

    for j in range(1, model.njoints):
        joint = model.joints[j]
        parent = model.parents[j]
        placement = model.jointPlacements[j]
        kind = joint.shortname()
        link(f"link_{j}", parent, np.zeros(3), placement.translation)
        if kind.startswith("JointModelP"):
            axis_local = _joint_axis(joint)
            axis = placement.rotation @ axis_local
            travel = q[:, joint.idx_q]
            # from the joint's zero, where the rail meets its parent, to its travel's far end
            lo, hi = min(float(travel.min()), 0.0) - 2 * radius, max(float(travel.max()), 0.0) + 2 * radius
            center = placement.translation + axis * (lo + hi) / 2
            add(f"rail_{j}", parent, coal.Cylinder(0.5 * radius, hi - lo), along(axis, center))
            add(f"block_{j}", j, coal.Box(*(2.2 * radius * np.ones(3))), pin.SE3.Identity())
        else:
            add(f"axis_{j}", j, coal.Cylinder(1.3 * radius, 3.0 * radius), along(_joint_axis(joint), np.zeros(3)))
    frame = model.frames[robot.frame_id]
    link("tool", frame.parentJoint, np.zeros(3), frame.placement.translation)
    add("tool_tip", frame.parentJoint, coal.Sphere(1.2 * radius), frame.placement)
    return geometry


def _joint_axis(joint: Any) -> np.ndarray:
    """A one-axis joint's axis in its own frame (Pinocchio's RX/PY/... or unaligned ones; z for others).

    ``model.joints[j]`` is Pinocchio's generic joint, which has no ``axis``: the concrete joint it
    holds (``extract()``) has, for the unaligned kinds.
    """
    if hasattr(joint, "extract"):
        joint = joint.extract()
    kind = joint.shortname()
    if hasattr(joint, "axis"):
        return np.asarray(joint.axis, dtype=float)
    letter = kind[-1]
    return np.eye(3)["XYZ".index(letter)] if letter in "XYZ" else np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------- times and states
def _frame_times(tf: float) -> np.ndarray:
    return np.linspace(0.0, tf, max(2, int(np.ceil(tf * FRAMES_PER_SECOND)) + 1))


def plan_at(plan: Plan, t: np.ndarray) -> dict[str, np.ndarray]:
    """The planned state at the times t (within [0, tf]), from :meth:`ContourPlan.states`."""
    grid = plan.t_grid
    t = np.clip(np.asarray(t, dtype=float), 0.0, grid[-1])
    i = np.clip(grid.searchsorted(t, "right") - 1, 0, grid.size - 2)
    fraction = np.clip((t - grid[i]) / np.diff(grid)[i], 0.0, 1.0)
    return plan.states(i, fraction)


def _joint_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The joints' origins in the world at q (the robot's extent, for the camera)."""
    pin.forwardKinematics(robot.model, robot.data, q)
    return np.array([m.translation for m in robot.data.oMi])


# --------------------------------------------------------------------------- the scene
def _material(color: int, opacity: float = 1.0):
    import meshcat.geometry as mg

    return mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


def _line(points: np.ndarray, color: int, width: float = 3.0):
    import meshcat.geometry as mg

    return mg.Line(mg.PointsGeometry(np.asarray(points, dtype=np.float32).T), mg.LineBasicMaterial(color=color, linewidth=width))


def _surface(vis, name: str, surface: Surface, points: np.ndarray, size: float) -> None:
    """The surface near the path: a plane patch, a sphere, a cylinder as long as the path along its axis."""
    import meshcat.geometry as mg
    import meshcat.transformations as tf

    node = vis[f"scene/surfaces/{name}"]
    if isinstance(surface, Plane):
        n = surface.normal(surface.point)
        onto = points - np.outer((points - surface.point) @ n, n)
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).toRotationMatrix()
        local = (onto - onto.mean(axis=0)) @ rotation
        extent = np.ptp(local[:, :2], axis=0) + 0.6 * size
        thickness = 0.01 * size
        node.set_object(mg.Box([extent[0], extent[1], thickness]), _material(SURFACE_COLOR, SURFACE_OPACITY))
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = onto.mean(axis=0) - n * thickness / 2  # the box's top face on the plane
        node.set_transform(pose)
    elif isinstance(surface, Sphere):
        node.set_object(mg.Sphere(surface.radius), _material(SURFACE_COLOR, SURFACE_OPACITY))
        node.set_transform(tf.translation_matrix(surface.center))
    elif isinstance(surface, Cylinder):
        along = (points - surface.center) @ surface.axis
        lo, hi = along.min() - 0.1 * size, along.max()  # the top face at the path: the curve on its rim
        # meshcat's cylinder is along its y-axis
        rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), surface.axis).toRotationMatrix()
        node.set_object(mg.Cylinder(hi - lo, surface.radius), _material(SURFACE_COLOR, SURFACE_OPACITY))
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = surface.center + surface.axis * (lo + hi) / 2
        node.set_transform(pose)


def _arrow(vis, length: float, radius: float) -> None:
    """A unit arrow from the node's origin along -y; the node is scaled along y by the force.

    At the contact point with y along the outward normal n, it is the force the
    tool applies to the surface, drawn into the (translucent) surface: along the
    tool's axis, outside, the tool would hide it.
    """
    import meshcat.geometry as mg
    import meshcat.transformations as tf
    from pinocchio.visualize.meshcat_visualizer import Cone

    head = 0.25
    node = vis["scene/force"]
    node["shaft"].set_object(mg.Cylinder(1.0 - head, radius / length), _material(FORCE_COLOR))
    node["shaft"].set_transform(tf.translation_matrix([0.0, -(1.0 - head) / 2, 0.0]))
    node["head"].set_object(Cone(head, 2.5 * radius / length), _material(FORCE_COLOR))
    # three.js's cone points along +y: turned over, its tip at y = -1
    node["head"].set_transform(tf.translation_matrix([0.0, -1.0 + head / 2, 0.0]) @ tf.rotation_matrix(np.pi, [1, 0, 0]))


def _as_triangles(visual: pin.GeometryModel) -> pin.GeometryModel:
    """The geometry with meshes sent as the triangles coal loaded, not as their files.

    meshcat's bundled Collada loader misplaces Z-up .dae meshes (example-robot-data's
    UR5 and Panda); the triangles coal read from the same files (through assimp) are
    placed right, and are a third of the size.
    """
    import coal

    out = pin.GeometryModel()
    for obj in visual.geometryObjects:
        obj = obj.copy()
        if isinstance(obj.geometry, coal.BVHModelBase):
            obj.meshPath = ""  # pinocchio's MeshcatVisualizer then draws obj.geometry's triangles
        out.addGeometryObject(obj)
    return out


def _robot_view(vis, robot: Robot, visual: pin.GeometryModel, name: str, opacity: float | None):
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(robot.model, pin.GeometryModel(), _as_triangles(visual))
    viz.initViewer(viewer=vis)
    color = None
    if opacity is not None:
        color = [((SIMULATED_COLOR >> k) & 255) / 255 for k in (16, 8, 0)] + [opacity]
    viz.loadViewerModel(rootNodeName=name, visual_color=color)
    return viz


def _animate_robot(viz, animation, vis, times: np.ndarray, q: np.ndarray) -> None:
    """Key the robot's link poses at each time (Pinocchio's display() into meshcat's animation)."""
    viewer = viz.viewer
    try:
        for t, qk in zip(times, q):
            with animation.at_frame(vis, float(t)) as frame:
                viz.viewer = frame
                viz.display(qk)
    finally:
        viz.viewer = viewer


def scene_commands(plan: Plan, simulation: SimulatedRun | None = None) -> tuple[list[bytes], float]:
    """The scene as meshcat commands (msgpack, in order) and the largest normal force drawn."""
    _meshcat()
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    robot = plan.joint_path.robot
    cartesian = plan.joint_path.cartesian
    times = _frame_times(plan.tf)
    planned = plan_at(plan, times)
    dense = plan_at(plan, np.linspace(0.0, plan.tf, 20 * times.size))
    tool = np.array([robot.frame_position(q) for q in dense["q"]])
    path_points = [seg(np.linspace(seg.s_start, seg.s_end, 200), 0) for seg in cartesian.segments]
    joints = [_joint_positions(robot, q) for q in planned["q"][:: max(1, times.size // 10)]]
    everything = np.vstack(path_points + joints + [tool, np.zeros((1, 3))])
    center = (everything.min(axis=0) + everything.max(axis=0)) / 2
    size = float(np.ptp(everything, axis=0).max())

    vis = _visualizer()
    visual = robot.visual_model or _example_robot_data_visuals(robot)
    if visual is None:
        visual = simple_shapes(robot, np.vstack([planned["q"]] + ([simulation.q] if simulation else [])), size)
    viz = _robot_view(vis, robot, visual, "robot", None)
    viz.display(planned["q"][0])
    ghost = None
    if simulation is not None:
        ghost = _robot_view(vis, robot, visual, "simulated", 0.4)
        ghost.display(planned["q"][0])

    for k, (points, surface) in enumerate(zip(path_points, cartesian.surfaces)):
        vis[f"scene/path/{k}"].set_object(_line(points, CONTACT_COLOR if surface is not None else FREE_COLOR, 4.0))
        if surface is not None:
            _surface(vis, str(k), surface, points, size)
    vis["scene/trace/planned"].set_object(_line(tool, TRACE_COLOR, 2.0))
    if simulation is not None:
        vis["scene/trace/simulated"].set_object(_line(simulation.p, SIMULATED_COLOR, 2.0))
    import meshcat.geometry as mg

    marker = 0.015 * size
    for name, (a, b) in (("entry", (0, 0)), ("exit", (1, -1))):
        for k, (s_in, s_out) in enumerate(cartesian.contact_intervals):
            s = s_in if name == "entry" else s_out
            p = cartesian.evaluate([s], 0, "right" if name == "entry" else "left")[0]
            vis[f"scene/{name}/{k}"].set_object(mg.Sphere(marker), _material(0x2CA02C if name == "entry" else 0x8C564B))
            vis[f"scene/{name}/{k}"].set_transform(tf.translation_matrix(p))

    # the force: an arrow from the contact point into the surface, |arrow| ~ f_n
    force = planned["normal_force"]
    f_max = float(np.abs(force).max())
    _arrow(vis, 1.0, 0.008 * size)
    animation = Animation(default_framerate=1)  # keyframe "frames" are seconds
    frame_s = planned["s"]
    for t, s, f, inside in zip(times, frame_s, force, planned["in_contact"]):
        with animation.at_frame(vis, float(t)) as frame:
            surface = cartesian.surface_at(float(s), "left" if t > 0 else "right") if inside else None
            length = ARROW_FRACTION * size * f / f_max if (surface is not None and f_max > 0) else 1e-6
            p = cartesian.evaluate([s], 0, "left")[0]
            n = surface.normal(p) if surface is not None else np.array([0.0, 0.0, 1.0])
            pose = np.eye(4)
            pose[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), n).toRotationMatrix()
            pose[:3, 3] = p
            frame["scene/force"].set_transform(pose)
            frame["scene/force"].set_property("scale", "vector3", [1.0, float(length), 1.0])
    _animate_robot(viz, animation, vis, times, planned["q"])
    if ghost is not None:
        q_sim = np.column_stack([np.interp(times, simulation.t, qj) for qj in simulation.q.T])
        _animate_robot(ghost, animation, vis, times, q_sim)
    vis.set_animation(animation, play=True, repetitions=LOOPS)  # plays on opening, over and over until paused

    # camera: looking at the scene's centre from the front right, above
    offset = 1.7 * max(size, 0.3) * np.array([1.0, -1.1, 0.7]) / np.linalg.norm([1.0, -1.1, 0.7])
    vis["/Cameras/default"].set_transform(tf.translation_matrix(center))
    vis["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    return vis.window.commands, f_max


def animation_html(plan: Plan, simulation: SimulatedRun | None = None, title: str | None = None) -> str:
    """The page (HTML text) playing the plan, and the simulation over it if given."""
    meshcat = _meshcat()
    packed, f_max = scene_commands(plan, simulation)
    robot = plan.joint_path.robot
    bundle = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")
    commands = [base64.b64encode(c).decode("ascii") for c in packed]
    caption = title or f"{robot.name}: tf = {plan.tf:.4f} s"
    legend = (
        f"{html.escape(caption)}<br><span style='color:#1f77b4'>free path</span> · "
        "<span style='color:#d62728'>contact curve</span> · <span style='color:#2ca02c'>tool trace</span> · "
        f"<span style='color:#9467bd'>normal force (max {f_max:.3g} N)</span>"
        + (" · <span style='color:#ff7f0e'>simulated</span>" if simulation is not None else "")
    )
    return PAGE.format(
        title=html.escape(caption), bundle=bundle, commands=json.dumps(commands), legend=legend, tf=plan.tf
    )


def animate_plan(
    plan: Plan, path: Path | str, simulation: SimulatedRun | None = None, title: str | None = None
) -> Path:
    """Write the page playing the plan (and the simulation, translucent, over it) to ``path`` (``.html``)."""
    path = Path(path)
    output_suffix(path, PAGE_SUFFIXES, "animate_plan")  # a task file given for the page was replaced by it
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    check_writable(path, "animate_plan")  # a folder named page.html: said, not an IsADirectoryError
    write_text(path, animation_html(plan, simulation, title))  # whole or not at all
    return path


# The page: meshcat's bundle inlined, then the scene's commands decoded in order (no fetch(), no URL).
PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#legend {{ position: absolute; left: 8px; bottom: 8px; font: 12px sans-serif; background: rgba(255,255,255,0.8);
  padding: 4px 6px; border-radius: 3px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="legend">{legend}</div>
<script>
{bundle}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = {commands};
  for (var k = 0; k < commands.length; k++) {{
    var text = atob(commands[k]);
    var bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }}
  var TF = {tf};
  // #t=SECONDS: paused at that time; &robot=0: the scene without the robots
  function fromHash() {{
    var hash = new URLSearchParams(window.location.hash.slice(1));
    var robot = hash.get("robot") !== "0";
    ["robot", "simulated"].forEach(function (name) {{
      viewer.scene_tree.find(["meshcat", name]).set_property("visible", robot);
    }});
    if (hash.has("t")) {{
      var t = Math.max(0, Math.min(TF, parseFloat(hash.get("t"))));
      viewer.animator.pause();
      viewer.animator.seek(t);
      viewer.animator.display_progress(t);
    }}
    viewer.set_dirty();
  }}
  fromHash();
  window.addEventListener("hashchange", fromHash);
}})();
</script>
</body>
</html>
"""
