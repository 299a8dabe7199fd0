"""Tool tilt: the CAM lead and side angles, in closed form and on the planned UR5.

The closed form: with the feed direction T, the normal n and B = n x T, the tool
axis (up the tool) is a = sin(lead) T - cos(lead) sin(side) B + cos(lead) cos(side) n
and the tool z-axis is -a (geometry/orientation.py). On the UR5's table stroke
T = +y, n = +z, so a = (cos lead sin side, sin lead, cos lead cos side), checked
against Pinocchio's frame rotation of the planned q on every dense contact sample.
Rates: as in test_orientation.py, against finite differences of R and w.
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import GeometryError, check_plan, contour_path, load_task, plan_contour
from toppra_contact.analysis.checks import CHECK_TOLERANCES
from toppra_contact.cli import main
from toppra_contact.constraints.limits import joint_limits
from toppra_contact.geometry.fitted import FittedSegment
from toppra_contact.geometry.orientation import MAX_TILT, contact_frame, orientation_path, unit_jet
from toppra_contact.geometry.path import ContactCurve, ContourPath, multi_contour_path
from toppra_contact.geometry.ribbon import RibbonSurface
from toppra_contact.geometry.segments import HelixSegment, PolynomialSegment, Segment
from toppra_contact.geometry.surfaces import Cylinder, Plane, Sphere

from .conftest import ARM_GRIDPOINTS, ROOT, UR5_TASK, panda_ring_text
from .test_orientation import CASES, R0, assert_c1_at, assert_rates_are_the_derivatives, rate_fd

TILTS = [(5.0, 0.0), (0.0, 5.0), (5.0, 3.0)]


def cam_axis(lead_deg, side_deg, T, n):
    """The CAM tool axis a (N, 3) from the feed direction T and normal n (N, 3): the closed form."""
    lead, side = np.radians(lead_deg), np.radians(side_deg)
    B = np.cross(n, T)
    return np.sin(lead) * T - np.cos(lead) * np.sin(side) * B + np.cos(lead) * np.cos(side) * n


def tilted(task, lead_deg, side_deg):
    return dataclasses.replace(task, tilt=(np.radians(lead_deg), np.radians(side_deg)))


@pytest.fixture(scope="module")
def ur5_tilted_plans():
    task = load_task(UR5_TASK)
    return {tilt: plan_contour(tilted(task, *tilt), ARM_GRIDPOINTS) for tilt in TILTS}


# --- the planned UR5 ---------------------------------------------------------------------------


@pytest.mark.parametrize("tilt", TILTS)
def test_planned_tool_axis_is_the_cam_axis(ur5_tilted_plans, tilt):
    plan = ur5_tilted_plans[tilt]
    samples = plan.sample()
    robot = plan.joint_path.robot
    contact = np.flatnonzero(samples["in_contact"])
    assert contact.size > 300
    R = np.array([robot.frame_rotation(q) for q in samples["q"][contact]])  # Pinocchio's oMf
    lead, side = np.radians(tilt)
    axis = np.array([np.cos(lead) * np.sin(side), np.sin(lead), np.cos(lead) * np.cos(side)])
    np.testing.assert_allclose(R[:, :, 2], np.tile(-axis, (contact.size, 1)), atol=1e-9)
    # on a straight stroke the feed does not turn, so neither does the tool about its axis
    np.testing.assert_allclose(R, np.tile(R[0], (contact.size, 1, 1)), atol=1e-9)


@pytest.mark.parametrize("tilt", TILTS)
def test_tilted_plan_passes_the_dense_checks(ur5_tilted_plans, ur5_plan, tilt):
    plan = ur5_tilted_plans[tilt]
    checks = check_plan(plan)
    for key, bound in CHECK_TOLERANCES.items():
        assert checks[key] <= bound, (key, checks[key])
    # a few degrees of tilt move the wrist a little: tf within a few percent of the untilted plan's
    # (+1.6 %, -3.1 %, -0.5 % at 400 gridpoints)
    assert plan.tf == pytest.approx(ur5_plan.tf, rel=0.05)
    assert plan.joint_path.orientation.tilt == pytest.approx(np.radians(tilt))


def test_tilt_with_a_stop_at_entry_and_exit():
    """A line approach stops at the entry: the approach has already turned the tool, no turn in place."""
    task = dataclasses.replace(tilted(load_task(UR5_TASK), 5.0, 3.0), approach="line")
    plan = plan_contour(task, 200)
    checks = check_plan(plan)
    for key, bound in CHECK_TOLERANCES.items():
        assert checks[key] <= bound, (key, checks[key])
    orientation = plan.joint_path.orientation
    for s in plan.joint_path.cartesian.contact_intervals[0]:
        left, _, _ = orientation.evaluate(np.array([s]), "left")
        right, _, _ = orientation.evaluate(np.array([s]), "right")
        np.testing.assert_allclose(left, right, atol=1e-14)


# --- the orientation path on every surface -------------------------------------------------------


def build(name, tilt_deg, approach="quadratic"):
    surface, start, entry, exit, end = CASES[name]
    path = contour_path(surface, start, entry, exit, end, approach)
    return path, orientation_path(path, "normal", R0, np.radians(tilt_deg))


def frame(path, surface, s):
    """[T, B, n] from the path's tangent and the surface's normal, independently of orientation.py."""
    T = path(s, 1)
    T = T / np.linalg.norm(T, axis=1, keepdims=True)
    n = surface.normal(path(s))
    return np.stack([T, np.cross(n, T), n], axis=-1)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("tilt", TILTS + [(-20.0, 12.0)])
def test_tool_axis_is_the_cam_axis_and_its_roll_follows_the_feed(name, tilt):
    path, orient = build(name, tilt)
    surface = path.surfaces[1]
    s1, s2 = path.contact_intervals[0]
    s = np.linspace(s1, s2, 301)
    R, _, _ = orient.evaluate(s)
    F = frame(path, surface, s)
    np.testing.assert_allclose(R[:, :, 2], -cam_axis(*tilt, F[:, :, 0], F[:, :, 2]), atol=1e-12)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.tile(np.eye(3), (s.size, 1, 1)), atol=1e-13)
    K = np.einsum("nji,njk->nik", F, R)  # the tool in the contact frame's axes: constant
    np.testing.assert_allclose(K, np.tile(K[0], (s.size, 1, 1)), atol=1e-12)
    # at entry: R0 turned by the smallest rotation that brings z onto -a
    axis = pin.log3(R[0] @ R0.T)
    np.testing.assert_allclose(axis @ R0[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(axis @ R[0][:, 2], 0.0, atol=1e-12)


@pytest.mark.parametrize("name", list(CASES))
def test_zero_tilt_is_the_untilted_orientation(name):
    """On the surfaces' own curves the whole contact frame turns with the normal: roll kept = roll following."""
    path, orient = build(name, (0.0, 0.0))
    untilted = orientation_path(path, "normal", R0)
    s = np.linspace(*path.path_interval, 401)
    for a, b in zip(orient.evaluate(s), untilted.evaluate(s)):
        np.testing.assert_allclose(a, b, atol=1e-12)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("approach", ["quadratic", "line"])
def test_tilted_rates_are_the_derivatives_and_c1_at_tangent_breakpoints(name, approach):
    path, orient = build(name, (5.0, 3.0), approach)
    _, s1, s2, sf = path.breakpoints
    R, w, _ = orient.evaluate(np.array([0.0, sf]), "left")
    np.testing.assert_allclose(R, [R0, R0], atol=1e-12)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    assert_rates_are_the_derivatives(orient, (0.3 * s1, s1, 0.5 * (s1 + s2), s2, 0.5 * (s2 + sf)))
    assert_c1_at(orient, (s1, s2))  # where the contact begins and ends


def test_tilt_on_a_table_then_a_ball():
    """Two contacts: the tilted axis on each, C^1 through the transfer, the start orientation at both ends."""
    plane, ball = Plane([0, 0, 0.1], [0, 0, 1]), Sphere([0.45, 0.45, 0.1], 0.1)
    c = 0.1 * np.sqrt(0.5)
    curves = [ContactCurve(plane, [0.45, -0.1, 0.1], [0.45, 0.2, 0.1]),
              ContactCurve(ball, [0.45, 0.45 - c, 0.1 + c], [0.45, 0.45 + c, 0.1 + c])]
    path = multi_contour_path([0.40, -0.15, 0.3], curves, [0.45, 0.6, 0.35], "quadratic")
    orient = orientation_path(path, "normal", R0, np.radians((5.0, 3.0)))
    for (s1, s2), surface in zip(path.contact_intervals, (plane, ball)):
        s = np.linspace(s1, s2, 101)
        F = frame(path, surface, s)
        np.testing.assert_allclose(orient.evaluate(s)[0][:, :, 2], -cam_axis(5.0, 3.0, F[:, :, 0], F[:, :, 2]), atol=1e-12)
    breakpoints = path.breakpoints
    assert_rates_are_the_derivatives(orient, 0.5 * (breakpoints[:-1] + breakpoints[1:]))
    assert_c1_at(orient, breakpoints[1:-1])
    np.testing.assert_allclose(orient.evaluate(breakpoints[[0, -1]], "left")[0], [R0, R0], atol=1e-12)


# --- a curve that brings its own normal field (the general form F(s) K) --------------------------


class LatitudeCircle(Segment):
    """Unit-speed circle of latitude on a sphere (not a great circle: the feed turns about n as it goes)."""

    def __init__(self, sphere, height, theta, s_start):
        self.c, self.r = sphere.center, sphere.radius
        self.h, self.rho = height, np.sqrt(sphere.radius**2 - height**2)
        self.theta0, self.s_start = theta[0], s_start
        self.s_end = s_start + self.rho * (theta[1] - theta[0])

    def __call__(self, s, order=0):
        th = self.theta0 + (np.asarray(s, float).reshape(-1) - self.s_start) / self.rho
        k = 1.0 / self.rho
        phase = [np.cos(th), -np.sin(th), -np.cos(th), np.sin(th)]  # d^m cos / dth^m; sin is cos's third
        x, y = phase[order % 4], phase[(order + 3) % 4]
        p = self.rho * k**order * np.stack([x, y, np.zeros_like(th)], axis=1)
        if order == 0:
            p = p + self.c + [0.0, 0.0, self.h]
        return p

    def normal_derivatives(self, s):
        """n = (P - c)/r and its derivatives P'/r, P''/r (the sphere's exact normal)."""
        return tuple((self(s, m) - (self.c if m == 0 else 0.0)) / self.r for m in range(3))


class HelixWithNormals(HelixSegment):
    """The cylinder's helix, with P''' and its normal field: takes the general route."""

    def __call__(self, s, order=0):
        if order == 3:
            return -self.omega**2 * (super().__call__(s, 1) - self.rate * self.axis)
        return super().__call__(s, order)

    def normal_derivatives(self, s):
        radial = [super(HelixWithNormals, self).__call__(s, m) for m in range(3)]
        radial[0] = radial[0] - self.center
        radial[0] = radial[0] - np.outer(radial[0] @ self.axis, self.axis)
        radial[1] = radial[1] - self.rate * self.axis
        return tuple(x / self.radius for x in radial)


def latitude_path():
    sphere = Sphere([0.5, 0.0, 0.2], 0.15)
    circle = LatitudeCircle(sphere, 0.09, (-0.6, 0.7), 0.0)
    return ContourPath([circle], [sphere]), circle, sphere


@pytest.mark.parametrize("tilt", TILTS + [(0.0, 0.0)])
def test_general_form_on_a_latitude_circle(tilt):
    path, circle, sphere = latitude_path()
    orient = orientation_path(path, "normal", R0, np.radians(tilt))
    s = np.linspace(circle.s_start, circle.s_end, 201)
    R, w, dw = orient.evaluate(s)
    F = frame(path, sphere, s)
    np.testing.assert_allclose(R[:, :, 2], -cam_axis(*tilt, F[:, :, 0], F[:, :, 2]), atol=1e-12)
    K = np.einsum("nji,njk->nik", F, R)
    np.testing.assert_allclose(K, np.tile(K[0], (s.size, 1, 1)), atol=1e-12)
    assert_rates_are_the_derivatives(orient, s[1:-1:20], sides=("right",))
    # the feed turns about the normal (geodesic curvature h / (r rho)): the rate has a part along n
    np.testing.assert_allclose(np.sum(w * F[:, :, 2], axis=1), 0.09 / (0.15 * circle.rho), rtol=1e-12)


def test_general_form_equals_the_uniform_turn_on_a_helix():
    surface, start, entry, exit, end = CASES["cylinder"]
    path = contour_path(surface, start, entry, exit, end, "quadratic")
    helix = path.segments[1]
    general = HelixWithNormals(
        helix.center, helix.e1, helix.e2, helix.axis, helix.radius,
        (helix.theta0, helix.theta0 + helix.omega * helix.length), (helix.h0, helix.h0 + helix.rate * helix.length),
        helix.s_start,
    )
    path_general = ContourPath([path.segments[0], general, path.segments[2]], path.surfaces)
    s = np.linspace(*path.path_interval, 401)
    for tilt in TILTS:
        a = orientation_path(path, "normal", R0, np.radians(tilt)).evaluate(s)
        b = orientation_path(path_general, "normal", R0, np.radians(tilt)).evaluate(s)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_unit_jet_and_contact_frame_against_finite_differences():
    """Jets of a non-unit-speed cubic on a plane: T = P'/|P'| and its derivatives."""
    curve = PolynomialSegment(np.array([[0.4, 0.0, 0.1], [0.3, 0.5, 0.0], [0.8, -0.2, 0.0], [-0.6, 0.3, 0.0]]), 0.0, 0.5)
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    zero = np.zeros((3, 3))
    h = 1e-4
    s = np.array([0.2 - h, 0.2, 0.2 + h])
    T = unit_jet(curve(s, 1), curve(s, 2), curve(s, 3))
    np.testing.assert_allclose(T[1][1], (T[0][2] - T[0][0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(T[2][1], (T[0][2] - 2 * T[0][1] + T[0][0]) / h**2, atol=1e-5)
    F, w, dw = contact_frame(T, (n, zero, zero))
    np.testing.assert_allclose(pin.log3(F[2] @ F[0].T) / (2 * h), w[1], atol=1e-7)
    np.testing.assert_allclose((w[2] - w[0]) / (2 * h), dw[1], atol=1e-6)
    np.testing.assert_allclose(w[1][:2], 0.0, atol=1e-15)  # on a plane the frame turns about n only


# --- what a tilt refuses ---------------------------------------------------------------------------


def test_a_corner_between_two_contact_pieces_is_an_error_with_a_tilt():
    plane = Plane([0, 0, 0.1], [0, 0, 1])
    a, b, c = np.array([0.45, 0.0, 0.1]), np.array([0.45, 0.2, 0.1]), np.array([0.6, 0.3, 0.1])
    pieces = [PolynomialSegment.line([0.4, -0.05, 0.3], a, 0.0)]
    for p, q in ((a, b), (b, c)):
        pieces.append(PolynomialSegment.line(p, q, pieces[-1].s_end))
    pieces.append(PolynomialSegment.line(c, [0.5, 0.3, 0.3], pieces[-1].s_end))
    path = ContourPath(pieces, [None, plane, plane, None])
    orientation_path(path, "normal", R0)  # untilted, the roll is kept: no turn at the corner
    turn = np.degrees(np.arccos((b - a) @ (c - b) / np.linalg.norm(b - a) / np.linalg.norm(c - b)))  # 56.3
    with pytest.raises(GeometryError, match=rf"tilt at the corner s = {pieces[1].s_end:.6g} m: .* turn in place by {turn:.3g} degrees"):
        orientation_path(path, "normal", R0, np.radians([5.0, 0.0]))
    straight = ContourPath(
        [pieces[0], pieces[1], PolynomialSegment.line(b, [0.45, 0.35, 0.1], pieces[1].s_end),
         PolynomialSegment.line([0.45, 0.35, 0.1], [0.5, 0.3, 0.3], pieces[1].s_end + 0.15)],
        [None, plane, plane, None],
    )
    orient = orientation_path(straight, "normal", R0, np.radians([5.0, 3.0]))  # no corner: one roll throughout
    s = pieces[1].s_end
    np.testing.assert_allclose(orient.evaluate([s], "left")[0], orient.evaluate([s], "right")[0], atol=1e-15)


def test_a_curve_whose_feed_does_not_turn_with_the_normal_needs_its_normal_field():
    plane = Plane([0, 0, 0.1], [0, 0, 1])
    arc = PolynomialSegment(np.array([[0.45, 0.0, 0.1], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]), 0.0, 0.2)
    path = ContourPath([arc], [plane])
    with pytest.raises(GeometryError, match="does not turn with the surface normal"):
        orientation_path(path, "normal", R0, np.radians([5.0, 0.0]))


@pytest.mark.parametrize(
    "mode, tilt, match",
    [
        ("fixed", [5.0, 0.0], "a tilt applies to orientation 'normal' only"),
        ("normal", [MAX_TILT, 0.0], "tilt lead = 60 degrees: each tilt angle must be finite and of magnitude below 60"),
        ("normal", [0.0, -MAX_TILT], "tilt side = -60 degrees"),
        ("normal", [float("nan"), 0.0], "tilt lead = nan degrees"),
        ("normal", [5.0], "a tilt is two angles"),
    ],
)
def test_tilt_errors_through_the_api(mode, tilt, match):
    path, _ = build("plane", (0.0, 0.0))
    with pytest.raises(GeometryError, match=match):
        orientation_path(path, mode, R0, np.radians(tilt))
    orientation_path(path, "normal", R0, np.radians([MAX_TILT - 1e-6, 0.0]))  # just below: accepted


# --- fitted curves: the orientation follows the fit's own normal field ------------------------------

#: The UR5 part of robots/ur5/sand_raster.toml: a cylinder of radius 0.3 m along y, its top at z = 0.1 m.
PART_CENTRE, PART_RADIUS = np.array([0.5, 0.0, -0.2]), 0.3


def part_normal(p):
    """The analytic cylinder's normal at points (N, 3), not the mesh's nor the CAM file's."""
    radial = p - PART_CENTRE
    radial[:, 1] = 0.0
    return radial / np.linalg.norm(radial, axis=1, keepdims=True)


def part_stroke(count=30):
    """A CAM stroke across the part (the normal turns by 26 degrees), with its normals: (N, 6)."""
    u = np.linspace(0.0, 1.0, count)
    theta, y = -0.2 + 0.45 * u, 0.2 * u + 0.02 * np.sin(3.0 * u)
    normal = np.column_stack([np.sin(theta), np.zeros_like(u), np.cos(theta)])
    return np.column_stack([PART_CENTRE + [0.0, 0.0, 0.0] + PART_RADIUS * normal + np.outer(y, [0, 1, 0]), normal])


def fitted_task(tmp_path, kind, tilt):
    """The UR5 on the sand_raster part's mesh along part_stroke, or the Panda's ring (its second-order comparison)."""
    folder = ROOT / "robots" / ("ur5" if kind == "mesh" else "panda")
    name = "sand_raster" if kind == "mesh" else "polish_ring"
    text = (folder / f"{name}.toml").read_text() if kind == "mesh" else panda_ring_text()
    for line in ("tilt = [5, 0]", "corner_radius = 0.01"):
        text = "\n".join(row for row in text.splitlines() if not row.startswith(line))
    if kind == "mesh":
        (tmp_path / "sand_part.stl").write_bytes((folder / "sand_part.stl").read_bytes())
        np.savetxt(tmp_path / "sand_raster.csv", part_stroke(), delimiter=",", header="x,y,z,nx,ny,nz", comments="")
    else:
        (tmp_path / "polish_ring.csv").write_text((folder / "polish_ring.csv").read_text())
    if tilt is not None:
        lines = text.splitlines()
        at = next(k for k, line in enumerate(lines) if line.startswith('orientation = "normal"'))
        text = "\n".join(lines[: at + 1] + [f"tilt = [{tilt[0]}, {tilt[1]}]"] + lines[at + 1 :])
    task = tmp_path / f"{kind}.toml"
    task.write_text(text)
    return task


@pytest.fixture(scope="module", params=[("mesh", None), ("mesh", (5.0, 3.0)), ("sphere", None), ("sphere", (5.0, 3.0))])
def fitted_plan(request, tmp_path_factory):
    """A plan along a fitted curve through the command line, and its dense --out samples."""
    kind, tilt = request.param
    folder = tmp_path_factory.mktemp(f"fitted_{kind}")
    task = fitted_task(folder, kind, tilt)
    assert main(["plan", str(task), "--gridpoints", str(ARM_GRIDPOINTS), "--out", str(folder / "plan.npz")]) == 0
    return kind, tilt, load_task(task), dict(np.load(folder / "plan.npz"))


def test_tool_axis_along_a_fitted_curve_by_pinocchio(fitted_plan):
    """On every dense --out sample in contact: the tool z-axis of the planned q (Pinocchio's oMf) is -n, or -a tilted.

    n is the analytic surface's normal at the tool point (the sphere's; the cylinder the mesh was
    made from, which the CAM normals sample); T is the fitted path's feed direction at the sample's s.
    """
    kind, tilt, task, out = fitted_plan
    robot = task.load_robot()
    contact = np.flatnonzero(out["in_contact"])
    assert contact.size > 300
    rotations = np.array([robot.frame_rotation(q) for q in out["q"][contact]])
    tool = np.array([robot.frame_position(q) for q in out["q"][contact]])
    n = part_normal(tool) if kind == "mesh" else (tool - task.surface.center) / task.surface.radius
    # the mesh's contact normals are the spline through the CAM normals: the cylinder's to the fit's accuracy
    atol = 1e-5 if kind == "mesh" else 1e-9
    if tilt is None:
        np.testing.assert_allclose(rotations[:, :, 2], -n, atol=atol)
        return
    c = task.contacts[0]
    path = multi_contour_path(task.start, [ContactCurve(c.surface, c.entry, c.exit, c.direction, c.points, c.normals)],
                              task.end, task.approach)
    T = path(out["s"][contact], 1)
    T = T - np.sum(T * n, axis=1, keepdims=True) * n
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    np.testing.assert_allclose(rotations[:, :, 2], -cam_axis(*tilt, T, n), atol=atol)
    # the roll follows the feed: the tool's x-axis keeps its angle in the frame [T, B, n]
    x_in_frame = np.stack([np.sum(rotations[:, :, 0] * T, axis=1), np.sum(rotations[:, :, 0] * np.cross(n, T), axis=1)], axis=1)
    np.testing.assert_allclose(x_in_frame, np.tile(x_in_frame[0], (contact.size, 1)), atol=10 * atol)


def test_plan_along_a_fitted_curve_passes_the_dense_checks(fitted_plan):
    kind, _, task, out = fitted_plan
    contact = out["in_contact"].astype(bool)
    force = 20.0 if kind == "mesh" else 10.0  # the task files' [contact] normal_force
    assert np.abs(out["normal_force"][contact] - force).max() < 1e-9 * force
    # the CLI's exit status 0 (asserted in the fixture) is the dense checks passed; the torques again here
    limits = joint_limits(task.load_robot(), task.torque_limit, task.velocity_limit, task.acceleration_limit)
    assert np.all(np.abs(out["tau"]) <= limits.torque * (1.0 + 1e-6))


def fitted_curves():
    """(name, curve, surface for phi) on a sphere, a torus and a mesh (the spline and its CAM normals)."""
    from .test_parts import SURFACES

    curves = []
    for name in ("sphere", "torus"):
        surface, points = SURFACES[name]
        curves.append((name, FittedSegment(surface.project_many(points), surface.normal(points), surface, 0.1), surface))
    stroke = part_stroke()
    curves.append(("mesh", FittedSegment(stroke[:, :3], stroke[:, 3:], None, 0.1), None))
    return curves


@pytest.mark.parametrize("tilt", [None, (5.0, 3.0), (-20.0, 12.0)])
@pytest.mark.parametrize("name, curve, surface", fitted_curves(), ids=lambda x: x if isinstance(x, str) else "")
def test_orientation_along_a_fitted_curve(name, curve, surface, tilt):
    """R e_z = -n (or -a), R' = [w]x R and w' against finite differences of R and w, on a fitted piece alone."""
    path = ContourPath([curve], [surface if surface is not None else RibbonSurface(curve)])
    orient = orientation_path(path, "normal", R0, None if tilt is None else np.radians(tilt))
    s = np.linspace(curve.s_start, curve.s_end, 201)
    R, _, _ = orient.evaluate(s)
    n = curve.normals(s)[0]
    if surface is not None:
        np.testing.assert_allclose(n, surface.normal(curve(s)), atol=1e-12)  # the surface's own normal
    T = curve(s, 1)
    expected = n if tilt is None else cam_axis(*tilt, T, n)
    np.testing.assert_allclose(R[:, :, 2], -expected, atol=1e-12)
    if tilt is None:  # the roll kept: each R is the entry's turned by the smallest rotation from n(s_a) to n(s)
        turn = np.array([pin.log3(r @ R[0].T) for r in R[1:]])
        np.testing.assert_allclose(np.sum(turn * n[0], axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(np.sum(turn * n[1:], axis=1), 0.0, atol=1e-12)
    for at in s[5:-5:19]:
        fd, mid = rate_fd(orient, at, "right", 1e-5)
        _, w, dw = orient.evaluate(np.array([mid]))
        np.testing.assert_allclose(w[0], fd, atol=1e-7 * max(1.0, np.abs(w).max()))
        _, wa, _ = orient.evaluate(np.array([mid - 1e-5]))
        _, wb, _ = orient.evaluate(np.array([mid + 1e-5]))
        # the torus's Hessian is central differences of its gradient, its rate those of the Hessian: 1e-6
        np.testing.assert_allclose(dw[0], (wb[0] - wa[0]) / 2e-5, atol=(1e-5 if name == "torus" else 1e-6) * max(1.0, np.abs(dw).max()))


def test_fitted_great_circle_orientation_is_the_analytic_one():
    """Untilted and tilted, a curve fitted through 60 points of the Panda's great-circle arc turns the tool as the arc does."""
    surface, start, entry, exit, end = CASES["sphere"]
    analytic = contour_path(surface, start, entry, exit, end, "quadratic")
    s1, s2 = analytic.contact_intervals[0]
    points = analytic.evaluate(np.linspace(s1, s2, 60))
    fitted = multi_contour_path(start, [ContactCurve(surface, points[0], points[-1], points=points)], end, "quadratic")
    assert fitted.contact_intervals[0] == pytest.approx((s1, s2), abs=1e-9)
    s = np.linspace(s1, s2, 301)[1:-1]
    for tilt in (None, (5.0, 3.0)):
        a = orientation_path(analytic, "normal", R0, None if tilt is None else np.radians(tilt)).evaluate(s)
        b = orientation_path(fitted, "normal", R0, None if tilt is None else np.radians(tilt)).evaluate(s)
        for x, y, atol in zip(a, b, (1e-8, 1e-6, 1e-4)):
            np.testing.assert_allclose(y, x, atol=atol)


# --- fillet ends: the orientation smoothed so that corner_radius needs no stop ---------------------


@pytest.fixture(scope="module")
def raster_path(request):
    """The contour path of the plane raster (tests/test_parts.py, 2 cm fillets) or of the shipped mesh raster."""
    from .test_parts import raster_task

    task = raster_task(corner_radius=0.02)[0] if request.param == "plane" else load_task(ROOT / "robots" / "ur5" / "sand_raster.toml")
    c = task.contacts[0]
    curve = ContactCurve(c.surface, c.entry, c.exit, c.direction, c.points, c.normals, c.corner_radius)
    return multi_contour_path(task.start, [curve], task.end, task.approach), request.param


@pytest.mark.parametrize(
    "raster_path, tilt",
    [("plane", None), ("plane", (5.0, 0.0)), ("plane", (5.0, 3.0)), ("mesh", None), ("mesh", (5.0, 0.0))],
    indirect=["raster_path"],
)
def test_orientation_is_c1_through_fillet_ends(raster_path, tilt):
    """At each fillet end: R and w continuous, where the exact R's rate jumps; within l/2 of it R
    departs from the exact one by at most l |dw| / 16, reached at the end; elsewhere it is exact.
    w and w' against finite differences inside the windows.
    """
    path, name = raster_path
    orient = orientation_path(path, "normal", R0, None if tilt is None else np.radians(tilt))
    ends = orient.fillet_ends
    if tilt is None and name == "plane":  # the normal does not turn: nothing jumps, nothing is smoothed
        assert ends == []
        return
    fillet_ends = [b for (_, b), (c, _) in zip(path.contact_intervals[:-1], path.contact_intervals[1:]) if b == c]
    np.testing.assert_allclose([e.s for e in ends], fillet_ends, atol=0.0)
    assert len(ends) == (16 if name == "mesh" else 8)  # both ends of each fillet: 8 corners, 4
    assert_c1_at(orient, [e.s for e in ends])
    exact = [getattr(piece, "piece", piece) for piece in orient.pieces]
    s1, s2 = path.contact_intervals[0][0], path.contact_intervals[-1][1]
    s = np.union1d(np.linspace(s1, s2, 6001), [e.s for e in ends])
    index = path.segment_index(s, "right")
    R = orient.evaluate(s)[0]
    R_exact = np.empty_like(R)
    for k in np.unique(index):
        R_exact[index == k] = exact[k].evaluate(s[index == k])[0]
    angle = np.linalg.norm([pin.log3(a @ b.T) for a, b in zip(R, R_exact)], axis=1)
    outside = np.ones(s.size, dtype=bool)
    for e in ends:
        k = int(index[np.searchsorted(s, e.s)]) - 1  # the piece that ends at e.s
        (_, w_l, _), (_, w_r, _) = exact[k].evaluate(np.array([e.s])), exact[k + 1].evaluate(np.array([e.s]))
        np.testing.assert_allclose(w_r[0] - w_l[0], e.jump, atol=1e-12 * np.abs(e.jump).max())
        if tilt is not None:  # the feed frame's turn rate about n jumps by 1/r: 50 /m on the plane's 2 cm
            assert np.linalg.norm(e.jump) > (20.0 if name == "mesh" else 50.0 - 1e-9)
        if name == "plane":
            assert e.length == pytest.approx(0.01, abs=1e-15)  # min(r/2, the steps' 1 cm, the fillets' 3.1 cm)
            if tilt is not None:
                assert e.departure == pytest.approx(e.length / (16 * 0.02), rel=1e-9)  # 1/32 rad, 1.79 degrees
        assert e.departure == pytest.approx(e.length * np.linalg.norm(e.jump) / 16.0, rel=1e-15)
        window = np.abs(s - e.s) < e.length / 2
        outside &= ~window
        assert angle[window].max() <= e.departure * (1 + 1e-9)
        assert angle[s == e.s][0] == pytest.approx(e.departure, rel=1e-9)  # the largest, at the end
        # the smoothing's own rates against finite differences: the departure of the smoothed w, w'
        # from differences of R, w, less the exact piece's own (on a mesh stroke up to 2e-7 rad/m)
        for at in e.s + e.length * np.array([-0.4, -0.1, 0.1, 0.4]):
            piece = orient.pieces[k if at < e.s else k + 1]
            errors = []
            for ev in (piece.evaluate, piece.piece.evaluate):
                (Ra, Rb), (wa, w, wb), (_, dw, _) = (ev(at + 1e-7 * np.array([-1.0, 1.0]))[0],
                                                     *ev(at + 1e-7 * np.array([-1.0, 0.0, 1.0]))[1:])
                errors.append((pin.log3(Rb @ Ra.T) / 2e-7 - w, (wb - wa) / 2e-7 - dw, np.abs(dw).max()))
            (w_error, dw_error, scale), (w_exact, dw_exact, _) = errors
            np.testing.assert_allclose(w_error, w_exact, atol=5e-9 * max(1.0, np.abs(e.jump).max()))
            np.testing.assert_allclose(dw_error, dw_exact, atol=1e-6 * scale)
    assert angle[outside].max() < 1e-14  # the exact orientation beyond the windows
