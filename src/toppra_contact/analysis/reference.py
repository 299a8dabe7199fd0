r"""What a controller tracks: the plan at the instants a simulation asks for, in joint and tool space.

A simulation engine asks for the plan at the times its controller runs (the RK4
stages of the rigid engine, the steps of MuJoCo); :func:`control_reference`
gives, for each, the joint state and feed-forward of the plan
(:meth:`~toppra_contact.planning.trajectory.ContourPlan.states`) and the tool's
planned pose and twist by Pinocchio's forward kinematics at the planned q:

- position :math:`x_d = H(q_d)` (the planned :math:`P(s)`), velocity
  :math:`\dot x_d = J(q_d) \dot q_d`, rotation :math:`R_d` and angular
  velocity :math:`\omega_d` of the contact frame;
- the surface's unit normal :math:`n` at :math:`x_d` (into free space, world
  axes) of the contact piece, of the coming one on a free piece (what an early
  touch-down meets), or of the last one after it;
- the planned normal force :math:`f` and its part of the torque,
  ``push`` :math:`= J(q_d)^T n f`: the plan's torque is
  :math:`T = \mathrm{RNEA} - J^T (n - \mu t) f` (4.11), so :math:`T +` ``push``
  holds the planned friction but presses on nothing;
- the contact window each instant belongs to (a run of contact intervals, its own
  or the coming one, the last after it) and its planned entry and exit times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..planning.trajectory import ContourPlan


@dataclass(frozen=True)
class ControlReference:
    """The plan at N instants (first axis), as :func:`control_reference` builds it (module docstring).

    Attributes:
        t: Times (s).
        s: Planned path parameters.
        q, qd: Planned joint positions and velocities, (N, nv).
        tau: Planned joint torques T (4.11), (N, nv).
        push: J(q_d)^T n f, the planned normal force's part of -T, (N, nv).
        force: Planned normal force (N); 0 off contact.
        in_contact: Whether the instant is on a planned contact piece.
        position, velocity: Planned tool point and its velocity (m, m/s), (N, 3).
        rotation: Planned contact-frame orientation, (N, 3, 3).
        angular_velocity: Its angular velocity (rad/s, world axes), (N, 3).
        normal: Unit surface normal at the planned point, into free space, (N, 3).
        window: Index of the contact window (own, coming, or the last), -1 for a plan without contact.
        entry, exit: That window's planned entry and exit times (s).
        largest_force: The plan's largest normal force (N).
    """

    t: np.ndarray
    s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    push: np.ndarray
    force: np.ndarray
    in_contact: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    normal: np.ndarray
    window: np.ndarray
    entry: np.ndarray
    exit: np.ndarray
    largest_force: float


def contact_windows(plan: ContourPlan) -> list[tuple[int, int]]:
    """The plan's contact windows as (first, end) interval indices: maximal runs of contact intervals."""
    n = plan.gridpoints.size - 1
    contact = plan.joint_path.cartesian.in_contact(plan.gridpoints[:-1], "right")
    flags = np.concatenate([[False], contact, [False]]).astype(int)
    starts = np.flatnonzero(np.diff(flags) == 1)
    ends = np.flatnonzero(np.diff(flags) == -1)
    return [(int(a), int(min(b, n))) for a, b in zip(starts, ends)]


def control_reference(
    plan: ContourPlan, interval: np.ndarray, fraction: np.ndarray, tool: bool = True, states: dict | None = None
) -> ControlReference:
    """The plan at times t_i + f (t_i+1 - t_i) for intervals i and fractions f (one-sided as :meth:`ContourPlan.states`).

    ``tool`` False leaves the tool's pose, twist, normal and push at zero (a joint controller needs none).
    ``states``: ``plan.states(interval, fraction)`` when the caller has them already.
    """
    interval = np.asarray(interval, dtype=int).reshape(-1)
    fraction = np.broadcast_to(np.asarray(fraction, dtype=float), interval.shape)
    x = plan.states(interval, fraction, rates=False) if states is None else states
    robot = plan.joint_path.robot
    cartesian = plan.joint_path.cartesian
    size = interval.size
    position, velocity, omega = np.zeros((size, 3)), np.zeros((size, 3)), np.zeros((size, 3))
    rotation = np.zeros((size, 3, 3))
    push = np.zeros_like(x["q"])
    model, data, frame = robot.model, robot.data, robot.frame_id
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    jacobians = np.zeros((size, 6, robot.nq))
    for k in range(size if tool else 0):
        pin.computeJointJacobians(model, data, x["q"][k])
        pin.updateFramePlacements(model, data)
        placement = data.oMf[frame]
        position[k], rotation[k] = placement.translation, placement.rotation
        jacobians[k] = pin.getFrameJacobian(model, data, frame, world)
    twist = np.einsum("kij,kj->ki", jacobians, x["qd"])
    velocity[:], omega[:] = twist[:, :3], twist[:, 3:]

    # each instant's contact window: its own, the coming one on a free interval, the last after them
    windows = contact_windows(plan)
    t_grid = plan.t_grid
    window = np.full(size, -1)
    entry, exit_ = np.zeros(size), np.zeros(size)
    normal = np.zeros((size, 3))
    if windows:
        firsts = np.array([a for a, _ in windows])
        ends = np.array([b for _, b in windows])
        w = np.minimum(np.searchsorted(ends, interval, side="right"), len(windows) - 1)  # first window not yet over
        window[:] = w
        entry[:], exit_[:] = t_grid[firsts[w]], t_grid[ends[w]]
    if windows and tool:
        # the normal: the contact piece's own surface; on a free interval the window's first surface, or the
        # last one's after the last window
        piece = cartesian.segment_index(x["s"], fraction > 0.0)  # True: a left-hand limit
        first_piece = cartesian.segment_index(plan.gridpoints[firsts], "right")
        last_piece = cartesian.segment_index(plan.gridpoints[ends], "left")
        after = interval >= ends[w]
        surface_piece = np.where(x["in_contact"], piece, np.where(after, last_piece[w], first_piece[w]))
        for j in np.unique(surface_piece):
            mask = surface_piece == j
            normal[mask] = cartesian.surfaces[int(j)].normal(position[mask])
    force = np.where(x["in_contact"], x["normal_force"], 0.0)
    push[:] = np.einsum("kji,kj->ki", jacobians[:, :3, :], normal * force[:, None])
    return ControlReference(
        x["t"], x["s"], x["q"], x["qd"], x["tau"], push, force, x["in_contact"].astype(bool), position, velocity,
        rotation, omega, normal, window, entry, exit_, float(np.max(force, initial=0.0)),
    )
