r"""Forward simulation of a plan on the unilaterally constrained robot (2.1)-(2.7).

The planned joint torques T(t) are applied as pure feed-forward, with no
feedback on the path. On the plan's contact pieces the tool is held on the
surface by the constraint :math:`\phi = 0` and the multiplier
:math:`\lambda` follows from Pinocchio's constrained forward dynamics; on free
pieces the robot moves freely (ABA); where a free piece meets a contact piece
the inelastic impact law (2.7) is applied first (Pinocchio's impulse dynamics),
so an entry that is neither tangent nor at rest shows its impulse
:math:`\xi` of (3.2) (Theorem 3.1).

Integration: classical Runge-Kutta (RK4) with a fixed number of steps in each
interval of the plan's own time grid. The torques are piecewise smooth with
jumps at switching points and breakpoints, which are gridpoints, so no step
straddles a jump. Within an interval the torque at each RK stage is the plan's
exact torque at that time (:meth:`ContourPlan.states`).

Stabilisation: integrating :math:`\ddot\phi = 0` lets :math:`\phi` drift by the
integration error; Baumgarte's term :math:`\ddot\phi + 2\omega\dot\phi +
\omega^2\phi = 0` (critically damped, ``baumgarte`` = :math:`\omega` in 1/s,
0 to switch it off) pulls it back. It acts on the constraint only, never on the
path, and the contact force reported is the multiplier of the exact dynamics
(:math:`\ddot\phi = 0`) at each simulated state, so the stabilisation is not
in the comparison numbers.

The contact schedule is the plan's: the simulation does not switch to free
flight where :math:`\lambda < 0`; it reports it (``contact_lost``), since a
real tool would leave the surface there.

Friction: each contact piece has its law's Coulomb coefficient
(``plan.laws``); the surface pushes with :math:`f_n (n - \mu t)`, :math:`t` the
direction of the *simulated* contact point's tangential velocity, solved
together with the constraint exactly (:func:`.constrained.constrained_acceleration`).
At rest (sliding speed at most :data:`.constrained.REST_SPEED`: the RK stages
at a rest point the plan sets off from or brakes into) static friction is not
modelled: :math:`t` is the planned path's direction :math:`P'(s)/|P'|` at the
planned s, as the plan assumes (:mod:`.forces`). The impact law (2.7) stays
frictionless: a plan that obeys Theorem 3.1 has no impulse at entry, hence no
friction impulse either; for a ``--no-rest`` plan with friction the tangential
impulse :math:`\mu |D| |\xi|` is left out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..robot.constrained import REST_SPEED, constrained_acceleration, free_acceleration, impact
from ..exceptions import SimulationDiverged, SolverError
from ..constraints.forces import friction_at
from ..robot.impact import entry_impulse
from ..planning.trajectory import ContourPlan
from .controller import Controller, FeedbackLaw, resolve_controller
from .perturbation import Perturbation, Placement
from .reference import control_reference
from .tracking import tracking_figures

#: RK4 steps per interval of the plan's time grid.
DEFAULT_SUBSTEPS = 4
#: Baumgarte's omega (1/s) on the contact constraint: gentle (a gap closes in ~1/omega = 0.2 s), since
#: at the plan's large steps near rest points a stiff stabilisation adds more RK4 error than it removes.
DEFAULT_BAUMGARTE = 5.0
#: A simulated normal force below this (N) in contact means the surface would have to pull.
CONTACT_LOSS_TOLERANCE = 1e-6
#: ... or this fraction of the plan's largest requested force, if larger: where a ramp brings the request
#: to 0 at an exit, the simulated force there is the integration's error, a few 1e-6 N on a 20 N process.
CONTACT_LOSS_FRACTION = 1e-6
#: The force error is relative to the request, or to this fraction of the largest request where the
#: request is smaller (a ramp's ends), where a relative error would measure the ramp, not the run.
FORCE_ERROR_FLOOR = 0.1
#: Largest omega h the Baumgarte term may see: its critically damped mode (double eigenvalue -omega)
#: leaves RK4's stability interval (about |lambda h| <= 2.78) beyond it, and the simulation diverges.
MAX_BAUMGARTE_STEP = 2.0
#: Distance (m) within which the tool counts as on a contact surface at its planned entry; a free tool
#: farther than this inside a surface has gone through it within a step, and touches down where it met it.
TOUCH_DISTANCE = 1e-6
#: Bisections of a step to find where a free tool met a surface (the step's 2^-40).
BISECTIONS = 40
#: The most RK4 steps an interval may take where a stiff term asks for more than ``substeps``.
MAX_STEPS = 2000
#: Largest |lambda| h of the feedback's fastest mode: accurate, not only stable (see steps_per_interval).
FEEDBACK_STEP = 0.5


@dataclass
class Entry:
    """An impact (or its absence) where a free piece meets a contact piece.

    Attributes:
        t: Time of entry.
        s: Planned path parameter of the entry point.
        impulse: xi from Pinocchio's impulse dynamics at the simulated state.
        impulse_formula: xi of (3.2), -A^-1 D pdot^-, at the same state.
        phi: phi at the simulated entry state (the gap left by the free flight).
        normal_speed: Speed of the tool point towards the surface just before (m/s).
        delay: t minus the planned entry time (s): negative for a tool that met a
            surface moved towards it early, positive for one that flew on to it.
    """

    t: float
    s: float
    impulse: float
    impulse_formula: float
    phi: float
    normal_speed: float = 0.0
    delay: float = 0.0


@dataclass
class Simulation:
    """The simulated motion at the end of every RK4 step (and at t = 0).

    Attributes:
        t, q, v: Time, joint positions and velocities.
        p, p_planned: Simulated contact point H(q) and the planned P(s(t)).
        q_planned: Planned joint positions at the same times.
        in_contact: Whether the simulated tool is on a surface (from its touch-down
            to the plan's exit; without an approach error, the plan's contact pieces).
        phi: phi(H(q)) on contact samples (0 elsewhere).
        normal_force, requested_force: |D| lambda of the exact dynamics and the
            plan's force at the same time, on contact samples (0 elsewhere).
        free_phi: smallest distance phi / |D| (m) from the parts on free samples (inf
            elsewhere): negative means the tool went through a surface.
        entries: One per entry into contact.
        substeps, baumgarte, max_step: Integrator settings (``substeps`` the fewest RK4 steps an interval takes).
        refine: Every interval's steps were ``refine`` times those the rules give (verify's check of its steps).
        most_steps: The most RK4 steps an interval took (more than ``substeps`` where a stiff term needs them).
        friction: Coulomb coefficient of each contact piece, in order.
        perturbation: The feedback and model error of the run.
        missed: Planned entry times of contact pieces the tool never touched down on.
        planned_contact: Whether the sample is on a contact piece of the plan.
        torque: The joint torque applied (feed-forward and feedback), (N, nv).
        planned_normal: The plan's unit normal at the planned point (:mod:`.reference`), (N, 3).
        torque_limit: The robot's real torque limits (nv, 2): the plan's, or theirs before its margin.
        controller, controller_events: The controller's settings and what it decided (:mod:`.controller`).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    p: np.ndarray
    p_planned: np.ndarray
    q_planned: np.ndarray
    in_contact: np.ndarray
    phi: np.ndarray
    normal_force: np.ndarray
    requested_force: np.ndarray
    free_phi: np.ndarray
    entries: list[Entry] = field(default_factory=list)
    substeps: int = DEFAULT_SUBSTEPS
    baumgarte: float = DEFAULT_BAUMGARTE
    max_step: float = 0.0
    friction: list[float] = field(default_factory=list)
    perturbation: Perturbation = field(default_factory=Perturbation)
    missed: list[float] = field(default_factory=list)
    planned_contact: np.ndarray | None = None
    torque: np.ndarray | None = None
    planned_normal: np.ndarray | None = None
    torque_limit: np.ndarray | None = None
    controller: dict[str, Any] = field(default_factory=dict)
    controller_events: list[dict[str, Any]] = field(default_factory=list)
    most_steps: int = 0
    refine: int = 1

    @property
    def contact_force_error(self) -> float:
        """Largest |f_sim - f_req| / max(f_req, FORCE_ERROR_FLOOR f_max) on a surface, f_max the largest request (0 if none)."""
        mask = self.in_contact & (self.requested_force > 0.0)
        if not mask.any():
            return 0.0
        scale = np.maximum(self.requested_force[mask], FORCE_ERROR_FLOOR * self.requested_force.max())
        return float((np.abs(self.normal_force[mask] - self.requested_force[mask]) / scale).max())

    @property
    def contact_loss_tolerance(self) -> float:
        """lambda |D| below minus this (N) is contact lost: CONTACT_LOSS_TOLERANCE, or CONTACT_LOSS_FRACTION of the largest request."""
        return max(CONTACT_LOSS_TOLERANCE, CONTACT_LOSS_FRACTION * float(self.requested_force.max(initial=0.0)))

    @property
    def contact_lost(self) -> bool:
        """Whether lambda < 0 (beyond contact_loss_tolerance) anywhere on the plan's contact pieces (2.5)."""
        return bool(np.any(self.normal_force[self._holding] < -self.contact_loss_tolerance))

    @property
    def _holding(self) -> np.ndarray:
        """Samples on a surface within the plan's contact pieces."""
        return self.in_contact if self.planned_contact is None else self.in_contact & self.planned_contact

    def report(self) -> dict[str, Any]:
        """The comparison with the plan as plain JSON-able values (lengths in m, forces in N)."""
        contact, holding = self.in_contact, self._holding
        lost = np.flatnonzero(self._holding & (self.normal_force < -self.contact_loss_tolerance))
        return {
            "max_path_deviation": float(np.linalg.norm(self.p - self.p_planned, axis=1).max()),
            "max_joint_deviation": float(np.abs(self.q - self.q_planned).max()),
            "max_contact_error": float(np.abs(self.phi[contact]).max()) if contact.any() else 0.0,
            "contact_error_measure": "phi",
            "contact_force_error": self.contact_force_error,
            "min_normal_force": float(self.normal_force[holding].min()) if holding.any() else 0.0,
            "max_normal_force": float(self.normal_force[holding].max()) if holding.any() else 0.0,
            "contact_lost": self.contact_lost,
            "contact_lost_at": float(self.t[lost[0]]) if lost.size else None,
            "max_penetration": float(max(0.0, -self.free_phi.min())),
            "entry_impulse": self.entries[0].impulse if self.entries else 0.0,
            "touchdown_speed": max((e.normal_speed for e in self.entries), default=0.0),
            "contact_missed_at": self.missed[0] if self.missed else None,
            "entries": [vars(e).copy() for e in self.entries],
            "integrator": _integrator(self.substeps, self.most_steps, self.refine, self.max_step, self.baumgarte),
            "friction": {"coefficients": list(self.friction), "rest_speed": REST_SPEED},
            "perturbation": asdict(self.perturbation),
            "engine": {"name": "rigid", "description": "the rigid constrained model (2.1)-(2.7)"},
            **tracking_figures(self.t, self.p, self.p_planned, self.planned_normal, self._planned,
                               self.normal_force * self.in_contact, self.requested_force, self.torque,
                               self.torque_limit),
            "controller": {**self.controller, "events": self.controller_events},
        }

    @property
    def _planned(self) -> np.ndarray:
        return self.in_contact if self.planned_contact is None else self.planned_contact


def simulate_plan(
    plan: ContourPlan,
    substeps: int = DEFAULT_SUBSTEPS,
    baumgarte: float = DEFAULT_BAUMGARTE,
    perturbation: Perturbation | None = None,
    controller: Controller | None = None,
    until: float | None = None,
    refine: int = 1,
) -> Simulation:
    """Apply the plan's torques to the constrained robot and integrate (see the module docstring).

    ``perturbation``: model error (:mod:`.perturbation`); none by default. ``controller``
    (:mod:`.controller`): the feedback beside the planned feed-forward; by default the
    perturbation's joint PD (none at zero gains). ``until``: stop after the step that
    reaches this time (s), the whole plan by default. ``refine``: every interval takes that many times the
    steps :func:`steps_per_interval` gives it (``verify`` doubles it to tell its own error from the plan's:
    doubling ``substeps`` leaves an interval a stiff controller sets the count of as it was).
    """
    _check_settings(substeps, baumgarte, until)
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or not 1 <= refine <= MAX_STEPS:
        raise SolverError(f"refine must be a whole number from 1 to {MAX_STEPS}, got {refine!r}")
    perturbation = Perturbation() if perturbation is None else perturbation
    run = _Run(plan, substeps, baumgarte, perturbation, controller, int(refine))
    run.integrate(until)
    return run.simulation()


def _check_settings(substeps: int, baumgarte: float, until: float | None) -> None:
    """Refuse integrator settings the run cannot take, before any work (the controller and the perturbation
    check their own values when made)."""
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
        raise SolverError(f"substeps must be a whole number of RK4 steps per interval, got {substeps!r}")
    if substeps < 1:
        raise SolverError(f"substeps must be at least 1, got {substeps}")
    if substeps > MAX_STEPS:
        raise SolverError(
            f"substeps = {substeps} is more RK4 steps per interval than the {MAX_STEPS} an interval may take: "
            f"give at most {MAX_STEPS} (--substeps), or a finer grid (--gridpoints) for shorter steps"
        )
    if not (isinstance(baumgarte, (int, float, np.integer, np.floating)) and np.isfinite(baumgarte)):
        raise SolverError(f"baumgarte omega must be a finite rate in 1/s (0 switches it off), got {baumgarte!r}")
    if baumgarte < 0.0:
        raise SolverError(f"baumgarte omega must be >= 0, got {baumgarte}")
    if until is not None and not (isinstance(until, (int, float, np.integer, np.floating)) and until >= 0.0):
        # a negative time gave a run of one sample, its report without a deviation or a failure
        raise SolverError(f"until must be a time >= 0 in s (None: the whole plan), got {until!r}")


class _Run:
    """One run of :func:`simulate_plan`: the schedule and models it integrates, and its samples so far.

    Its steps, in order: the schedule (RK4 steps per interval, the controller's reference at every
    step end and midpoint, the surfaces where they really are), the integration interval by
    interval with touch-downs (2.7) where the tool meets a surface, and the :class:`Simulation`.
    """

    def __init__(
        self, plan: ContourPlan, substeps: int, baumgarte: float, perturbation: Perturbation,
        controller: Controller | None, refine: int = 1,
    ) -> None:
        self.plan, self.substeps, self.baumgarte, self.perturbation = plan, substeps, baumgarte, perturbation
        self.refine = refine
        nominal = plan.joint_path.robot  # the controller's model: the plan's, whatever the real robot is
        self.controller = resolve_controller(controller, perturbation).resolved(nominal)
        self.robot = robot = perturbation.robot(nominal)
        self.cartesian = cartesian = plan.joint_path.cartesian
        self.n = n = plan.gridpoints.size - 1
        starts = plan.states(np.arange(n), np.zeros(n), rates=False)
        self.contact = contact = starts["in_contact"].astype(bool)
        self.span = span = np.diff(plan.t_grid)
        law_probe = self.controller.law(nominal)
        self.steps = steps = steps_per_interval(
            robot, starts["q"], span, contact, substeps, baumgarte, law_probe, self.controller
        ) * refine
        counts = 2 * steps + 1  # step ends and midpoints
        self.offset = np.concatenate([[0], np.cumsum(counts)])
        interval_of = np.repeat(np.arange(n), counts)
        self.fraction = fraction = np.concatenate([np.arange(c) / (c - 1) for c in counts])
        self.control = control = control_reference(plan, interval_of, fraction, law_probe.needs_tool)
        self.law = self.controller.law(nominal, control)
        self.surfaces, bodies = _moved_surfaces(plan, contact, perturbation)
        self.coming = _coming_surfaces(self.surfaces)
        mu = friction_at(cartesian, plan.laws, plan.gridpoints[:-1], "right")
        if perturbation.friction is not None:  # the real friction differs from the plan's
            mu = np.where(contact, perturbation.friction, 0.0)
        self.mu = mu
        self.rough = rough = mu > 0.0
        self.heading = _planned_headings(plan, control.s, fraction == 0.0, rough[interval_of])
        # the planned tool point P(s) at every stage, in one pass (a stage 0 is its interval's start)
        self.planned_tool = planned = np.empty((control.s.size, 3))
        for side, mask in (("right", fraction == 0.0), ("left", fraction > 0.0)):
            planned[mask] = cartesian.evaluate(control.s[mask], 0, side)
        self.obstacles = bodies  # the parts themselves: a mesh, not the ribbons its contact pieces lie on
        self.k_gain, self.d_gain = baumgarte**2, 2.0 * baumgarte
        self.rows: list[tuple] = []
        self.entries: list[Entry] = []
        self.missed: list[float] = []
        self.entry_time = _entry_times(plan.t_grid[:-1], contact)
        self.max_step = 0.0

    # ----------------------------------------------------------------------- the reference
    def at(self, i: int, j: int) -> int:
        """The reference's index of stage j of interval i."""
        return int(self.offset[i] + j)

    def stage(self, i: int, j: int) -> tuple:
        """The reference, its index and the planned sliding direction at stage j of interval i."""
        k = self.offset[i] + j
        return self.control, int(k), self.heading[k]

    def stages_at(self, i: int, fractions: np.ndarray) -> list[tuple]:
        """The same at any fractions of interval i (the steps cut at a touch-down)."""
        cut = control_reference(self.plan, np.full(fractions.size, i), fractions, self.law.needs_tool)
        directions = _planned_headings(self.plan, cut.s, fractions == 0.0, np.full(fractions.size, self.rough[i]))
        return [(cut, m, directions[m]) for m in range(fractions.size)]

    # ----------------------------------------------------------------------- the dynamics
    def dynamics(self, i: int, surface, q: np.ndarray, v: np.ndarray, x: np.ndarray, r: tuple, exact: bool = False):
        """qdd, the normal force (N), the torque applied and the force loop's push at one instant.

        A force loop that reads the force at once is closed exactly: in contact the force is
        affine in the torque (two constrained solves give f = f_0 + beta u), in free flight 0.
        """
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise FloatingPointError("the state is not finite")  # integrate's: the run diverged
        robot, law = self.robot, self.law
        reference, k, direction = r
        command = law.command(reference, k, q, v, x)
        stiffness, damping = (0.0, 0.0) if exact else (self.k_gain, self.d_gain)
        if surface is None:
            push = command.push(0.0) if command.direction is not None else 0.0
            tau = command.torque(0.0)
            return free_acceleration(robot, q, v, tau), 0.0, tau, push
        friction = self.mu[i] if self.contact[i] else 0.0  # a touch-down before the planned entry: frictionless
        if command.direction is None or command.gain == 0.0:
            tau = command.torque(0.0)
            qdd, lam, c = constrained_acceleration(robot, surface, q, v, tau, stiffness, damping, friction, direction)
            return qdd, lam * c.gradient_norm, tau, command.push(0.0) if command.direction is not None else 0.0
        qdd0, lam0, c = constrained_acceleration(robot, surface, q, v, command.tau, stiffness, damping, friction,
                                                 direction)
        qdd1, lam1, _ = constrained_acceleration(robot, surface, q, v, command.tau + command.direction, stiffness,
                                                 damping, friction, direction, c)
        f0, response = lam0 * c.gradient_norm, (lam1 - lam0) * c.gradient_norm
        push = command.solve(f0, response)
        return qdd0 + push * (qdd1 - qdd0), f0 + response * push, command.tau + command.direction * push, push

    def derivative(self, i: int, surface, q: np.ndarray, v: np.ndarray, x: np.ndarray, r: tuple):
        """qdd and the controller's state rate at one instant."""
        qdd, force, _, push = self.dynamics(i, surface, q, v, x, r)
        return qdd, self.law.rate(r[0], r[1], q, v, x, force, push)

    def rk4(
        self, i: int, surface, q: np.ndarray, v: np.ndarray, x: np.ndarray, h: float, r0: tuple, rm: tuple, r1: tuple
    ):
        """One classical Runge-Kutta step of length h, the reference at its start, middle and end."""
        # q + h v is pin.integrate since Robot has nq == nv
        a1, y1 = self.derivative(i, surface, q, v, x, r0)
        q2, v2, x2 = q + 0.5 * h * v, v + 0.5 * h * a1, x + 0.5 * h * y1
        a2, y2 = self.derivative(i, surface, q2, v2, x2, rm)
        q3, v3, x3 = q + 0.5 * h * v2, v + 0.5 * h * a2, x + 0.5 * h * y2
        a3, y3 = self.derivative(i, surface, q3, v3, x3, rm)
        q4, v4, x4 = q + h * v3, v + h * a3, x + h * y3
        a4, y4 = self.derivative(i, surface, q4, v4, x4, r1)
        return (q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4), v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
                x + h / 6.0 * (y1 + 2.0 * y2 + 2.0 * y3 + y4))

    def partial(self, i: int, surface, q: np.ndarray, v: np.ndarray, x: np.ndarray, f0: float, f1: float):
        """One RK4 step over the fractions [f0, f1] of interval i."""
        r0, rm, r1 = self.stages_at(i, np.array([f0, 0.5 * (f0 + f1), f1]))
        return self.rk4(i, surface, q, v, x, (f1 - f0) * self.span[i], r0, rm, r1)

    # ----------------------------------------------------------------------- events and samples
    def touch_down(self, i: int, surface, q: np.ndarray, v: np.ndarray, t: float, s: float) -> np.ndarray:
        """The impact (2.7) where the tool meets ``surface``; the entry recorded."""
        robot = self.robot
        p = robot.frame_position(q)
        p_dot = robot.frame_jacobian(q) @ v
        formula = entry_impulse(robot, surface, q, p_dot)
        v_after, xi = impact(robot, surface, q, v)
        speed = max(0.0, -float(surface.normal(p) @ p_dot))
        self.entries.append(
            Entry(float(t), float(s), xi, formula, float(surface.phi(p)), speed, float(t - self.entry_time[i]))
        )
        return v_after

    def touch_down_within(self, i: int, k: int, target, q0: np.ndarray, v0: np.ndarray, x0: np.ndarray):
        """Step k of interval i again, from its start (q0, v0, x0), cut where the free tool meets ``target``.

        The meeting point by bisection on the step's fraction; the impact (2.7) there, then the
        rest of the step in contact. Returns q, v, x at the step's end.
        """
        frac = self.fraction[self.offset[i] : self.offset[i + 1]]
        f0, f1 = frac[2 * k], frac[2 * k + 2]
        lo, hi = 0.0, 1.0
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            qm, _, _ = self.partial(i, None, q0, v0, x0, f0, f0 + mid * (f1 - f0))
            lo, hi = (mid, hi) if _distance(target, self.robot.frame_position(qm)) > 0.0 else (lo, mid)
        fc = f0 + hi * (f1 - f0)
        qc, vc, xc = self.partial(i, None, q0, v0, x0, f0, fc)
        plan = self.plan
        vc = self.touch_down(i, target, qc, vc, plan.t_grid[i] + fc * self.span[i],
                             float(plan.states(np.array([i]), np.array([fc]))["s"][0]))
        return self.partial(i, target, qc, vc, xc, fc, f1)

    def record(self, i: int, j: int, surface, q: np.ndarray, v: np.ndarray, x: np.ndarray) -> float:
        """Append the sample at stage j of interval i; return its normal force (0 in free flight)."""
        control, contact = self.control, self.contact
        p = self.robot.frame_position(q)
        k = self.at(i, j)
        p_planned = self.planned_tool[k]
        _, force, tau, _ = self.dynamics(i, surface, q, v, x, self.stage(i, j), exact=True)
        if surface is not None:
            phi, free_phi = float(surface.phi(p)), np.inf  # phi(H(q)), as contact_row gives it
        else:
            phi = 0.0
            free_phi = min((_distance(surf, p) for surf in self.obstacles), default=np.inf)
        self.rows.append(
            (control.t[k], q.copy(), v.copy(), p, p_planned, control.q[k], surface is not None, phi, force,
             control.force[k] if contact[i] else 0.0, free_phi, bool(contact[i]), tau, control.normal[k])
        )
        return force

    # ----------------------------------------------------------------------- the run
    def integrate(self, until: float | None) -> None:
        """Interval by interval, the contact schedule's, until ``until`` (s) or the plan's end."""
        plan, robot, contact, surfaces = self.plan, self.robot, self.contact, self.surfaces
        q = self.control.q[0].copy()
        v = self.control.qd[0].copy()
        x = self.law.initial()
        touching = None  # the surface the tool is on, or None in free flight
        self.record(0, 0, touching, q, v, x)
        for i in range(self.n):
            if until is not None and plan.t_grid[i] >= until:
                break
            entering = contact[i] and (i == 0 or not contact[i - 1])
            if entering and touching is None and _distance(surfaces[i], robot.frame_position(q)) <= TOUCH_DISTANCE:
                touching = surfaces[i]
                v = self.touch_down(i, touching, q, v, plan.t_grid[i], plan.gridpoints[i])
            if touching is not None and contact[i]:
                touching = surfaces[i]  # contact pieces in a row (strokes, fillets) may each have a surface
            if not contact[i] and i > 0 and contact[i - 1]:  # the planned exit: the schedule's
                if touching is None:
                    self.missed.append(float(self.entry_time[i - 1]))
                touching = None
            try:
                with np.errstate(over="raise", invalid="raise"):  # an overflow here is the run diverging: refused
                    q, v, x, touching = self.interval(i, q, v, x, touching)
            except FloatingPointError:
                where = f"in contact, friction mu = {self.mu[i]:g}" if self.contact[i] else "in free flight"
                raise SimulationDiverged(self.diverged(i), float(plan.t_grid[i]), where,
                                         {"integrator": self.integrator()}) from None
        else:
            if contact[-1] and touching is None:
                self.missed.append(float(self.entry_time[-1]))

    def interval(self, i: int, q: np.ndarray, v: np.ndarray, x: np.ndarray, touching):
        """The RK4 steps of interval i from (q, v, x), a touch-down within a step where the free
        tool goes through the coming surface, a lift-off where an early contact pulls away.
        Returns q, v, x and the surface touched at the interval's end."""
        h = self.span[i] / self.steps[i]
        self.max_step = max(self.max_step, float(h))
        for k in range(self.steps[i]):
            q0, v0, x0 = q, v, x
            q, v, x = self.rk4(i, touching, q, v, x, h, self.stage(i, 2 * k), self.stage(i, 2 * k + 1),
                               self.stage(i, 2 * k + 2))
            target = self.coming[i]
            free = touching is None and target is not None
            if free and _distance(target, self.robot.frame_position(q)) < -TOUCH_DISTANCE:
                # the free tool went through the surface within this step: touch down where it met it
                q, v, x = self.touch_down_within(i, k, target, q0, v0, x0)
                touching = target
            force = self.record(i, 2 * k + 2, touching, q, v, x)
            x = self.law.update(self.control, self.at(i, 2 * k + 2), q, v, x, force)
            if touching is not None and not self.contact[i] and force < -CONTACT_LOSS_TOLERANCE:
                touching = None  # an early touch-down the free motion pulls away from: the tool lifts off
        return q, v, x, touching

    def diverged(self, i: int) -> str:
        """The refusal of a run whose state overflowed in interval i: where, with what steps, what to change."""
        t0, t1 = self.plan.t_grid[i], self.plan.t_grid[i + 1]
        where = f"in contact, friction mu = {self.mu[i]:g}" if self.contact[i] else "in free flight"
        steps = int(self.steps[i])
        return (
            f"the simulation diverged between t = {t0:.4g} and {t1:.4g} s ({where}): the robot's state overflowed "
            f"with {steps} RK4 step{'s' if steps > 1 else ''} of {self.span[i] / steps:.3g} s there; take more "
            f"steps (--substeps, at most {MAX_STEPS}) or a finer grid (--gridpoints)"
        )

    def integrator(self) -> dict:
        """The integrator's settings as a report gives them (a diverged run's, with no report)."""
        return _integrator(self.substeps, int(self.steps.max(initial=self.substeps)), self.refine, self.max_step,
                           self.baumgarte)

    def simulation(self) -> Simulation:
        """The samples as a :class:`Simulation`, with the run's settings and the controller's events."""
        plan, perturbation = self.plan, self.perturbation
        cols = list(zip(*self.rows))
        t, qs, vs, ps, pps, qps = (np.array(c) for c in cols[:6])
        flags, phis, forces, requested, free_phis, planned, torques, normals = (np.array(c) for c in cols[6:])
        return Simulation(t, qs, vs, ps, pps, qps, flags.astype(bool), phis, forces, requested, free_phis,
                          self.entries, self.substeps, self.baumgarte, self.max_step,
                          [float(m) for m in _piece_friction(plan, perturbation)],
                          perturbation, self.missed, planned.astype(bool), torques, normals, plan.real_torque_limit,
                          self.controller.describe(), self.law.events(), int(self.steps.max(initial=self.substeps)),
                          self.refine)


def _integrator(substeps: int, most_steps: int, refine: int, max_step: float, baumgarte: float) -> dict[str, Any]:
    """The integrator's settings as a report gives them (a run's, and a diverged run's, which has no report)."""
    return {"method": "RK4", "steps_per_interval": substeps, "most_steps_per_interval": max(most_steps, substeps * refine),
            "refine": refine, "max_step": max_step, "baumgarte_omega": baumgarte}


def steps_per_interval(
    robot, q: np.ndarray, span: np.ndarray, contact: np.ndarray, substeps: int, baumgarte: float,
    law: FeedbackLaw, controller: Controller,
) -> np.ndarray:
    r"""RK4 steps for each interval of the plan: ``substeps``, or more where a stiff term needs them.

    RK4 stays stable for :math:`|\lambda| h` up to about 2.8: :data:`MAX_BAUMGARTE_STEP` is kept for
    Baumgarte's term in contact (:math:`\lambda = -\omega`, a double root), which only holds the
    tool on the constraint; the feedback, which shapes the motion, keeps :data:`FEEDBACK_STEP`, where
    RK4's error in :math:`e^{\lambda h}` is 3e-4 of it (at 1.7 a SIGMA impedance run ended 0.18 mm off
    the plan, at 0.42 2e-7 m): for the feedback's
    linear part :math:`\ddot e = -M^{-1} (K e + D \dot e)` (K, D its joint stiffness and damping about
    the plan, :meth:`FeedbackLaw.joint_gains`; the eigenvalues of :math:`[[0, I], [-M^{-1} K, -M^{-1} D]]`
    with M at the interval's start), and for the controller's own state
    (:meth:`FeedbackLaw.fastest_rate`: a sensor filter's pole). More than :data:`MAX_STEPS` a step is
    refused, and so is a count floating point cannot hold (a gain so large its mode or its count is inf).
    """
    own = np.full(span.shape, float(law.fastest_rate()))
    joint = np.zeros(span.shape)
    n = robot.nq
    stiffness, damping = law.joint_gains(q[0]) if q.size else (np.zeros((n, n)), np.zeros((n, n)))
    if stiffness.any() or damping.any():
        for i, qi in enumerate(q):
            stiffness, damping = law.joint_gains(qi)
            inverse = np.linalg.inv(pin.crba(robot.model, robot.data, qi))
            with np.errstate(over="ignore", invalid="ignore"):  # a gain near 1e308: inf, refused below
                system = np.block([[np.zeros((n, n)), np.eye(n)], [-inverse @ stiffness, -inverse @ damping]])
            joint[i] = _fastest_mode(system)
    fastest = np.maximum(own, joint)
    fastest[np.isnan(fastest)] = np.inf  # a mode that could not be computed: refused below
    stabilised = np.where(contact, baumgarte, 0.0)
    with np.errstate(over="ignore", invalid="ignore"):  # the counts in floating point: inf where they overflow
        held, followed = stabilised * span / MAX_BAUMGARTE_STEP, fastest * span / FEEDBACK_STEP
        needed = np.ceil(np.maximum(held, followed))
    needed[np.isnan(needed)] = 0.0  # an inf rate x a zero-length interval: no steps to take
    wanted = np.maximum(float(substeps), needed)
    if not np.all(wanted <= MAX_STEPS):
        i = int(np.argmax(wanted))
        if held[i] >= followed[i]:
            what, remedy = f"the Baumgarte term (omega = {baumgarte:g} 1/s)", "a smaller omega (--baumgarte)"
            fastest[i] = stabilised[i]
        else:
            what, remedy = controller.stiff_part(own_state=own[i] >= joint[i])
        rate = f"{fastest[i]:.3g} 1/s" if np.isfinite(fastest[i]) else f"above {np.finfo(float).max:.2g} 1/s"
        if np.isfinite(wanted[i]):
            count = f"{wanted[i]:.0f}" if wanted[i] < 1e15 else f"{wanted[i]:.3g}"
            take = f"{count} RK4 steps in an interval of {span[i]:.3g} s"
        else:
            take = f"more RK4 steps in an interval of {span[i]:.3g} s than floating point can count"
        raise SolverError(
            f"{what} is too stiff for this plan's intervals: its fastest mode, {rate}, would take {take} "
            f"(at most {MAX_STEPS}); use {remedy} or a finer grid (--gridpoints)"
        )
    return wanted.astype(int)


def _fastest_mode(system: np.ndarray) -> float:
    """The largest |eigenvalue| of ``system`` (1/s); inf where its entries are not finite (a gain beyond range)."""
    if not np.isfinite(system).all():
        return np.inf
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.abs(np.linalg.eigvals(system)).max())


def _piece_friction(plan: ContourPlan, perturbation: Perturbation) -> list[float]:
    """The Coulomb coefficient of each contact piece in the simulated world: the plan's, or the perturbation's."""
    return [law.friction if perturbation.friction is None else perturbation.friction for law in plan.laws]


def _distance(surface, p: np.ndarray) -> float:
    """phi / |D|: the first-order distance of p from the surface (m), negative inside."""
    return float(surface.phi(p)) / float(np.linalg.norm(surface.gradient(p)))


def _moved_surfaces(plan: ContourPlan, contact: np.ndarray, perturbation: Perturbation) -> tuple[list, list]:
    """The contact surface of each interval (None on free ones), and the parts' surfaces (bodies), moved.

    Each contact curve's part moves rigidly by the perturbation's placement at the curve's first
    entry (its offset along the normal there, its tilt about the line through it): its mesh and
    all its pieces' ribbons alike.
    """
    cartesian = plan.joint_path.cartesian
    pieces = [j for j, surf in enumerate(cartesian.surfaces) if surf is not None]
    group = dict(zip(pieces, cartesian.groups))
    placements: dict[int, Placement] = {}
    for j in pieces:  # in path order: a curve's first piece comes first
        if group[j] in placements:
            continue
        start = cartesian.segments[j].s_start
        entry = cartesian.evaluate([start], 0, "right")[0]
        tangent = cartesian.evaluate([start], 1, "right")[0]
        placements[group[j]] = perturbation.placement(cartesian.surfaces[j], entry, tangent)
    moved = {j: perturbation.move(cartesian.surfaces[j], placements[group[j]]) for j in pieces}
    index = cartesian.segment_index(plan.gridpoints[:-1], "right")
    per_interval = [moved[int(j)] if c else None for j, c in zip(index, contact)]
    bodies = [perturbation.move(body, placements[k]) if k in placements else body
              for k, body in enumerate(cartesian.bodies)]
    return per_interval, bodies


def _entry_times(t: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """For each interval (start times ``t``), the planned entry time of its contact piece, or of the next one
    on a free interval (what a touch-down there is early or late for; 0 after the last)."""
    out = np.zeros(t.size)
    start = 0.0
    for i in range(t.size):  # contact intervals: their piece's start
        if contact[i] and (i == 0 or not contact[i - 1]):
            start = t[i]
        out[i] = start
    coming = 0.0
    for i in range(t.size - 1, -1, -1):  # free intervals: the next piece's start
        if contact[i] and (i == 0 or not contact[i - 1]):
            coming = t[i]
        if not contact[i]:
            out[i] = coming
    return out


def _coming_surfaces(surfaces: list) -> list:
    """For each interval, the surface of its own contact piece or of the next one (None after the last)."""
    out: list = [None] * len(surfaces)
    upcoming = None
    for i in range(len(surfaces) - 1, -1, -1):
        upcoming = surfaces[i] if surfaces[i] is not None else upcoming
        out[i] = upcoming
    return out


def _planned_headings(plan: ContourPlan, s: np.ndarray, start: np.ndarray, rough: np.ndarray) -> np.ndarray:
    """Unit P'(s) at the RK stages' planned s, shape (N, 3), where there is friction (``rough``; else 0).

    The direction the plan slides in, used only where the simulated tool is at rest. A stage at its
    interval's start (``start``) is a right-hand limit, the others left-hand limits.
    """
    out = np.zeros(s.shape + (3,))
    if rough.any():
        cartesian = plan.joint_path.cartesian
        out[rough] = cartesian.evaluate(s[rough], 1, ~start[rough])  # True: a left-hand limit
        out[rough] /= np.linalg.norm(out[rough], axis=-1, keepdims=True)
    return out
