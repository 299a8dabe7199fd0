r"""The third-order optimum against an independent program, written apart from the planner.

SIGMA's Case 1 with a jerk limit J: the tool stops at the entry and the exit (kinks), so its
contact arc is a rest-to-rest piece of its own, pressing 1 N with |T_i| <= 1. Here that piece is
solved in the time domain, sharing nothing with the planner (its path-domain program on the
grid, its law and rows): the path, the robot and the surface come from :mod:`tests.independent`
(the task file by tomllib, Pinocchio's ``crba``, ``rnea`` and frame Jacobian), and the program is
a direct multiple shooting in CasADi, solved by IPOPT:

- N segments of equal duration h = T / N, T free; the state (s, sd, sdd), the jerk of s
  constant on each segment, so each step is the exact cubic;
- at both ends of each segment and at its middle: the torque (2.1)
  :math:`T = M \ddot q + g - J^T n f` within 1, and the joint jerk
  :math:`\dddot q = P' \dddot s + 3 P'' \dot s \ddot s + P''' \dot s^3` within J, with
  q = (x, y) of P(s) on the circle (5.6), P''' = -P' / r^2;
- rest at both ends of the arc; the cost T.

The planner's contact duration at its default grid is within :data:`TOLERANCE` of it (both
discretizations converge: measured, the program gives 2.489447 s on 200 segments and 2.489067 s
on 400, second order in h: 2.48894 s extrapolated; the planner 2.489316 s at its default grid,
1.5e-4 above, and 2.488972 s on 3000 gridpoints, 1.3e-5). Without the contact term the program is
far off (1.21 s), so the comparison sees the force.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests import independent

casadi = pytest.importorskip("casadi")

SIGMA_CASE1 = independent.Path(__file__).resolve().parents[1] / "robots" / "sigma" / "case1.toml"
JERK = 5.0
SEGMENTS = 400
#: The planner's default grid error (tests/test_third_order.py's DEFAULT_GRID_ERROR) and the program's.
TOLERANCE = 1e-3


def contact_arc_time(jerk: float, force_scale: float = 1.0, segments: int = SEGMENTS) -> float:
    """The minimum time of Case 1's contact arc, rest to rest, under |T_i| <= limit and |q'''_i| <= jerk."""
    task = independent.read_task(SIGMA_CASE1)
    model = independent.load_model(task)
    arc = next(piece for piece in task.path.pieces if piece.contact)
    # SIGMA is a Cartesian robot: M, g and the tool's Jacobian are constant (checked at two points)
    points = [arc.position(np.array([s]))[0][:2] for s in (arc.s_start, arc.s_end)]
    M, g, Jt = (
        [independent.mass_matrix(model, q) for q in points],
        [np.asarray(independent.pin.rnea(model.model, model.data, q, np.zeros(2), np.zeros(2))) for q in points],
        [independent.tool_jacobian(model, q)[:3] for q in points],
    )
    for values in (M, g, Jt):
        np.testing.assert_allclose(values[0], values[1], atol=1e-12)
    M, g, Jt = M[0], g[0], Jt[0]
    for s in np.linspace(arc.s_start, arc.s_end, 5):  # q = (x, y) of P(s): the tool is at P
        q = arc.position(np.array([s]))[0][:2]
        np.testing.assert_allclose(independent.tool_pose(model, q).translation[:2], q, atol=1e-12)

    # the circle (5.6) as the independent path builds it, recovered from its own samples
    p0, t0 = arc.position(np.array([arc.s_start]))[0], arc.velocity(np.array([arc.s_start]))[0]
    curvature = arc.acceleration(np.array([arc.s_start]))[0]
    radius = 1.0 / np.linalg.norm(curvature)
    center = p0 + curvature * radius**2
    u, v = (p0 - center) / radius, t0
    length = arc.s_end - arc.s_start
    f = task.normal_force * force_scale
    limit = model.torque_limit

    def circle(s):
        phi = s / radius
        position = center[:2] + radius * (casadi.cos(phi) * u[:2] + casadi.sin(phi) * v[:2])
        tangent = -casadi.sin(phi) * u[:2] + casadi.cos(phi) * v[:2]
        normal = (position - center[:2]) / radius  # outward: free space outside the cylinder
        return tangent, -normal / radius, -tangent / radius**2, normal

    def rows(s, sd, sdd, sddd):
        d1, d2, d3, n = circle(s)
        qdd = d1 * sdd + d2 * sd**2
        torque = casadi.mtimes(casadi.DM(M), qdd) + casadi.DM(g) - f * casadi.mtimes(casadi.DM(Jt[:2].T), n)
        jerk_q = d1 * sddd + 3 * d2 * sd * sdd + d3 * sd**3
        return torque, jerk_q

    # one segment as a function (SX), mapped over all of them: the program's graph stays small
    x, j, h = casadi.SX.sym("x", 3), casadi.SX.sym("j"), casadi.SX.sym("h")

    def at(tau):
        return casadi.vertcat(x[0] + x[1] * tau + x[2] * tau**2 / 2 + j * tau**3 / 6,
                              x[1] + x[2] * tau + j * tau**2 / 2, x[2] + j * tau)

    sampled = [rows(*casadi.vertsplit(at(tau)), j) for tau in (0.0, 0.5 * h, h)]
    segment = casadi.Function("segment", [x, j, h], [at(h), casadi.vertcat(*[t for t, _ in sampled]),
                                                     casadi.vertcat(*[q for _, q in sampled])])
    opti = casadi.Opti()
    T = opti.variable()
    X = opti.variable(3, segments + 1)  # s, sd, sdd
    U = opti.variable(1, segments)  # the jerk of s on each segment
    ends, torques, jerks = segment.map(segments)(X[:, :segments], U, T / segments)
    opti.minimize(T)
    opti.subject_to(opti.bounded(0.1, T, 100.0))
    opti.subject_to(X[:, 0] == casadi.DM([0.0, 0.0, 0.0]))
    opti.subject_to(X[:, segments] == casadi.DM([length, 0.0, 0.0]))
    opti.subject_to(X[:, 1:] == ends)
    bound = np.tile(limit, 3)[:, None] * np.ones((1, segments))
    opti.subject_to(opti.bounded(-bound, torques, bound))
    opti.subject_to(opti.bounded(-jerk, casadi.vec(jerks), jerk))
    opti.subject_to(X[1, :] >= 0.0)
    # a first guess that is no plan of the planner's: a smooth rest-to-rest profile over 3 s
    guess = 3.0
    tau = np.linspace(0.0, 1.0, segments + 1)
    opti.set_initial(T, guess)
    opti.set_initial(X[0, :], length * (10 * tau**3 - 15 * tau**4 + 6 * tau**5))
    opti.set_initial(X[1, :], length / guess * (30 * tau**2 - 60 * tau**3 + 30 * tau**4))
    opti.set_initial(X[2, :], length / guess**2 * (60 * tau - 180 * tau**2 + 120 * tau**3))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-10, "max_iter": 3000, "sb": "yes"})
    solution = opti.solve()
    return float(solution.value(T))


@pytest.fixture(scope="module")
def reference():
    return contact_arc_time(JERK)


def test_the_planners_jerk_limited_contact_arc_is_the_independent_optimum(reference):
    from toppra_contact import load_task, plan_contour

    plan = plan_contour(dataclasses.replace(load_task(SIGMA_CASE1), jerk_limit=np.full(2, JERK)))
    assert plan.durations["contact"] == pytest.approx(reference, rel=TOLERANCE)


def test_the_independent_program_converges_and_sees_the_force(reference):
    """Half the segments move it by far less than the tolerance; without the force it is another motion."""
    coarse = contact_arc_time(JERK, segments=SEGMENTS // 2)
    assert coarse == pytest.approx(reference, rel=0.25 * TOLERANCE)
    no_force = contact_arc_time(JERK, force_scale=0.0)
    assert abs(no_force - reference) > 10 * TOLERANCE * reference
