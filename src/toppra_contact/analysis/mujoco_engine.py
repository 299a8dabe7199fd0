r"""Compliant contact: a plan simulated in MuJoCo, an engine of its own (issue 18).

The rigid simulation (:mod:`.simulate`) holds the tool on the surface by the
constraint :math:`\phi = 0`; here the contact is MuJoCo's soft one and nothing
holds the tool but the torques: it may bounce, sink, slide off or never arrive.

Model (:func:`mujoco_model`):

- the robot from the task's URDF (its own or example-robot-data's), parsed by
  MuJoCo with its ``<visual>``, ``<collision>`` and ``<dynamics>`` removed (no
  meshes, no damping, armature or friction loss: the planner's model has none),
  static bodies kept, the joints the planner locked fixed where it locked them;
- a sphere of :data:`BALL_RADIUS` centred on the tool point, and each task surface
  as a geom moved by that radius (a plane lowered, a sphere or cylinder shrunk, a
  convex mesh's vertices moved in along their normals), so that the contact's
  distance is the tool point's distance to the task surface;
- one explicit contact pair per surface, ``solref`` :data:`SOLREF` and ``solimp``
  :data:`SOLIMP` (why these: the constants' comments); frictionless
  (condim 1), the contact's Coulomb friction applied beside it as a force at the
  tool point, :math:`-\mu f_n v_t / |v_t|` with :math:`f_n` MuJoCo's normal force
  and :math:`v_t` the tool point's sliding velocity at each step's start (the
  plan's direction at rest, as in :mod:`.simulate`), ``friction="coulomb"``; or
  MuJoCo's own friction cone (condim 3), ``friction="mujoco"``, whose soft
  friction pulls the normal force up at this stiffness and sliding speed (the
  UR5's wipe at μ = 0.2 chatters, docs/verification.md);
- the model error of a :class:`~.perturbation.Perturbation` in MuJoCo's own
  model: a payload as a point mass at the tool point, the mass scale on every
  body's mass and inertia, the approach error as each surface geom translated by
  :meth:`~.perturbation.Perturbation.offset` at the task's entry point onto it.

Integration (:func:`simulate_mujoco`): RK4 with steps of at most ``max_step``,
and shorter where the controller's fastest mode needs them (the rigid engine's
rule, :func:`.simulate.steps_per_interval`), an integer number of them in each
interval of the plan's time grid, so no step straddles a gridpoint, where the
torque jumps (switching points, breakpoints). A state MuJoCo finds diverged is a
:class:`~toppra_contact.exceptions.SolverError` (MuJoCo would reset it and go on).
Each step holds the torque :math:`T_{ff}` of the plan at the step's midpoint,
evaluated exactly in its own interval (:meth:`ContourPlan.states`), plus the PD
of the perturbation on the state at the step's start and the plan's state at
that time, as a controller at 1 / ``max_step`` Hz would.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from os.path import join
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..constraints.forces import law_values
from ..exceptions import SimulationDiverged, SolverError
from ..geometry.mesh import MeshSurface
from ..geometry.surfaces import Cylinder, Plane, Sphere
from ..planning.trajectory import ContourPlan
from ..robot.dynamics import contact_directions
from ..robot.model import Robot
from .simulate import FORCE_ERROR_FLOOR, steps_per_interval
from .controller import Controller, resolve_controller
from .perturbation import Perturbation, Placement
from .reference import control_reference
from .tracking import tracking_figures

if TYPE_CHECKING:  # mujoco is an optional extra: imported where it is used
    import mujoco

    from ..task import Task

#: m, the tool's sphere: small against the surfaces' radii, large against the penetration (µm).
BALL_RADIUS = 0.005
#: MuJoCo's contact time constant (s) and damping ratio: a spring-damper of 1 / 0.5 ms = 2000 rad/s, critically
#: damped (about 1 um of penetration at 10 N on the arms), resolved by RK4 steps of 1e-4 s. Its lag behind a
#: force ramp grows with the time constant: at 1 ms the Franka ball's ramp was 1.1 % behind (docs/verification.md).
SOLREF = (0.0005, 1.0)
#: MuJoCo's impedance (d0, d_width, width in m, midpoint, power), constant. MuJoCo's contact acceleration is
#: J q'' alone (no J' q' term, no curvature of the surfaces), so a tool that slides along a surface the way the
#: plan says looks to it as if it were accelerating into it, and the solver holds the share d of that: a force
#: bias of the order of d / (1 - d) m_eff |n . J q''|, below which no force can be held (the contact opens).
#: At d = 0.3 that was about 2 N on the Franka ball (its force ramps lost the contact below it); at 0.02 it is,
#: by that estimate, some 0.1 to 0.2 N. The stiffness is solref's whatever d (docs/verification.md, "The model").
SOLIMP = (0.02, 0.02, 0.001, 0.5, 2.0)
#: s, the largest RK4 step.
MAX_STEP = 1e-4
#: s after each touch-down before the force is compared with the plan.
SETTLE = 0.010
#: |f - f_plan| within this fraction of the piece's largest request counts as settled (the settling time reported).
SETTLED = 0.01
#: Half-length (m) of a cylinder surface's geom: the task's cylinders are infinite.
CYLINDER_HALF_LENGTH = 10.0
#: How friction acts: Coulomb's law at the tool point on MuJoCo's normal force, or MuJoCo's own cone (condim 3).
FRICTION_MODELS = ("coulomb", "mujoco")
#: m/s: below this sliding speed the tool is at rest and friction takes the plan's direction (as the rigid simulation).
REST_SPEED = 1e-4
#: Torsional and rolling friction of a condim-3 pair (unused: condim 3 is sliding friction only).
_SPIN_ROLL = (0.005, 0.0001, 0.0001)


def _mujoco():
    """The ``mujoco`` module, or a SolverError saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise SolverError(
            "the MuJoCo engine needs the mujoco package, an optional extra: pip install -e \".[mujoco]\" "
            "(or pip install mujoco), or use the rigid engine"
        ) from None
    return mujoco


def urdf_file(task: Task) -> Path:
    """The task's URDF: its own, or the file example-robot-data's path helpers find."""
    if task.urdf is not None:
        return Path(task.urdf)
    from example_robot_data import robots_loader
    from example_robot_data.utils import getModelPath

    loader = robots_loader.ROBOTS[task.example_robot_data]
    if not loader.urdf_filename or loader.sdf_filename:
        raise SolverError(
            f"example-robot-data's '{task.example_robot_data}' has no plain URDF for MuJoCo to read: "
            "give the robot as [robot] urdf"
        )
    urdf = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return Path(join(loader.model_path or getModelPath(urdf), urdf))


def locked_values(task: Task, robot: Robot) -> dict[str, float]:
    """The positions of the joints the planner locked, from the full model's reference posture."""
    if not robot.locked_joints:
        return {}
    from example_robot_data import robots_loader
    from example_robot_data.utils import getModelPath, readParamsFromSrdf

    full = pin.buildModelFromUrdf(str(urdf_file(task)))
    reference = pin.neutral(full)
    if task.example_robot_data is not None:
        loader = robots_loader.ROBOTS[task.example_robot_data]
        if loader.srdf_filename:
            urdf = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
            srdf = join(loader.model_path or getModelPath(urdf), loader.path, loader.srdf_subpath, loader.srdf_filename)
            reference = readParamsFromSrdf(full, srdf, False, loader.has_rotor_parameters, loader.ref_posture)
    return {name: float(reference[full.idx_qs[full.getJointId(name)]]) for name in robot.locked_joints}


def stripped_urdf(path: Path, locked: dict[str, float]) -> str:
    """The URDF without visuals, collisions and joint dynamics, locked joints fixed at their value."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:  # Pinocchio's parser is lenient (a "--" in a comment), MuJoCo's reader not
        raise SolverError(f"{path}: not well-formed XML for MuJoCo ({error}): fix the file there") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in root.iter("joint"):
        for tag in ("dynamics", "mimic", "safety_controller", "calibration"):
            for element in joint.findall(tag):
                joint.remove(element)
        name = joint.get("name")
        if name in locked:
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
            xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
            rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
            axis_tag = joint.find("axis")
            axis = np.array([float(x) for x in (axis_tag.get("xyz") if axis_tag is not None else "1 0 0").split()])
            rotation = pin.rpy.rpyToMatrix(*rpy)
            if joint.get("type") == "prismatic":
                xyz = xyz + rotation @ axis * locked[name]
            else:  # revolute: turn the child frame by the locked angle
                rotation = rotation @ pin.exp3(axis * locked[name])
                rpy = pin.rpy.matrixToRpy(rotation)
            origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
            origin.set("rpy", " ".join(repr(float(x)) for x in rpy))
            joint.set("type", "fixed")
            for tag in ("axis", "limit"):
                for element in joint.findall(tag):
                    joint.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true", inertiafromgeom="false")
    return ET.tostring(root, encoding="unicode")


def _quaternion_z_to(direction: np.ndarray) -> np.ndarray:
    """A unit quaternion (w, x, y, z) turning +z onto ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    n = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    axis = np.cross(z, n)
    if np.linalg.norm(axis) < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if n[2] > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    quaternion = pin.Quaternion(pin.exp3(axis / np.linalg.norm(axis) * np.arccos(np.clip(n @ z, -1.0, 1.0))))
    return np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z])


@dataclass(frozen=True)
class ContactGeom:
    """A task surface as MuJoCo sees it: the surface, its pair's Coulomb coefficient, where the part really is."""

    surface: Any
    friction: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    placement: Placement | None = None

    def place(self, p: np.ndarray) -> np.ndarray:
        """A point of the part (or (N, 3)) where the part really is: its placement, else the offset."""
        if self.placement is not None:
            return self.placement.apply(p)
        return np.asarray(p, dtype=float) + self.offset

    @property
    def rotation(self) -> np.ndarray:
        return np.eye(3) if self.placement is None else self.placement.rotation


def contact_geoms(
    task: Task, perturbation: Perturbation = Perturbation(), tangents: list[np.ndarray] | None = None,
) -> list[ContactGeom]:
    """One :class:`ContactGeom` per distinct surface of the task's contact segments, in order.

    Each is placed by ``perturbation.placement`` at the task's entry point onto it (its first),
    ``tangents`` the path's tangent at each contact segment's entry (needed for a tilt). Two
    segments on one surface share its geom and pair, so they must share its μ too; the
    perturbation's ``friction`` replaces every μ.
    """
    geoms: dict[int, ContactGeom] = {}
    for k, contact in enumerate(task.contacts):
        key = id(contact.surface)
        if key in geoms:
            if geoms[key].friction != contact.friction and perturbation.friction is None:
                raise SolverError(
                    f"contact segments on one surface with different friction ({geoms[key].friction:g} and "
                    f"{contact.friction:g}, segment {k + 1}): MuJoCo's pair has one μ; give each its own surface"
                )
            continue
        mu = float(contact.friction if perturbation.friction is None else perturbation.friction)
        placement = perturbation.placement(contact.surface, contact.entry, None if tangents is None else tangents[k])
        geoms[key] = ContactGeom(contact.surface, mu, placement.offset, placement)
    return list(geoms.values())


def _add_surface(spec: mujoco.MjSpec, name: str, geom: ContactGeom) -> None:
    """``geom``'s surface as a world geom, moved in by :data:`BALL_RADIUS` and by its offset."""
    mujoco = _mujoco()
    surface, turn = geom.surface, geom.rotation
    kind = type(surface).__name__
    common = {"name": name, "contype": 0, "conaffinity": 0}
    if isinstance(surface, Plane):
        n = turn @ surface.normal_vector
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0],
                                pos=geom.place(surface.point) - BALL_RADIUS * n, quat=_quaternion_z_to(n), **common)
    elif isinstance(surface, Sphere) and not surface.inside:
        _check_radius(surface.radius, "sphere")
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[surface.radius - BALL_RADIUS, 0.0, 0.0],
                                pos=geom.place(surface.center), **common)
    elif isinstance(surface, Cylinder):
        _check_radius(surface.radius, "cylinder")
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                size=[surface.radius - BALL_RADIUS, CYLINDER_HALF_LENGTH, 0.0],
                                pos=geom.place(surface.center), quat=_quaternion_z_to(turn @ surface.axis), **common)
    elif isinstance(surface, MeshSurface):
        mesh = surface.mesh
        if not mesh.is_convex:
            raise SolverError(
                "the mesh surface is not convex: MuJoCo collides a mesh by its convex hull, so the tool would "
                "press on the hull, not on the part; use the rigid engine, or split the part into convex meshes"
            )
        vertices = geom.place(_eroded(mesh, BALL_RADIUS))
        spec.add_mesh(name=name + "_mesh", uservert=vertices.ravel().tolist(), userface=[])  # MuJoCo takes the hull
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name + "_mesh", **common)
    else:
        what = "a sphere with inside = true (a bowl)" if isinstance(surface, Sphere) else f"a {kind} surface"
        raise SolverError(
            f"the MuJoCo engine does not model {what}: it has geoms for planes, spheres (outside), cylinders "
            "and convex meshes; give the surface as one of those, or use the rigid engine"
        )


def _eroded(mesh, depth: float) -> np.ndarray:
    """The vertices of a convex mesh's inner parallel body at ``depth``: every facet's plane moved in by it.

    Exact for a convex polytope (moving the vertices along their normals is not: at an edge
    between facets at 90 degrees it moves them 0.7 of the depth).
    """
    from scipy.spatial import HalfspaceIntersection

    normals = mesh.face_normals
    offsets = np.einsum("ij,ij->i", normals, mesh.vertices[mesh.faces[:, 0]]) - depth
    inside = mesh.centroid
    if not np.all(normals @ inside < offsets):
        raise SolverError(f"the mesh part is thinner than the tool's ball ({2 * depth:g} m): use the rigid engine")
    return HalfspaceIntersection(np.column_stack([normals, -offsets]), inside).intersections


def _check_friction(friction: str) -> None:
    if friction not in FRICTION_MODELS:
        raise SolverError(f"friction must be one of {', '.join(FRICTION_MODELS)}, got {friction!r}")


def _check_radius(radius: float, kind: str) -> None:
    if radius <= 2.0 * BALL_RADIUS:
        raise SolverError(
            f"the {kind}'s radius {radius:g} m is not large against the tool's ball of {BALL_RADIUS:g} m "
            "that MuJoCo presses on it: use the rigid engine"
        )


def mujoco_model(
    task: Task, robot: Robot, geoms: list[ContactGeom] | None = None, perturbation: Perturbation = Perturbation(),
    friction: str = "coulomb",
) -> mujoco.MjModel:
    """MuJoCo's model of the robot from its URDF, with the tool's ball in contact with ``geoms``.

    ``geoms`` defaults to the task's surfaces unmoved (:func:`contact_geoms`). The
    perturbation's payload and mass scale go into the model; its approach error is
    in ``geoms``. The pairs are frictionless but with ``friction="mujoco"``
    (condim 3 where μ > 0). Built as an MjSpec, not through a saved MJCF file, whose numbers
    are rounded to a few digits.
    """
    mujoco = _mujoco()
    _check_friction(friction)
    geoms = contact_geoms(task) if geoms is None else geoms
    spec = mujoco.MjSpec.from_string(stripped_urdf(urdf_file(task), locked_values(task, robot)))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = MAX_STEP
    spec.option.gravity = [0.0, 0.0, -9.81]
    tool = spec.body(task.frame)
    if tool is None:
        raise SolverError(
            f"the contact frame '{task.frame}' is not a link of the URDF, so MuJoCo has no body for it: "
            "set [robot] frame to a link (with tool_offset for the point)"
        )
    offset = robot.tool_offset
    tool.add_geom(name="tool_ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS, 0.0, 0.0], pos=offset,
                  contype=0, conaffinity=0, mass=0.0)
    tool.add_site(name="tool_point", pos=offset, size=[0.001, 0.0, 0.0])
    if perturbation.payload > 0.0:  # a point mass (its inertia about itself a rounding's worth)
        tool.add_body(name="payload", pos=offset, ipos=[0.0, 0.0, 0.0], mass=perturbation.payload,
                      inertia=[1e-12] * 3, explicitinertial=True)
    for k, geom in enumerate(geoms):
        name = f"surface_{k}"
        _add_surface(spec, name, geom)
        condim = 3 if geom.friction > 0.0 and friction == "mujoco" else 1
        spec.add_pair(geomname1="tool_ball", geomname2=name, condim=condim,
                      friction=[geom.friction, geom.friction, *_SPIN_ROLL],
                      solref=list(SOLREF), solimp=list(SOLIMP))
    try:
        model = spec.compile()
    except ValueError as exc:  # MuJoCo's compiler names the element; say what to do
        why = " ".join(str(exc).split())
        raise SolverError(
            f"MuJoCo cannot compile the robot of {urdf_file(task).name}: {why}; MuJoCo needs a positive mass and "
            "inertia on every moving link (Pinocchio does not): give them in the URDF, or use the rigid engine"
        ) from None
    if perturbation.mass_scale != 1.0:
        scaled = np.array([model.body(b).name != "payload" for b in range(model.nbody)])
        model.body_mass[scaled] *= perturbation.mass_scale
        model.body_inertia[scaled] *= perturbation.mass_scale
        mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def joint_addresses(model: mujoco.MjModel, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's qpos and dof addresses of the joints ``names`` (the planner's order)."""
    qpos = np.array([model.joint(name).qposadr[0] for name in names])
    dof = np.array([model.joint(name).dofadr[0] for name in names])
    return qpos, dof


def inverse_dynamics_error(
    model: mujoco.MjModel, names: list[str], q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
    tau: np.ndarray, contact_force: np.ndarray, limit: np.ndarray,
) -> float:
    r"""max |T - (mj_inverse - J^T F)| / limit over the samples: MuJoCo's dynamics against the plan's.

    ``contact_force`` (N, 3) is the surface's force on the tool, :math:`(n - \mu t) f_n`
    (0 off contact); J is MuJoCo's Jacobian of the tool point's site; contacts off.
    """
    mujoco = _mujoco()
    data = mujoco.MjData(model)
    qpos, dof = joint_addresses(model, names)
    saved = model.opt.disableflags
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    site = model.site("tool_point").id
    jacp = np.zeros((3, model.nv))
    worst = 0.0
    try:
        for k in range(q.shape[0]):
            data.qpos[qpos], data.qvel[dof], data.qacc[dof] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(model, data)
            mujoco.mj_jacSite(model, data, jacp, None, site)
            mine = data.qfrc_inverse[dof] - jacp[:, dof].T @ contact_force[k]
            worst = max(worst, float(np.max(np.abs(mine - tau[k]) / limit)))
    finally:
        model.opt.disableflags = saved
    return worst


def _plan_inverse_dynamics(model: mujoco.MjModel, names: list[str], plan: ContourPlan, inner: int = 3) -> float:
    """:func:`inverse_dynamics_error` on the plan's dense samples (gridpoints as right-hand limits, ``inner`` inside)."""
    n = plan.gridpoints.size - 1
    fraction = np.append(np.tile(np.arange(inner + 1) / (inner + 1), n), 1.0)
    interval = np.append(np.repeat(np.arange(n), inner + 1), n - 1)
    x = plan.states(interval, fraction, rates=False)
    cartesian = plan.joint_path.cartesian
    force = np.zeros((x["s"].size, 3))
    for side, mask in (("right", fraction == 0.0), ("left", fraction > 0.0)):
        _, _, mu = law_values(cartesian, plan.laws, x["s"][mask], side)
        force[mask] = contact_directions(cartesian, x["s"][mask], side, mu) * x["normal_force"][mask, None]
    return inverse_dynamics_error(model, names, x["q"], x["qd"], x["qdd"], x["tau"], force, plan.torque_limit[:, 1])


@dataclass
class MujocoSimulation:
    """The motion in MuJoCo at t = 0 and at the end of every step, beside the plan's.

    Attributes:
        t, q, v: Time (s), joint positions and velocities.
        tool, tool_planned: The tool point in MuJoCo and the planned P(s(t)) (m).
        tool_velocity: The tool point's velocity (m/s).
        force: MuJoCo's normal contact force (N), summed over the contacts.
        distance: The smallest contact distance (m; negative is penetration, inf without contact).
        normal: The first contact's unit normal, into the surface (0 without contact).
        requested_force: The plan's normal force (N; 0 on free pieces).
        in_contact: Whether the plan is on a contact piece.
        q_planned: The plan's joint positions.
        inverse_dynamics: max |T_plan - (mj_inverse - J^T (n - mu t) f)| / limit on the plan's dense samples.
        settle: s after each touch-down before the force is compared.
        engine: MuJoCo's settings; perturbation: the run's model error.
        torque: The joint torque applied over each step (feed-forward and feedback), (N, nv).
        planned_normal: The plan's unit normal at the planned point (:mod:`.reference`), (N, 3).
        torque_limit: The robot's real torque limits (nv, 2): the plan's, or theirs before its margin.
        controller, controller_events: The controller's settings and what it decided (:mod:`.controller`).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tool: np.ndarray
    tool_planned: np.ndarray
    tool_velocity: np.ndarray
    force: np.ndarray
    distance: np.ndarray
    normal: np.ndarray
    requested_force: np.ndarray
    in_contact: np.ndarray
    q_planned: np.ndarray
    inverse_dynamics: float
    settle: float
    engine: dict[str, Any]
    perturbation: Perturbation
    torque: np.ndarray | None = None
    planned_normal: np.ndarray | None = None
    torque_limit: np.ndarray | None = None
    controller: dict[str, Any] = field(default_factory=dict)
    controller_events: list[dict[str, Any]] = field(default_factory=list)

    def windows(self) -> list[dict[str, Any]]:
        """Each planned contact piece: its step indices and its touch-down.

        The touch-down is the first force > 0 once the tool is free (force 0) after the
        previous piece: early for a surface met early, late for one met late, the first
        of the bounces; the planned entry itself if the tool never left the surface
        since the previous piece.
        """
        flags = np.concatenate([[False], self.in_contact, [False]]).astype(int)
        starts = np.flatnonzero(np.diff(flags) == 1)
        ends = np.flatnonzero(np.diff(flags) == -1)  # one past the last
        out, since = [], 0
        for a, b in zip(starts, ends):
            free = since + np.flatnonzero(self.force[since:a] <= 0.0)  # the previous contact's end, if it did
            if free.size == 0:  # in contact all along since the last piece
                touch = int(a)
            else:
                touching = free[0] + np.flatnonzero(self.force[free[0] : b] > 0.0)
                touch = int(touching[0]) if touching.size else None
            out.append({"first": int(a), "end": int(b), "touch": touch})
            since = b
        return out

    def report(self) -> dict[str, Any]:
        """The comparison with the plan as plain JSON-able values (lengths in m, forces in N).

        The force is compared from ``settle`` after each touch-down to the planned exit:
        relative to the plan's force where it is > 0 (``contact_force_error_measure``
        "relative"; to a tenth of the largest request where the request is smaller, as
        the rigid report), in N where the plan asks for none ("N"); the contact is lost where
        the force is 0 in those windows (the tool left the surface); ``contact_missed_at``
        is the planned entry of the first piece the tool never touches down on.
        ``contact_force_error_N`` is the same largest error in N. Per contact piece (``touchdowns``):
        ``force_overshoot``, the largest f - f_plan in the first ``settle`` after
        touch-down, and ``settling_time``, after which |f - f_plan| stays within 1 %,
        both relative to the piece's largest request.
        The touch-down speed is the tool point's normal speed at the last state before
        the first contact (MuJoCo's stiff contact brakes it within the step that touches).
        """
        entries, compared, lost_at, missed = [], [], [], []
        # relative to the request, or to a tenth of the largest where it is smaller (a ramp's ends), as the rigid report
        floor = FORCE_ERROR_FLOOR * float(self.requested_force.max(initial=0.0))
        for w in self.windows():
            a, b, touch = w["first"], w["end"], w["touch"]
            entry = {"t_planned": float(self.t[a - 1] if a > 0 else self.t[a]), "t_touch": None,
                     "touchdown_speed": None, "force_overshoot": None, "settling_time": None}
            entries.append(entry)
            if touch is None:
                missed.append(entry["t_planned"])
                continue
            t0 = float(self.t[touch])
            entry["t_touch"] = t0
            # the arrival speed: the state before the first contact's (within that step the stiff contact brakes)
            entry["touchdown_speed"] = abs(float(self.tool_velocity[max(touch - 1, 0)] @ self.normal[touch]))
            inside = np.arange(max(a, touch), b)
            f, f_plan = self.force[inside], self.requested_force[inside]
            pushing = f_plan > 0.0
            largest = float(f_plan.max(initial=0.0))  # the piece's: a ramp's first steps ask for nearly nothing
            early = self.t[inside] < t0 + self.settle
            if (pushing & early).any():
                entry["force_overshoot"] = float(np.max((f - f_plan)[pushing & early]) / largest)
            off = np.flatnonzero(pushing & (np.abs(f - f_plan) > SETTLED * largest))
            entry["settling_time"] = float(self.t[inside[off[-1]]] - t0) if off.size else 0.0
            window = inside[~early]
            compared.append(window)
            gone = window[(self.force[window] <= 0.0) & (self.requested_force[window] > 0.0)]
            if gone.size:
                lost_at.append(float(self.t[gone[0]]))
        window = np.concatenate(compared) if compared else np.zeros(0, dtype=int)
        f, f_plan = self.force[window], self.requested_force[window]
        pushing = f_plan > 0.0
        if pushing.any():
            error = float(np.max(np.abs(f - f_plan)[pushing] / np.maximum(f_plan[pushing], floor)))
            measure = "relative"
        else:
            error, measure = (float(np.max(np.abs(f - f_plan))) if f.size else 0.0), "N"
        touched = [i for w in self.windows() if (i := w["touch"]) is not None]
        contact = np.concatenate([np.arange(w["touch"], w["end"]) for w in self.windows() if w["touch"] is not None]
                                 or [np.zeros(0, dtype=int)])
        speeds = [e["touchdown_speed"] for e in entries if e["touchdown_speed"] is not None]
        return {
            "max_path_deviation": float(np.linalg.norm(self.tool - self.tool_planned, axis=1).max()),
            "max_joint_deviation": float(np.abs(self.q - self.q_planned).max()),
            "contact_force_error": error,
            "contact_force_error_measure": measure,
            "contact_force_error_N": float(np.max(np.abs(f - f_plan), initial=0.0)),
            "min_normal_force": float(self.force[window].min()) if window.size else 0.0,
            "max_normal_force": float(self.force[contact].max()) if contact.size else 0.0,
            "contact_lost": bool(lost_at),
            "contact_lost_at": min(lost_at) if lost_at else None,
            "max_penetration": float(max(0.0, -self.distance.min())),
            "touchdown_speed": max(speeds, default=0.0),
            "contact_missed_at": missed[0] if missed else None,
            "t_touch": float(self.t[touched[0]]) if touched else None,
            "touchdowns": entries,
            "inverse_dynamics": self.inverse_dynamics,
            "settle": self.settle,
            "engine": dict(self.engine),
            "perturbation": dataclasses.asdict(self.perturbation),
            **tracking_figures(self.t, self.tool, self.tool_planned, self.planned_normal, self.in_contact,
                               self.force, self.requested_force, self.torque, self.torque_limit),
            "controller": {**self.controller, "events": self.controller_events},
        }


def simulate_mujoco(
    task: Task,
    plan: ContourPlan,
    perturbation: Perturbation = Perturbation(),
    settle: float = SETTLE,
    max_step: float = MAX_STEP,
    friction: str = "coulomb",
    controller: Controller | None = None,
    until: float | None = None,
    refine: int = 1,
) -> MujocoSimulation:
    """Simulate ``plan`` (made for ``task``) in MuJoCo with a controller and the perturbation's model error.

    See the module docstring. The inverse dynamics reported are those of the
    unperturbed model: whether MuJoCo and the planner agree on the robot.
    ``friction``: :data:`FRICTION_MODELS` (the module docstring). ``controller``
    (:mod:`.controller`): the feedback beside the plan's torques, by default the
    perturbation's joint PD. ``until``: only the steps that start before this time (s). ``refine``: every
    interval takes that many times the steps the rules give it (``verify``'s check of its own steps).
    """
    mujoco = _mujoco()
    _check_friction(friction)
    if not (np.isfinite(max_step) and max_step > 0.0):
        raise SolverError(f"max_step must be a positive time in s, got {max_step}")
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 1:
        raise SolverError(f"refine must be a whole number >= 1, got {refine!r}")
    if not (np.isfinite(settle) and settle >= 0.0):
        raise SolverError(f"settle must be a time >= 0 in s, got {settle}")
    run = _MujocoRun(mujoco, task, plan, perturbation, friction, controller)
    run.refine = int(refine)
    run.schedule(max_step, until)
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)  # MuJoCo's own line for a diverged state: check_state says it
    try:
        run.integrate()
    finally:
        mujoco.set_mju_user_warning(previous)
    return run.simulation(settle, max_step)


class _MujocoRun:
    """One run of :func:`simulate_mujoco`, in its steps: the models, the schedule of steps with the
    controller's reference, the integration with each state recorded, the :class:`MujocoSimulation`."""

    def __init__(
        self, mujoco: Any, task: Task, plan: ContourPlan, perturbation: Perturbation, friction: str,
        controller: Controller | None,
    ) -> None:
        self.mujoco, self.plan, self.perturbation, self.friction = mujoco, plan, perturbation, friction
        self.robot = robot = plan.joint_path.robot
        self.names = names = [str(robot.model.names[j]) for j in range(1, robot.model.njoints)]
        nominal = mujoco_model(task, robot, friction=friction)
        self.inverse = _plan_inverse_dynamics(nominal, names, plan)
        self.controller = resolve_controller(controller, perturbation).resolved(robot)
        self.geoms = geoms = contact_geoms(task, perturbation, _entry_tangents(plan))
        moved = perturbation.model_error or perturbation.moves_parts or perturbation.friction is not None
        self.model = model = mujoco_model(task, robot, geoms, perturbation, friction) if moved else nominal
        self.data = mujoco.MjData(model)
        self.qpos, self.dof = joint_addresses(model, names)
        self.site = model.site("tool_point").id
        self.coulomb = friction == "coulomb"
        self.mu = {model.geom(f"surface_{k}").id: g.friction for k, g in enumerate(geoms)}
        self.ball = model.geom("tool_ball").id
        self.refine = 1

    def schedule(self, max_step: float, until: float | None) -> None:
        """The steps, the controller's reference at them, the plan at their ends, the arrays to record in."""
        self.max_step = max_step  # the engine's settings, for a report or a diverged run's record
        plan, robot = self.plan, self.robot
        # the steps: an integer number in each interval of the plan's time grid, none straddling a gridpoint
        n = plan.gridpoints.size - 1
        span = np.diff(plan.t_grid)
        count = np.where(span > 0.0, np.ceil(span / max_step), 0).astype(int)
        # and more where the feedback's fastest mode needs them, by the rigid engine's rule (|lambda| h <= 0.5),
        # refused beyond its most steps an interval: the command is held over each step, and a joint PD of
        # 100 / 5 on the xArm7's light wrist (3.6e4 1/s) diverged at 1e-4 s steps (MuJoCo reset the state)
        law = self.controller.law(robot)
        first = plan.states(np.zeros(min(n, 1), dtype=int), np.zeros(min(n, 1)), rates=False)["q"]
        if n and (law.fastest_rate() > 0.0 or any(g.any() for g in law.joint_gains(first[0]))):
            q = plan.states(np.arange(n), np.zeros(n), rates=False)["q"]
            needed = steps_per_interval(self.perturbation.robot(robot), q, span, np.zeros(n, dtype=bool), 1, 0.0,
                                         law, self.controller)
            count = np.where(span > 0.0, np.maximum(count, needed), 0).astype(int)
        count = count * self.refine  # verify's check of its own steps: each interval's, not only max_step's
        interval = np.repeat(np.arange(n), count)
        m = np.concatenate([np.arange(c) for c in count])
        per = count[interval].astype(float)
        if until is not None:  # the steps that start before it
            keep = plan.t_grid[interval] + m / per * span[interval] < until
            interval, m, per = interval[keep], m[keep], per[keep]
        self.interval, self.m = interval, m
        # the plan in one pass (rates=False: no jerk, which nothing here reads): at each interval's start
        # (q' may jump there), each step's midpoint and end (a left-hand limit); a step's start is the
        # interval's start or the step before's end, the same sample
        steps = interval.size
        x = plan.states(
            np.concatenate([np.arange(n), interval, interval]),
            np.concatenate([np.zeros(n), (m + 0.5) / per, (m + 1.0) / per]),
            rates=False,
        )
        part = lambda index: {key: value[index] for key, value in x.items()}  # noqa: E731
        self.start = start = part(slice(0, n))
        middle_x = part(slice(n, n + steps))
        self.end = end = part(slice(n + steps, n + 2 * steps))
        step_start = part(np.where(m == 0, interval, n + steps + np.arange(steps) - 1))
        # the controller's reference at each step's start (where it reads the state), its feed-forward at the
        # step's midpoint, exact in its own interval: the plan's torque held over the step
        reference = control_reference(plan, interval, m / per, law.needs_tool, step_start)
        middle = control_reference(plan, interval, (m + 0.5) / per, law.needs_tool, middle_x)
        self.reference = dataclasses.replace(reference, tau=middle.tau, push=middle.push, force=middle.force)
        self.law = self.controller.law(robot, self.reference)
        self.h = span[interval] / per
        cartesian = plan.joint_path.cartesian
        self.planned_tool = cartesian.evaluate(end["s"], 0, "left")
        # the plan's direction of sliding at each state, for friction at rest
        heading = np.concatenate(
            [cartesian.evaluate(start["s"][:1], 1, "right"), cartesian.evaluate(end["s"], 1, "left")]
        )
        heading /= np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-300)
        self.heading = heading

        size, nq = interval.size + 1, len(self.names)
        self.t = np.concatenate([[0.0], end["t"]])
        self.q_out, self.v_out = np.empty((size, nq)), np.empty((size, nq))
        self.tool, self.velocity, self.normal = np.empty((size, 3)), np.empty((size, 3)), np.zeros((size, 3))
        self.force, self.distance = np.zeros(size), np.full(size, np.inf)
        self.applied = np.zeros((size, nq))
        self.jacp = np.zeros((3, self.model.nv))
        self.frame = np.zeros(6)
        self.rubbing = np.zeros(3)  # N, the Coulomb force on the tool point at the last state recorded

    def record(self, k: int) -> None:
        """State k: joints, the tool point and its velocity, the contacts' force, distance and normal,
        and the Coulomb force the next step applies."""
        mujoco, model, data, frame, velocity = self.mujoco, self.model, self.data, self.frame, self.velocity
        self.q_out[k], self.v_out[k] = data.qpos[self.qpos], data.qvel[self.dof]
        self.tool[k] = data.site_xpos[self.site]
        mujoco.mj_jacSite(model, data, self.jacp, None, self.site)
        velocity[k] = self.jacp @ data.qvel
        self.rubbing[:] = 0.0
        for c in range(data.ncon):
            mujoco.mj_contactForce(model, data, c, frame)
            self.force[k] += frame[0]
            self.distance[k] = min(self.distance[k], data.contact[c].dist)
            contact = data.contact[c]
            # MuJoCo orders a contact's geoms by type (a plane first), its normal pointing from geom1 to geom2
            into = 1.0 if contact.geom1 == self.ball else -1.0
            n_c = into * contact.frame[:3]  # into the surface
            if c == 0:
                self.normal[k] = n_c
            mu_c = self.mu.get(int(contact.geom2 if contact.geom1 == self.ball else contact.geom1), 0.0)
            if self.coulomb and mu_c > 0.0 and frame[0] > 0.0:
                slide = velocity[k] - (velocity[k] @ n_c) * n_c
                speed = np.linalg.norm(slide)
                if speed <= REST_SPEED:  # at rest: the direction the plan slides in
                    slide = self.heading[k] - (self.heading[k] @ n_c) * n_c
                    speed = np.linalg.norm(slide)
                if speed > 0.0:
                    self.rubbing[:] -= mu_c * frame[0] * slide / speed

    def integrate(self) -> None:
        """MuJoCo's steps from the plan's start, the controller's command held over each."""
        mujoco, model, data, qpos, dof = self.mujoco, self.model, self.data, self.qpos, self.dof
        law, reference, force, h = self.law, self.reference, self.force, self.h
        data.qpos[qpos], data.qvel[dof] = self.start["q"][0], self.start["qd"][0]
        mujoco.mj_forward(model, data)
        self.record(0)
        x = law.initial()
        last = self.interval.size - 1
        for k in range(self.interval.size):
            if self.m[k] == 0:
                model.opt.timestep = h[k]
            q_now, v_now = data.qpos[qpos].copy(), data.qvel[dof].copy()
            command = law.command(reference, k, q_now, v_now, x)
            push = command.push(force[k])  # the force measured at the step's start
            self.applied[k] = command.torque(force[k])
            data.qfrc_applied[dof] = self.applied[k]
            if self.rubbing.any():  # Coulomb friction, held over the step (jacp is the state's, from record)
                data.qfrc_applied[dof] += self.jacp[:, dof].T @ self.rubbing
            if law.size:  # the controller's own state, by Euler's method beside the step
                x = x + h[k] * law.rate(reference, k, q_now, v_now, x, float(force[k]), push)
            mujoco.mj_step(model, data)
            self.check_state(k)
            mujoco.mj_forward(model, data)  # the new state's own contacts and forces, with this step's torque
            self.record(k + 1)
            x = law.update(reference, min(k + 1, last), data.qpos[qpos].copy(), data.qvel[dof].copy(), x,
                           float(force[k + 1]))

    def check_state(self, k: int) -> None:
        """A :class:`SimulationDiverged` where MuJoCo found the state diverged in step k (NaN or huge): it resets
        the state to the model's rest and goes on, so the run would report a robot that jumped, not the plan's."""
        bad = [what for what, warning in (("position", self.mujoco.mjtWarning.mjWARN_BADQPOS),
                                          ("velocity", self.mujoco.mjtWarning.mjWARN_BADQVEL),
                                          ("acceleration", self.mujoco.mjtWarning.mjWARN_BADQACC))
               if self.data.warning[int(warning)].number > 0]
        if bad:
            t0 = self.plan.t_grid[self.interval[k]] + self.m[k] * self.h[k]
            raise SimulationDiverged(
                f"MuJoCo's simulation diverged in the step from t = {t0:.6g} s to {t0 + self.h[k]:.6g} s (a joint "
                f"{' and '.join(bad)} that is NaN or huge; MuJoCo would reset the robot and go on) with steps of "
                f"{self.h[k]:.3g} s: the steps are too long for the contact or the controller; take shorter ones "
                "(simulate_mujoco's max_step), smaller gains, or a finer grid (--gridpoints)",
                t0, f"a joint {' and '.join(bad)} NaN or huge", {"engine": self.engine(self.max_step)},
            )

    def engine(self, max_step: float) -> dict[str, Any]:
        """MuJoCo's settings of the run, as the report gives them."""
        mujoco, geoms, coulomb = self.mujoco, self.geoms, self.coulomb
        rubs = "Coulomb friction" if coulomb else "MuJoCo's friction cone"
        rubs = rubs if any(g.friction > 0 for g in geoms) else "frictionless"
        return {
            "description": (
                f"MuJoCo {mujoco.__version__}, a {BALL_RADIUS * 1e3:g} mm ball on a compliant contact (solref "
                f"{SOLREF[0]:g} s, {SOLREF[1]:g}; solimp {SOLIMP[0]:g}, {SOLIMP[1]:g}, {SOLIMP[2]:g} m), "
                f"{rubs}, RK4 steps of at most {max_step:.3g} s on the plan's grid"
            ),
            "name": "mujoco",
            "version": mujoco.__version__,
            "integrator": "RK4",
            "max_step": float(max_step),
            "step": float(self.h.max()),
            "refine": self.refine,
            "solref": list(SOLREF),
            "solimp": list(SOLIMP),
            "ball_radius": BALL_RADIUS,
            "friction": [g.friction for g in geoms],
            "friction_model": self.friction,
            "condim": [3 if g.friction > 0.0 and not coulomb else 1 for g in geoms],
        }

    def simulation(self, settle: float, max_step: float) -> MujocoSimulation:
        """The recorded states beside the plan's, as a :class:`MujocoSimulation`."""
        plan, start, end, reference, applied = self.plan, self.start, self.end, self.reference, self.applied
        applied[-1] = applied[-2] if applied.shape[0] > 1 else applied[-1]
        planned_normal = np.concatenate([reference.normal[:1], reference.normal[1:], reference.normal[-1:]]) \
            if self.interval.size else np.zeros((1, 3))
        contact = np.concatenate([[bool(start["in_contact"][0])], end["in_contact"]])
        requested = np.concatenate([[start["normal_force"][0]], end["normal_force"]]) * contact
        cartesian = plan.joint_path.cartesian
        return MujocoSimulation(
            self.t, self.q_out, self.v_out, self.tool,
            np.concatenate([cartesian.evaluate(start["s"][:1], 0, "right"), self.planned_tool]),
            self.velocity, self.force, self.distance, self.normal, requested, contact,
            np.concatenate([start["q"][:1], end["q"]]), self.inverse, float(settle), self.engine(max_step),
            self.perturbation, applied, planned_normal, plan.real_torque_limit, self.controller.describe(),
            self.law.events(),
        )


def _entry_tangents(plan: ContourPlan) -> list[np.ndarray]:
    """The path's unit tangent at each contact curve's first entry (in the task's contact order)."""
    cartesian = plan.joint_path.cartesian
    out: dict[int, np.ndarray] = {}
    pieces = [j for j, surf in enumerate(cartesian.surfaces) if surf is not None]
    for j, group in zip(pieces, cartesian.groups):
        if group not in out:
            d = cartesian.evaluate([cartesian.segments[j].s_start], 1, "right")[0]
            out[group] = d / np.linalg.norm(d)
    return [out[k] for k in sorted(out)]
