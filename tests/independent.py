r"""An independent reference for the planner: its discretized problem rebuilt from Pinocchio and the task file.

Nothing here imports ``toppra_contact`` (tests/test_independent_reference.py checks that): the
task file is read with :mod:`tomllib`, the path P(s) is built from the paper's closed forms
(5.5)-(5.12) (for the arms, the same construction on their surfaces), the robot is loaded by
Pinocchio (SIGMA's URDF) or example-robot-data, and the torque (4.10) along the path,

.. math::

    T = \underbrace{M(Q) Q'}_{a} \ddot s + \underbrace{(M(Q) Q'' + C(Q, Q') Q')}_{b} \dot s^2
        + \underbrace{g(Q) - J(Q)^T n f}_{c},

comes from ``pin.crba`` (M), ``pin.rnea`` (g, and C(Q, Q')Q' = rnea(Q, Q', 0) - g) and the tool
point's frame Jacobian J, with n the surface's outward unit normal and f the requested normal
force (5.13). The tool point is the contact frame of ``[robot]``: ``frame`` moved by ``tool_offset``
and turned by ``tool_rotation`` (SciPy's Euler angles, not the planner's ``pin.rpy``); a key the
reference does not model is an error (ROBOT_KEYS, and the other sections' TASK_KEYS), not a frame
silently left unturned or a friction left out. The planner computes a = rnea(Q, 0, Q') - g and b = rnea(Q, Q', Q'') - g instead: the two agree only if
both are right.

For SIGMA, Q(s) = (x(s), y(s)) exactly (a Cartesian robot: the test checks it by Pinocchio's
forward kinematics); for the arms Q(s) comes from the planner's inverse kinematics, and the test
checks it independently: Pinocchio's forward kinematics of Q against P(s), its Jacobian times Q'
against P'(s), its classical acceleration at (Q, Q', Q'') against P''(s), and Q', Q'' against
central differences of Q.

The discretization is the planner's documented one (toppra's interpolation scheme with the
Bernstein midpoint rows, ``constraints/rows.py``), evaluated without interpolation: per interval
[s_i, s_i+1] of length delta, with u = s'' constant and x = s'^2 linear on it,

- T_0 = T(s_i^+) at (u, x_i),
- T_1 = T(s_i+1^-) at (u, x_i + 2 delta u),
- P = 2 T_m - (T_0 + T_1) / 2 with T_m the torque at the true midpoint, at (u, x_i + delta u),

each in the box |T_j| <= limit_j, and at the last gridpoint T(s_N^-) at (u_N, x_N), u_N free.
The linear program over all x_i, u_i (tests/lp.py, HiGHS) maximises sum(x) with x = 0 at the
ends of each rest-to-rest piece.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

#: Breakpoints closer than this (m) to a gridpoint are that gridpoint.
SAME_POINT = 1e-12
#: The ``[robot]`` keys the reference models (load_model; q0 is the tests', the planner's IK start and the
#: Panda's posture target). ``package_dirs`` only finds meshes, which no row depends on. Any other key is
#: refused by read_task: a key the planner reads and the reference ignored would compare both against
#: another problem than the task's (``tool_rotation`` was: the reference held the flange's axes).
ROBOT_KEYS = frozenset({"urdf", "example_robot_data", "frame", "tool_offset", "tool_rotation", "q0", "package_dirs"})
#: The other sections' keys the reference models, by section (the surface's by kind); any other is refused
#: as ``[robot]``'s are (a ``[contact] friction``, a ``[limits] margin``, a ``[path] tilt`` would change the
#: rows or the path the planner solves). Two are read and left alone on purpose: ``[limits] velocity`` (the
#: tests that compare rows plan without it, test_joint_speed.py checks the speed caps) and all of
#: ``[solver]`` (the grid is the planner's, checked against its documented rule).
TASK_KEYS = {
    "limits": frozenset({"torque", "velocity"}),
    "path": frozenset({"start", "entry", "exit", "end", "approach", "direction", "orientation"}),
    "contact": frozenset({"normal_force"}),
}
SURFACE_KEYS = {
    "plane": frozenset({"point", "normal"}),
    "cylinder": frozenset({"center", "axis", "radius"}),
    "sphere": frozenset({"center", "radius"}),
}


def _refuse_unmodelled(file: Path, spec: dict) -> None:
    """ValueError for a section or key of the task that the reference does not model (ROBOT_KEYS, TASK_KEYS)."""
    kind = spec.get("surface", {}).get("kind")
    allowed = {"robot": ROBOT_KEYS, **TASK_KEYS, "surface": SURFACE_KEYS.get(kind, frozenset()) | {"kind"}}
    for section, keys in spec.items():
        if section == "solver":
            continue
        unknown = sorted(set(keys) - allowed.get(section, frozenset()))
        if unknown or section not in allowed:
            what = f"[{section}] " + ", ".join(unknown) if section in allowed else f"the section [{section}]"
            raise ValueError(f"{file}: {what} not modelled by the independent reference (ROBOT_KEYS, TASK_KEYS)")


# ---------------------------------------------------------------------------------------------
# the path P(s): the paper's closed forms


@dataclass(frozen=True)
class Piece:
    """One smooth piece of P(s) on [s_start, s_end]: P, P', P'' as functions of s (arrays (N,) -> (N, 3))."""

    s_start: float
    s_end: float
    position: Callable[[np.ndarray], np.ndarray]
    velocity: Callable[[np.ndarray], np.ndarray]
    acceleration: Callable[[np.ndarray], np.ndarray]
    contact: bool


def _polynomial(coeffs: np.ndarray, s0: float, s_start: float, s_end: float, contact: bool = False) -> Piece:
    """P(s) = sum_k coeffs[k] (s - s0)^k, coeffs of shape (K, 3)."""
    c = np.asarray(coeffs, dtype=float)

    def derivative(order: int):
        def f(s):
            h = np.asarray(s, dtype=float)[:, None] - s0
            out = np.zeros((h.shape[0], 3))
            for k in range(order, c.shape[0]):
                factor = np.prod(np.arange(k - order + 1, k + 1)) if order else 1.0
                out += factor * c[k] * h ** (k - order)
            return out

        return f

    return Piece(s_start, s_end, derivative(0), derivative(1), derivative(2), contact)


def line(p_a: np.ndarray, p_b: np.ndarray, s_a: float) -> Piece:
    """(5.5), (5.7): the unit-speed line from p_a at s_a to p_b."""
    length = float(np.linalg.norm(p_b - p_a))
    return _polynomial(np.array([p_a, (p_b - p_a) / length]), s_a, s_a, s_a + length)


def blend_in(p_a: np.ndarray, p_b: np.ndarray, s_a: float, tangent_b: np.ndarray) -> Piece:
    """(5.9): the quadratic from p_a at s_a to p_b at s_a + |p_b - p_a|, with P' = tangent_b at its end.

    P(s) = p_b + t (s - s_b) + k (s - s_b)^2 with k = (p_a - p_b + t L) / L^2, L = s_b - s_a.
    """
    length = float(np.linalg.norm(p_b - p_a))
    s_b = s_a + length
    k = (p_a - p_b + tangent_b * length) / length**2
    return _polynomial(np.array([p_b, tangent_b, k]), s_b, s_a, s_b)


def blend_out(p_a: np.ndarray, s_a: float, tangent_a: np.ndarray, p_b: np.ndarray) -> Piece:
    """(5.11): the quadratic from p_a at s_a, with P' = tangent_a there, to p_b at s_a + |p_b - p_a|."""
    length = float(np.linalg.norm(p_b - p_a))
    k = (p_b - p_a - tangent_a * length) / length**2
    return _polynomial(np.array([p_a, tangent_a, k]), s_a, s_a, s_a + length)


def circle_arc(center: np.ndarray, u: np.ndarray, v: np.ndarray, radius: float, s_a: float, angle: float) -> Piece:
    """(5.6), (5.10): P(s) = c + r (cos phi u + sin phi v), phi = (s - s_a) / r, for an arc of ``angle`` rad."""

    def at(s, order):
        phi = (np.asarray(s, dtype=float) - s_a) / radius
        cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
        if order == 0:
            return center + radius * (cos * u + sin * v)
        if order == 1:
            return -sin * u + cos * v
        return -(cos * u + sin * v) / radius

    return Piece(s_a, s_a + radius * angle, lambda s: at(s, 0), lambda s: at(s, 1), lambda s: at(s, 2), True)


@dataclass(frozen=True)
class Surface:
    """The task's surface: its outward unit normal at contact points (into free space)."""

    kind: str
    spec: dict

    def normal(self, p: np.ndarray) -> np.ndarray:
        if self.kind == "plane":
            n = np.asarray(self.spec["normal"], float)
            return np.broadcast_to(n / np.linalg.norm(n), p.shape).copy()
        center = np.asarray(self.spec["center"], float)
        d = p - center
        if self.kind == "cylinder":
            axis = np.asarray(self.spec["axis"], float)
            axis = axis / np.linalg.norm(axis)
            d = d - (d @ axis)[:, None] * axis
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def project(self, p: np.ndarray) -> np.ndarray:
        """The nearest point of the surface to p (the entry and exit points of (5.4) are rounded)."""
        if self.kind == "plane":
            n = np.asarray(self.spec["normal"], float)
            n = n / np.linalg.norm(n)
            return p - ((p - np.asarray(self.spec["point"], float)) @ n) * n
        return p + (float(self.spec["radius"]) - self._radial(p)) * self.normal(p[None])[0]

    def _radial(self, p: np.ndarray) -> float:
        d = p - np.asarray(self.spec["center"], float)
        if self.kind == "cylinder":
            axis = np.asarray(self.spec["axis"], float) / np.linalg.norm(self.spec["axis"])
            d = d - (d @ axis) * axis
        return float(np.linalg.norm(d))


def contact_piece(surface: Surface, p1: np.ndarray, p2: np.ndarray, s1: float, direction: str | None) -> Piece:
    """The contact curve from p1 to p2: a straight line on a plane, a circle arc on a cylinder or a ball.

    Cylinder (axis z, the paper's circle (5.2)): the arc about the axis, counter-clockwise for
    ``ccw``. Ball: the great circle through p1 and p2, the shorter way (``short``).
    """
    if surface.kind == "plane":
        piece = line(p1, p2, s1)
        return Piece(piece.s_start, piece.s_end, piece.position, piece.velocity, piece.acceleration, True)
    center = np.asarray(surface.spec["center"], float)
    radius = float(surface.spec["radius"])
    if surface.kind == "cylinder":
        axis = np.asarray(surface.spec["axis"], float)
        axis = axis / np.linalg.norm(axis)
        assert direction in ("ccw", "cw"), direction
        if direction == "cw":
            axis = -axis
        center = center + ((p1 - center) @ axis) * axis  # the circle's centre in the plane of p1
        u = (p1 - center) / radius
        v = np.cross(axis, u)
        d2 = (p2 - center) / radius
        angle = float(np.arctan2(d2 @ v, d2 @ u)) % (2.0 * np.pi)
        return circle_arc(center, u, v, radius, s1, angle)
    assert surface.kind == "sphere" and direction == "short", (surface.kind, direction)
    u = (p1 - center) / radius
    d2 = (p2 - center) / radius
    w = d2 - (d2 @ u) * u
    v = w / np.linalg.norm(w)
    angle = float(np.arctan2(d2 @ v, d2 @ u))
    return circle_arc(center, u, v, radius, s1, angle)


@dataclass
class CartesianPath:
    """P(s) on [0, s_f]: approach, contact, retract, with one-sided values at the breakpoints."""

    pieces: list[Piece]

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([p.s_start for p in self.pieces] + [self.pieces[-1].s_end])

    def piece_index(self, s: np.ndarray, left: np.ndarray) -> np.ndarray:
        """[b_k, b_k+1) for a right-hand limit, (b_k, b_k+1] for a left-hand one (``left`` True)."""
        b = self.breakpoints
        k = np.where(left, b.searchsorted(s, "left"), b.searchsorted(s, "right")) - 1
        return np.clip(k, 0, len(self.pieces) - 1)

    def evaluate(self, s: np.ndarray, left: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """P, P', P'' (N, 3) and whether in contact (N,), one-sided as ``left`` says."""
        s = np.asarray(s, float)
        left = np.broadcast_to(np.asarray(left, bool), s.shape)
        index = self.piece_index(s, left)
        p, dp, ddp = (np.empty((s.size, 3)) for _ in range(3))
        contact = np.zeros(s.size, bool)
        for k in np.unique(index):
            m = index == k
            piece = self.pieces[k]
            p[m], dp[m], ddp[m] = piece.position(s[m]), piece.velocity(s[m]), piece.acceleration(s[m])
            contact[m] = piece.contact
        return p, dp, ddp, contact


@dataclass
class Task:
    """What the reference reads from a task file."""

    path: CartesianPath
    surface: Surface
    normal_force: float
    torque_limit: np.ndarray | str
    robot: dict
    directory: Path
    approach: str
    orientation: str | None


def read_task(file: Path) -> Task:
    """Read a one-contact task file (constant normal force) with :mod:`tomllib` and build its path."""
    with open(file, "rb") as fh:
        spec = tomllib.load(fh)
    _refuse_unmodelled(file, spec)
    surface_spec = dict(spec["surface"])
    surface = Surface(surface_spec.pop("kind"), surface_spec)
    path_spec = spec["path"]
    p0 = np.asarray(path_spec["start"], float)
    pf = np.asarray(path_spec.get("end", path_spec["start"]), float)
    p1 = surface.project(np.asarray(path_spec["entry"], float))
    p2 = surface.project(np.asarray(path_spec["exit"], float))
    approach = path_spec.get("approach", "line")
    s1 = float(np.linalg.norm(p1 - p0))
    contact = contact_piece(surface, p1, p2, s1, path_spec.get("direction"))
    if approach == "line":
        pieces = [line(p0, p1, 0.0), contact, line(p2, pf, contact.s_end)]
    else:
        assert approach == "quadratic", approach
        t1 = contact.velocity(np.array([contact.s_start]))[0]
        t2 = contact.velocity(np.array([contact.s_end]))[0]
        pieces = [blend_in(p0, p1, 0.0, t1), contact, blend_out(p2, contact.s_end, t2, pf)]
    return Task(
        CartesianPath(pieces),
        surface,
        float(spec["contact"]["normal_force"]),
        spec["limits"]["torque"],
        dict(spec["robot"]),
        Path(file).parent,
        approach,
        path_spec.get("orientation"),
    )


# ---------------------------------------------------------------------------------------------
# the robot: Pinocchio alone


@dataclass
class Model:
    """A Pinocchio model with the tool point as a frame of its own, and the torque limits."""

    model: pin.Model
    data: pin.Data
    tool: int
    torque_limit: np.ndarray
    q_reference: np.ndarray


@functools.lru_cache(maxsize=None)
def _example_robot(name: str):
    import example_robot_data

    return example_robot_data.load(name)


def example_robot(name: str) -> tuple[pin.Model, np.ndarray]:
    """example-robot-data's robot ``name`` by its own loader (meshes and all: a third of a second), read once
    per process: a copy of its model, free to change, and its q0."""
    wrapper = _example_robot(name)
    return pin.Model(wrapper.model), wrapper.q0.copy()


def load_model(task: Task) -> Model:
    """The robot of the task: its URDF (SIGMA) or example-robot-data's (UR5, Panda, fingers locked)."""
    spec = task.robot
    if "urdf" in spec:
        model = pin.buildModelFromUrdf(str(task.directory / spec["urdf"]))
        q_ref = pin.neutral(model)
    else:
        model, q_ref = example_robot(spec["example_robot_data"])
        fingers = [j for j in range(1, model.njoints) if "finger" in model.names[j]]
        if fingers:
            kept = [j for j in range(1, model.njoints) if j not in fingers]
            q_kept = np.concatenate([q_ref[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] for j in kept])
            model, q_ref = pin.buildReducedModel(model, fingers, q_ref), q_kept
    frame = model.getFrameId(spec["frame"])
    parent = model.frames[frame]
    offset = np.asarray(spec.get("tool_offset", [0.0, 0.0, 0.0]), float)
    # tool_rotation = [roll, pitch, yaw] in degrees, a URDF <origin rpy>: R = Rz(yaw) Ry(pitch) Rx(roll), i.e. about
    # the frame's fixed x, y, z axes in turn, SciPy's extrinsic (lower-case) "xyz". Not pin.rpy.rpyToMatrix: that is
    # what the planner calls, and a slip in the convention both took from it (the order, intrinsic for extrinsic,
    # degrees for radians) would then pass unseen. The offset stays in the frame's own axes: SE3(R, offset).
    rotation = Rotation.from_euler("xyz", spec.get("tool_rotation", [0.0, 0.0, 0.0]), degrees=True).as_matrix()
    tool = model.addFrame(
        pin.Frame("reference_tool_point", parent.parentJoint, frame, parent.placement * pin.SE3(rotation, offset),
                  pin.FrameType.OP_FRAME)
    )
    limit = task.torque_limit
    limit = np.asarray(model.effortLimit, float).copy() if limit == "urdf" else np.asarray(limit, float)
    return Model(model, model.createData(), tool, limit, np.asarray(q_ref, float))


def mass_matrix(m: Model, q: np.ndarray) -> np.ndarray:
    """M(q) by the composite rigid body algorithm (Pinocchio fills the upper triangle)."""
    M = pin.crba(m.model, m.data, q)
    return np.triu(M) + np.triu(M, 1).T


def tool_jacobian(m: Model, q: np.ndarray) -> np.ndarray:
    """The tool point's 6-D frame Jacobian, world-aligned (linear rows first), shape (6, nv)."""
    return pin.computeFrameJacobian(m.model, m.data, q, m.tool, pin.LOCAL_WORLD_ALIGNED).copy()


def tool_pose(m: Model, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(m.model, m.data, q)
    return m.data.oMf[m.tool].copy()


def tool_acceleration(m: Model, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The tool point's classical acceleration (linear, angular), world-aligned, at (q, v, a)."""
    pin.forwardKinematics(m.model, m.data, q, v, a)
    pin.updateFramePlacements(m.model, m.data)
    return pin.getFrameClassicalAcceleration(m.model, m.data, m.tool, pin.LOCAL_WORLD_ALIGNED).vector.copy()


# ---------------------------------------------------------------------------------------------
# the torque rows


@dataclass
class Coefficients:
    """T = a u + b x + c at N samples, each (N, nq)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def torque_coefficients(
    m: Model, surface: Surface, force: float, q: np.ndarray, B: np.ndarray, Bbar: np.ndarray, contact: np.ndarray,
    p: np.ndarray,
) -> Coefficients:
    """(4.10) at samples (N, nq): a = M B, b = M Bbar + C(q, B) B, c = g - J^T n f (f on contact samples)."""
    n = q.shape[0]
    a, b, c = (np.empty_like(q) for _ in range(3))
    zero = np.zeros(m.model.nv)
    normals = surface.normal(p)
    for i in range(n):
        M = mass_matrix(m, q[i])
        g = pin.rnea(m.model, m.data, q[i], zero, zero).copy()
        coriolis = pin.rnea(m.model, m.data, q[i], B[i], zero) - g  # C(q, B) B
        a[i] = M @ B[i]
        b[i] = M @ Bbar[i] + coriolis
        c[i] = g
        if contact[i]:
            J = tool_jacobian(m, q[i])[:3]
            c[i] -= J.T @ normals[i] * force
    return Coefficients(a, b, c)


@dataclass
class GridRows:
    """The interpolation rows on a grid s_0 .. s_N, normalized by the torque limits (|row| <= 1).

    ``a``, ``b``, ``c``: shape (N + 1, 3 nq), blocks [T_0 | T_1 | P] per gridpoint in (u_i, x_i),
    the last row T(s_N^-) three times (the planner's layout, ``GridRows.interpolation``).
    """

    gridpoints: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def interpolation_rows(gridpoints: np.ndarray, start: Coefficients, end: Coefficients, mid: Coefficients,
                       last: Coefficients, limit: np.ndarray) -> GridRows:
    """The rows of the module docstring from T at the interval starts, ends and midpoints and at s_N."""
    delta = np.diff(gridpoints)[:, None]
    scale = 1.0 / limit
    T0 = (start.a, start.b, start.c)
    T1 = (end.a + 2.0 * delta * end.b, end.b, end.c)
    Tm = (mid.a + delta * mid.b, mid.b, mid.c)
    P = tuple(2.0 * m - 0.5 * (x + y) for m, x, y in zip(Tm, T0, T1))
    rows = [np.vstack([np.hstack([x, y, z]), np.tile(l, 3)]) * np.tile(scale, 3)
            for x, y, z, l in zip(T0, T1, P, (last.a, last.b, last.c))]
    return GridRows(gridpoints, *rows)


@dataclass
class JointSamples:
    """Q, Q', Q'' and P at samples, and whether each is in contact."""

    q: np.ndarray
    B: np.ndarray
    Bbar: np.ndarray
    p: np.ndarray
    contact: np.ndarray


def sigma_joint_samples(path: CartesianPath, s: np.ndarray, left: np.ndarray) -> JointSamples:
    """SIGMA's joint path: a Cartesian robot, Q = (x, y) of P(s), exactly (the paper's F_x, F_y of (5.14)-(5.21))."""
    p, dp, ddp, contact = path.evaluate(s, left)
    return JointSamples(p[:, :2].copy(), dp[:, :2].copy(), ddp[:, :2].copy(), p, contact)


def reference_rows(m: Model, task: Task, gridpoints: np.ndarray,
                   joint: Callable[[np.ndarray, np.ndarray], JointSamples]) -> GridRows:
    """The rows on a grid: T at each interval's start (right-hand), end (left-hand), true midpoint, and at s_N."""
    g = np.asarray(gridpoints, float)

    def coefficients(s, left):
        js = joint(np.asarray(s, float), np.broadcast_to(left, np.shape(s)))
        return torque_coefficients(m, task.surface, task.normal_force, js.q, js.B, js.Bbar, js.contact, js.p)

    start = coefficients(g[:-1], False)
    end = coefficients(g[1:], True)
    mid = coefficients(0.5 * (g[:-1] + g[1:]), False)
    last = coefficients(g[-1:], True)
    return interpolation_rows(g, start, end, mid, last, m.torque_limit)


def rest_points(path: CartesianPath, tolerance: float = 1e-8) -> np.ndarray:
    """The interior breakpoints where P' jumps: the tool must stop there (Theorem 3.1, Case 1)."""
    inner = path.breakpoints[1:-1]
    _, left, _, _ = path.evaluate(inner, True)
    _, right, _, _ = path.evaluate(inner, False)
    return inner[np.linalg.norm(right - left, axis=1) > tolerance]


def pieces_between(gridpoints: np.ndarray, rest: np.ndarray) -> list[np.ndarray]:
    """The grid cut at the rest points (each a gridpoint): one rest-to-rest piece each."""
    cuts = [0] + [int(np.flatnonzero(np.abs(gridpoints - s) <= SAME_POINT)[0]) for s in rest] + [gridpoints.size - 1]
    return [gridpoints[i : j + 1] for i, j in zip(cuts[:-1], cuts[1:])]


def lp_block(rows: GridRows) -> tuple[np.ndarray, tuple]:
    """One rest-to-rest piece's rows as a block of tests/lp.py: the box |row| <= 1."""
    k = rows.a.shape[1]
    return rows.gridpoints, (rows.a, rows.b, rows.c, np.vstack([np.eye(k), -np.eye(k)]), np.ones(2 * k))
