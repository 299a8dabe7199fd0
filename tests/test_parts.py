"""Real parts (issue 15): contact curves fitted through points, on analytic, implicit and mesh surfaces.

Each fitted curve is checked against something it was not built from: its
derivatives against finite differences of itself, its arc length against the
sum of chords of a fine sampling, its place against the surface's phi and the
points; a plan from CAM points against the analytic task the points were
sampled from, and its dense samples against Pinocchio's constrained dynamics
(the force) and the analytic surface (the contact point).
"""

from __future__ import annotations

import dataclasses
import re
import tomllib

import numpy as np
import pytest

from toppra_contact import GeometryError, ImplicitSurface, check_plan, parse_task, plan_contour
from toppra_contact.analysis.checks import CHECK_TOLERANCES
from toppra_contact.geometry.fitted import FittedSegment, arc_length_jet, check_points
from toppra_contact.geometry.surfaces import Cylinder, Sphere

from .conftest import ROOT, SIGMA, SIGMA_GRIDPOINTS

#: The torus of the tests: tube radius R_TUBE about a circle of radius R_RING about z.
R_RING, R_TUBE = 0.3, 0.1


def torus_phi(p: np.ndarray) -> np.ndarray:
    q = np.hypot(p[:, 0], p[:, 1]) - R_RING
    return q**2 + p[:, 2] ** 2 - R_TUBE**2


def torus_gradient(p: np.ndarray) -> np.ndarray:
    rho = np.hypot(p[:, 0], p[:, 1])
    q = rho - R_RING
    return np.column_stack([2 * q * p[:, 0] / rho, 2 * q * p[:, 1] / rho, 2 * p[:, 2]])


def torus_points(count: int) -> np.ndarray:
    """A wavy curve on the torus (not a circle of it): u about z, v about the tube."""
    u = np.linspace(0.0, 1.5, count)
    v = 0.8 * np.sin(2.0 * u) + 0.3
    rho = R_RING + R_TUBE * np.cos(v)
    return np.column_stack([rho * np.cos(u), rho * np.sin(u), R_TUBE * np.sin(v)])


def sphere_points(sphere: Sphere, count: int) -> np.ndarray:
    """A small circle's arc, tilted, on the sphere: not a great circle."""
    t = np.linspace(-0.7, 0.9, count)
    local = np.column_stack([0.5 * np.ones_like(t), np.sin(t), np.cos(t)])
    local /= np.linalg.norm(local, axis=1, keepdims=True)
    return sphere.center + sphere.radius * local


SURFACES = {
    "torus": (ImplicitSurface(torus_phi, torus_gradient), torus_points(40)),
    "sphere": (Sphere(np.array([0.55, 0.0, 0.1]), 0.15), sphere_points(Sphere(np.array([0.55, 0.0, 0.1]), 0.15), 25)),
    "cylinder": (
        Cylinder(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.2),
        np.column_stack([0.2 * np.cos(np.linspace(0, 2, 30)), 0.2 * np.sin(np.linspace(0, 2, 30)), 0.1 * np.linspace(0, 2, 30) ** 2]),
    ),
}


@pytest.fixture(scope="module", params=sorted(SURFACES))
def fitted(request):
    surface, points = SURFACES[request.param]
    on = check_points(points, None, [f"point {k}" for k in range(len(points))], surface)
    return surface, on, FittedSegment(on, surface.normal(on), surface, 0.25)


def test_fit_passes_through_the_points_on_the_surface(fitted):
    surface, points, curve = fitted
    assert np.abs(curve(curve.knots) - points).max() < 1e-9
    s = np.linspace(curve.s_start, curve.s_end, 3001)
    p = curve(s)
    assert np.abs(surface.phi(p) / np.linalg.norm(surface.gradient(p), axis=1)).max() < 1e-9


def test_fit_derivatives_against_finite_differences(fitted):
    _, _, curve = fitted
    h = 1e-5
    s = np.linspace(curve.s_start + 2 * h, curve.s_end - 2 * h, 997)
    tangent, curvature = curve(s, 1), curve(s, 2)
    assert np.abs(np.linalg.norm(tangent, axis=1) - 1.0).max() < 1e-12
    assert np.abs((curve(s + h) - curve(s - h)) / (2 * h) - tangent).max() < 1e-8
    assert np.abs((curve(s + h, 1) - curve(s - h, 1)) / (2 * h) - curvature).max() < 1e-7
    normal, rate = curve.normals(s)
    assert np.abs((curve.normals(s + h)[0] - curve.normals(s - h)[0]) / (2 * h) - rate).max() < 1e-7
    assert np.abs(np.sum(normal * tangent, axis=1)).max() < 1e-9  # the surface's normal, across the curve


@pytest.mark.parametrize("name", ["sphere", "torus", "mesh"])
def test_fit_third_derivative_and_normal_jets_against_finite_differences(name):
    """P''' and the normal's n', n'' (what a tool following the normal needs) by central differences.

    The mesh case is the spline through the points and their CAM normals, as on a mesh (surface None).
    Central differences of step h are off by about h^2/6 times the next derivative: 1e-7 relative here.
    """
    surface, points = SURFACES["torus" if name == "torus" else "sphere"]
    on = check_points(points, None, [f"point {k}" for k in range(len(points))], surface)
    curve = FittedSegment(on, surface.normal(on), None if name == "mesh" else surface, 0.1)
    h = 2e-5
    s = np.linspace(curve.s_start + 2 * h, curve.s_end - 2 * h, 499)
    third = curve(s, 3)
    assert np.abs((curve(s + h, 2) - curve(s - h, 2)) / (2 * h) - third).max() < 1e-7 * np.abs(third).max()
    n, n1, n2 = curve.normal_derivatives(s)
    assert np.abs(n - curve.normals(s)[0]).max() == 0.0 and np.abs(n1 - curve.normals(s)[1]).max() < 1e-14
    assert np.abs(np.linalg.norm(n, axis=1) - 1.0).max() < 1e-14
    assert np.abs(np.sum(n * curve(s, 1), axis=1)).max() < 1e-9  # across the curve
    up, down = curve.normal_derivatives(s + h), curve.normal_derivatives(s - h)
    assert np.abs((up[0] - down[0]) / (2 * h) - n1).max() < 1e-7 * np.abs(n1).max()
    # the torus's Hessian is central differences of its gradient, and its rate those of the Hessian
    assert np.abs((up[1] - down[1]) / (2 * h) - n2).max() < (1e-7 if name != "torus" else 1e-6) * np.abs(n2).max()
    if name == "sphere":  # its normal is (P - c)/r: n'' = P''/r exactly
        np.testing.assert_allclose(n2, curve(s, 2) / surface.radius, atol=1e-9 * np.abs(n2).max())


def testarc_length_jet_of_a_non_unit_speed_circle():
    """P_s, P_ss, P_sss from the derivatives in a parameter of varying speed: those of the circle by arc length."""
    r, sigma = 0.2, np.linspace(0.0, 2.0, 50)
    phi, phi1, phi2, phi3 = sigma + 0.3 * sigma**2, 1.0 + 0.6 * sigma, 0.6 + 0.0 * sigma, 0.0 * sigma
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    e_r, e_t, z = np.hstack([c, s, 0 * c]), np.hstack([-s, c, 0 * c]), phi[:, None] ** 0
    p1 = r * phi1[:, None] * e_t
    p2 = r * (phi2[:, None] * e_t - phi1[:, None] ** 2 * e_r)
    p3 = r * (phi3[:, None] * e_t - 3 * phi1[:, None] * phi2[:, None] * e_r - phi1[:, None] ** 3 * e_t)
    t, k, j = arc_length_jet(p1, p2, p3)
    np.testing.assert_allclose(t, e_t, atol=1e-15)
    np.testing.assert_allclose(k, -e_r / r, atol=1e-12)
    np.testing.assert_allclose(j, -e_t / r**2 * z, atol=1e-10)


def test_fit_arc_length_against_chords(fitted):
    """s is arc length: the chords of a fine sampling between the points add up to the knots' spacing."""
    _, _, curve = fitted
    for a, b in zip(curve.knots[:-1], curve.knots[1:]):
        chords = np.linalg.norm(np.diff(curve(np.linspace(a, b, 2001)), axis=0), axis=1).sum()
        assert abs(chords - (b - a)) < 1e-9 * max(b - a, 1e-3) + 1e-12


def test_fit_without_a_surface_follows_the_given_normals():
    """A mesh's CAM curve: the spline itself, its normals the given ones made unit and across it."""
    cylinder, points = SURFACES["cylinder"]
    curve = FittedSegment(points, cylinder.normal(points), None, 0.0)
    assert np.abs(curve(curve.knots) - points).max() < 1e-12
    s = np.linspace(0.0, curve.s_end, 2001)
    normal, rate = curve.normals(s)
    assert np.abs(normal - cylinder.normal(curve(s))).max() < 1e-3  # the spline is near the cylinder
    h = 1e-5
    inner = s[1:-1]
    assert np.abs((curve.normals(inner + h)[0] - curve.normals(inner - h)[0]) / (2 * h) - curve.normals(inner)[1]).max() < 1e-6


# --- plans from CAM points ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def case2_analytic():
    data = tomllib.loads((SIGMA / "case2.toml").read_text())
    data["robot"]["urdf"] = str(SIGMA / "sigma.urdf")
    task = dataclasses.replace(parse_task(data), gridpoints=SIGMA_GRIDPOINTS)
    return data, task, plan_contour(task)


@pytest.fixture(scope="module")
def case2_csv(case2_analytic, tmp_path_factory):
    """SIGMA Case 2's contact arc sampled at 200 points with its normals, as a CAM file."""
    data, task, plan = case2_analytic
    (s1, s2), = plan.joint_path.cartesian.contact_intervals
    points = plan.joint_path.cartesian.evaluate(np.linspace(s1, s2, 200))
    folder = tmp_path_factory.mktemp("cam")
    path = folder / "stroke.csv"
    np.savetxt(path, np.column_stack([points, task.surface.normal(points)]), delimiter=",", header="x,y,z,nx,ny,nz", comments="")
    return folder, path


def from_csv(data, csv, surface=None):
    data = {section: dict(keys) for section, keys in data.items()}
    for key in ("entry", "exit", "direction"):
        data["path"].pop(key)
    data["path"]["curve"] = str(csv)
    if surface is not None:
        data["surface"] = surface
    return dataclasses.replace(parse_task(data), gridpoints=SIGMA_GRIDPOINTS)


def assert_like_the_analytic(plan, reference, circle: Cylinder):
    assert abs(plan.tf / reference.tf - 1.0) < 5e-3
    samples = plan.sample()
    checks = check_plan(plan, samples)
    assert checks["contact_force_error"] < CHECK_TOLERANCES["contact_force_error"]
    assert checks["max_torque_ratio"] < CHECK_TOLERANCES["max_torque_ratio"]
    contact = samples["in_contact"]
    assert contact.sum() > 500
    robot = plan.joint_path.robot
    tool = np.array([robot.frame_position(q) for q in samples["q"][contact]])
    assert np.abs(np.linalg.norm(tool[:, :2] - circle.center[:2], axis=1) - circle.radius).max() < 1e-6
    assert np.abs(samples["normal_force"][contact] - 1.0).max() < 1e-12  # the force asked for, on every sample


def test_case2_from_cam_points_on_the_cylinder(case2_analytic, case2_csv):
    data, task, reference = case2_analytic
    plan = plan_contour(from_csv(data, case2_csv[1]))
    assert_like_the_analytic(plan, reference, task.surface)


def test_case2_from_cam_points_on_a_mesh(case2_analytic, case2_csv):
    trimesh = pytest.importorskip("trimesh")
    data, task, reference = case2_analytic
    mesh = trimesh.creation.cylinder(radius=0.5, height=0.2, sections=720)
    mesh.apply_translation([0.0, 1.5, 0.0])
    mesh.export(case2_csv[0] / "circle.stl")
    plan = plan_contour(from_csv(data, case2_csv[1], {"kind": "mesh", "file": str(case2_csv[0] / "circle.stl")}))
    assert_like_the_analytic(plan, reference, task.surface)


# --- corners: a raster in contact from the first entry to the last exit ------------------------------


def raster_task(**path):
    """The UR5 of wipe_table.toml on its table, a zig-zag raster of three 0.3 m strokes and two 0.05 m steps."""
    data = tomllib.loads((ROOT / "robots" / "ur5" / "wipe_table.toml").read_text())
    for key in ("entry", "exit"):
        data["path"].pop(key)
    corners = [[0.45, 0.0], [0.45, 0.3], [0.50, 0.3], [0.50, 0.0], [0.55, 0.0], [0.55, 0.3]]
    points = [
        [(1 - w) * a[0] + w * b[0], (1 - w) * a[1] + w * b[1], 0.1]
        for a, b in zip(corners[:-1], corners[1:])
        for w in np.linspace(0.0, 1.0, 6)[:-1]
    ] + [corners[-1] + [0.1]]
    data["path"] |= {"waypoints": points, "orientation": "fixed"} | path
    return parse_task(data, ROOT / "robots" / "ur5" / "raster.toml"), np.array([c + [0.1] for c in corners[1:-1]])


#: The raster's fillet radius (m) with corner_radius, and the tilted variant's lead (degrees).
RASTER_RADIUS, RASTER_LEAD = 0.02, 5.0
RASTER_PATHS = {
    "stop": {},
    "round": {"corner_radius": RASTER_RADIUS},
    # the pad's roll follows the feed round each fillet: smoothed at the fillet ends, no stop (orientation.py)
    "tilted": {"corner_radius": RASTER_RADIUS, "orientation": "normal", "tilt": [RASTER_LEAD, 0.0]},
}


@pytest.fixture(scope="module", params=list(RASTER_PATHS))
def raster(request):
    task, corners = raster_task(**RASTER_PATHS[request.param])
    plan = plan_contour(task)
    return request.param, task, corners, plan, plan.sample()


def test_raster_in_contact_with_the_force_throughout(raster):
    """From the first entry to the last exit every dense sample is on the table, pressing 20 N."""
    _, task, _, plan, samples = raster
    inside = (samples["t"] >= plan.t_entry) & (samples["t"] <= plan.t_exit)
    # no free flight, no zero force between strokes (the sample at the last exit counts as the retract's)
    assert np.all(samples["in_contact"][inside & (samples["t"] < plan.t_exit)])
    robot = plan.joint_path.robot
    tool = np.array([robot.frame_position(q) for q in samples["q"][inside]])
    assert np.abs(tool[:, 2] - 0.1).max() < 1e-9
    checks = check_plan(plan, samples)
    assert checks["contact_force_error"] < CHECK_TOLERANCES["contact_force_error"]
    assert checks["max_torque_ratio"] < CHECK_TOLERANCES["max_torque_ratio"]
    assert np.all(samples["normal_force"][inside & (samples["t"] < plan.t_exit)] == 20.0)


def test_raster_stops_at_corners_or_rounds_them(raster):
    """corners = "stop": at rest at each corner (Theorem 4.1); corner_radius: moving through each fillet."""
    mode, _, corners, plan, samples = raster
    cartesian = plan.joint_path.cartesian
    s1, s2 = cartesian.contact_intervals[0][0], cartesian.contact_intervals[-1][1]
    contact = (plan.gridpoints > s1) & (plan.gridpoints < s2)
    if mode == "stop":
        s_corners = np.array([a for a, _ in cartesian.contact_intervals[1:]])
        assert np.abs(cartesian.evaluate(s_corners) - corners).max() < 1e-12
        at = np.isin(plan.gridpoints, s_corners)
        assert at.sum() == len(corners) and np.all(plan.sd[at] == 0.0)
        assert np.all(plan.sd[contact & ~at] > 0.0)
        robot = plan.joint_path.robot
        for t in (plan.time_at(s) for s in s_corners):  # the tool itself at rest there, by Pinocchio
            k = int(np.argmin(np.abs(samples["t"] - t)))
            assert np.linalg.norm(robot.frame_jacobian(samples["q"][k]) @ samples["qd"][k]) < 1e-9
    else:
        assert len(cartesian.contact_intervals) == 2 * len(corners) + 1  # strokes and fillets
        assert np.all(plan.sd[contact] > 0.0)
        for (a, b), (c, d) in zip(cartesian.contact_intervals[:-1], cartesian.contact_intervals[1:]):
            # C1 where a fillet meets a stroke: position and tangent match
            assert np.abs(cartesian.evaluate([b], 0, "left") - cartesian.evaluate([c], 0, "right")).max() < 1e-12
            assert np.abs(cartesian.evaluate([b], 1, "left") - cartesian.evaluate([c], 1, "right")).max() < 1e-9
        fillet = cartesian.segments[2]
        s = np.linspace(fillet.s_start, fillet.s_end, 101)
        assert np.abs(np.linalg.norm(fillet(s, 2), axis=1) - 1.0 / RASTER_RADIUS).max() < 1e-6


def raster_fillet_ends(s_entry: float) -> tuple[np.ndarray, np.ndarray]:
    """The fillet ends' s and the jump of the feed's turn rate about +z there (1/m), from the raster's corners.

    Three 0.3 m strokes and two 0.05 m steps with 90-degree turns (right, right, left, left):
    each stroke and step is cut back by r at a corner, and each fillet is a quarter circle,
    pi r / 2 long, turning at 1/r: the rate jumps by turn/r into it and by -turn/r out of it.
    """
    r, quarter = RASTER_RADIUS, 0.5 * np.pi * RASTER_RADIUS
    ends, s = [], s_entry
    for k, (length, turn) in enumerate(zip((0.3, 0.05, 0.3, 0.05), (-1, -1, 1, 1))):
        s += length - (r if k == 0 else 2.0 * r)
        ends += [(s, turn / r), (s + quarter, -turn / r)]
        s += quarter
    ends = np.array(ends)
    return ends[:, 0], ends[:, 1]


@pytest.mark.parametrize("raster", ["tilted"], indirect=True)
def test_tilted_raster_through_fillets_without_stopping(raster):
    """A tilted pad through 2 cm fillets: moving at every fillet end, its axis the CAM axis but near them.

    Against the closed form on the table (n = +z): the exact CAM tool axis a(T, n) everywhere
    but within l/2 = r/4 of a fillet end, where the heading is turned about n by
    chi = (l/16) dk x^4, x = 1 - |s - s_e|/(l/2), dk = +-1/r the jump of the feed's turn rate
    there (docs/parts.md): at most l/(16 r) = 1/32 rad. The tool's speed by Pinocchio (J qd)
    stays well above 0 across every fillet end, where without the smoothing it stopped.
    """
    from .test_tilt import cam_axis

    _, _, _, plan, samples = raster
    robot, cartesian = plan.joint_path.robot, plan.joint_path.cartesian
    s_ends, jump = raster_fillet_ends(cartesian.contact_intervals[0][0])
    np.testing.assert_allclose(s_ends, [a for a, _ in cartesian.contact_intervals[1:]], atol=1e-9)
    window = RASTER_RADIUS / 2  # l = min(r/2, the pieces' lengths): the steps' 1 cm, the fillets' 3.1 cm
    inside = (samples["s"] >= cartesian.contact_intervals[0][0]) & (samples["s"] <= cartesian.contact_intervals[-1][1])
    s, q, qd = samples["s"][inside], samples["q"][inside], samples["qd"][inside]
    chi = np.zeros_like(s)
    for s_e, dk in zip(s_ends, jump):
        x = np.clip(1.0 - np.abs(s - s_e) / (window / 2), 0.0, None)
        chi += window / 16.0 * dk * x**4
    assert np.abs(chi).max() == pytest.approx(window / (16.0 * RASTER_RADIUS), rel=1e-2)  # 1/32 rad, 1.79 degrees
    assert np.abs(chi).max() <= window / (16.0 * RASTER_RADIUS) + 1e-15
    n = np.tile([0.0, 0.0, 1.0], (s.size, 1))
    T = cartesian.evaluate(s, 1, "right")
    turned = np.column_stack([np.cos(chi) * T[:, 0] - np.sin(chi) * T[:, 1], np.sin(chi) * T[:, 0] + np.cos(chi) * T[:, 1], T[:, 2]])
    rotations = np.array([robot.frame_rotation(x) for x in q])
    np.testing.assert_allclose(-rotations[:, :, 2], cam_axis(RASTER_LEAD, 0.0, turned, n), atol=1e-9)
    # the roll follows the turned feed: the tool's x-axis keeps its angle to it
    roll = np.arctan2(np.sum(rotations[:, :, 0] * np.cross(n, turned), axis=1), np.sum(rotations[:, :, 0] * turned, axis=1))
    np.testing.assert_allclose(np.unwrap(roll), roll[0], atol=1e-9)
    speed = np.linalg.norm([robot.frame_jacobian(x) @ v for x, v in zip(q, qd)], axis=1)
    for s_e in s_ends:
        near = np.abs(s - s_e) <= window
        assert near.sum() >= 3 and speed[near].min() > 0.01  # m/s; a stop is 0


def test_contact_segment_from_cam_points(tmp_path):
    """[[contact_segment]] takes a curve too: two_circles.toml with its first arc from 100 CAM points."""
    data = tomllib.loads((SIGMA / "two_circles.toml").read_text())
    data["robot"]["urdf"] = str(SIGMA / "sigma.urdf")
    reference = plan_contour(dataclasses.replace(parse_task(data), gridpoints=SIGMA_GRIDPOINTS))
    cartesian = reference.joint_path.cartesian
    s1, s2 = cartesian.contact_intervals[0]
    points = cartesian.evaluate(np.linspace(s1, s2, 100))
    first = data["contact_segment"][0]
    surface = Cylinder(np.array(first["surface"]["center"]), np.array(first["surface"]["axis"]), first["surface"]["radius"])
    np.savetxt(tmp_path / "arc.csv", np.column_stack([points, surface.normal(points)]), delimiter=",")
    for key in ("entry", "exit", "direction"):
        first.pop(key)
    first["curve"] = "arc.csv"
    plan = plan_contour(dataclasses.replace(parse_task(data, tmp_path / "task.toml"), gridpoints=SIGMA_GRIDPOINTS))
    assert abs(plan.tf / reference.tf - 1.0) < 5e-3
    assert check_plan(plan)["contact_force_error"] < CHECK_TOLERANCES["contact_force_error"]


def test_shipped_raster_is_a_zig_zag_of_right_angles():
    """robots/ur5/sand_raster.csv: five strokes of 11 points along the cylinder's axis (y), joined by steps of
    two inner points round it, so the chords turn by 90 degrees at each of the 8 corners and nowhere else
    (a corner point dropped once made every second corner a 42-degree diagonal)."""
    rows = np.loadtxt(ROOT / "robots" / "ur5" / "sand_raster.csv", delimiter=",", skiprows=1)
    assert rows.shape == (5 * 11 + 4 * 2, 6)
    chords = np.diff(rows[:, :3], axis=0)
    chords /= np.linalg.norm(chords, axis=1, keepdims=True)
    turns = np.degrees(np.arccos(np.clip((chords[:-1] * chords[1:]).sum(axis=1), -1.0, 1.0)))
    corners = np.flatnonzero(turns > 30.0)
    assert corners.size == 8 and np.all(np.abs(turns[corners] - 90.0) < 1e-6)
    strokes = np.split(rows, [11, 13, 24, 26, 37, 39, 50, 52])[::2]
    for stroke in strokes:
        assert len(stroke) == 11 and np.ptp(stroke[:, [0, 2]], axis=0).max() < 1e-12  # along y only
        assert np.ptp(stroke[:, 1]) == pytest.approx(0.25)


def test_an_ascii_stl_named_in_latin1_reads_as_its_binary_twin(tmp_path):
    """CAM systems write ASCII STL with the part's name in their locale's encoding ("solid pièce" in Latin-1):
    trimesh decodes such a file through charset-normalizer (a dependency for that). The shipped sand part
    written so reads to the same triangles and signed distances as the binary file."""
    import trimesh

    from toppra_contact.geometry.mesh import MeshSurface

    binary = MeshSurface(ROOT / "robots" / "ur5" / "sand_part.stl")
    text = trimesh.exchange.stl.export_stl_ascii(binary.mesh).replace("solid", "solid pi\u00e8ce", 1)
    (tmp_path / "part.stl").write_bytes(text.encode("latin-1"))
    with pytest.raises(UnicodeDecodeError):
        (tmp_path / "part.stl").read_bytes().decode("utf-8")  # the file this test means: not UTF-8
    ascii_ = MeshSurface(tmp_path / "part.stl")
    assert len(ascii_.mesh.faces) == len(binary.mesh.faces) == 1024
    p = np.random.default_rng(0).uniform(-0.4, 0.4, (50, 3)) + binary.mesh.centroid
    np.testing.assert_allclose(ascii_.phi(p), binary.phi(p), atol=1e-7)  # ASCII STL keeps ~7 digits


#: The docs' torus (parts.md): Case 2's circle is its outer equator, so SIGMA plans along it from (0.4, 0.8, 0).
DOC_RING, DOC_TUBE, DOC_CENTER = 0.35, 0.15, np.array([0.0, 1.5, 0.0])


def doc_torus_phi(p: np.ndarray) -> np.ndarray:
    return (np.hypot(p[:, 0] - DOC_CENTER[0], p[:, 1] - DOC_CENTER[1]) - DOC_RING) ** 2 + p[:, 2] ** 2 - DOC_TUBE**2


def doc_torus_gradient(p: np.ndarray) -> np.ndarray:
    x, y = p[:, 0] - DOC_CENTER[0], p[:, 1] - DOC_CENTER[1]
    rho = np.hypot(x, y)
    return np.column_stack([2 * (rho - DOC_RING) * x / rho, 2 * (rho - DOC_RING) * y / rho, 2 * p[:, 2]])


def plan_on_torus(surface: ImplicitSurface):
    """The docs' plan (parts.md) on ``surface``, at the tests' gridpoints: the quadratic approach from (0.4, 0.8, 0)."""
    from toppra_contact import ContactCurve, JointPath, Robot, constant_force, multi_contour_path, plan_path

    theta = np.linspace(np.arctan2(-0.4827, 0.1303), np.arctan2(-0.3346, 0.3716), 60)
    points = DOC_CENTER + (DOC_RING + DOC_TUBE) * np.column_stack([np.cos(theta), np.sin(theta), 0 * theta])
    path = multi_contour_path([0.4, 0.8, 0.0], [ContactCurve(surface, points[0], points[-1], points=points)],
                              approach="quadratic")
    robot = Robot.from_urdf(SIGMA / "sigma.urdf", "tool")
    return plan_path(JointPath(robot, path), np.array([1.0, 1.0]), constant_force(1.0), SIGMA_GRIDPOINTS)


def with_nan(function, where):
    """``function`` with NaN rows where ``where(p)`` holds."""
    def patched(p):
        out = np.array(function(p), dtype=float)
        out[where(p)] = np.nan
        return out
    return patched


def test_a_phi_that_is_nan_on_the_approach_is_refused_not_taken_for_free_space():
    """NaN < 0 is false, so a phi undefined across part of the approach passed the free-space check and the
    plan was made (the docs' tf): it is a GeometryError naming phi, its value and a point of that stretch."""
    assert 3.9 < plan_on_torus(ImplicitSurface(doc_torus_phi, doc_torus_gradient)).tf < 4.1  # the docs' 3.9925 s
    stretch = lambda p: (p[:, 1] > 0.85) & (p[:, 1] < 0.95)  # noqa: E731  (y of the approach: 0.8 to 1.017)
    with pytest.raises(GeometryError, match=r"^ImplicitSurface: phi returned nan at p = \[(.*)\] m: it must be "
                                            r"finite wherever the path goes") as caught:
        plan_on_torus(ImplicitSurface(with_nan(doc_torus_phi, stretch), doc_torus_gradient))
    point = np.array([float(x) for x in str(caught.value).split("[")[1].split("]")[0].split(",")])
    assert stretch(point[None])[0]


def test_a_phi_that_is_nan_on_the_contact_curve_is_named_not_given_more_points():
    """NaN on the contact arc read "the fitted curve cannot be put onto the surface: give more points"."""
    arc = lambda p: (p[:, 0] < 0.25) & (p[:, 1] < 1.3)  # noqa: E731  (the arc's first half)
    with pytest.raises(GeometryError, match=r"ImplicitSurface: phi returned nan at p = \[0\.\d+, 1\.\d+, 0\.0\] m") as caught:
        plan_on_torus(ImplicitSurface(with_nan(doc_torus_phi, arc), doc_torus_gradient))
    assert "give more points" not in str(caught.value)


TORUS_POINTS = torus_points(5)
ROWS = lambda p: np.tile([0.0, 0.0, 1.0], (len(p), 1))  # noqa: E731  (a gradient of the right shape)


@pytest.mark.parametrize("phi, gradient, hessian, call, text", [
    (lambda p: 1.0, torus_gradient, None, "phi",
     "phi returned shape () for 5 points (an array of shape (5, 3)): it must return one value per point, shape (N,)"),
    (lambda p: np.ones((len(p), 2)), torus_gradient, None, "phi", "phi returned shape (5, 2) for 5 points"),
    (lambda p: [["a"]] * len(p), torus_gradient, None, "phi", "phi returned list \"[['a'], ['a'], ['a'], ['a'], "),
    (torus_phi, lambda p: torus_gradient(p)[:, 0], None, "gradient",
     "gradient returned shape (5,) for 5 points (an array of shape (5, 3)): it must return one row D = dphi/dp per "
     "point, shape (N, 3)"),
    (torus_phi, lambda p: torus_gradient(p).T, None, "gradient",
     "gradient returned shape (3, 5) for 5 points (an array of shape (5, 3)) (transposed: give one row per point)"),
    (torus_phi, lambda p: np.full((len(p), 3), np.inf), None, "gradient", "gradient returned [inf, inf, inf] at p = ["),
    (torus_phi, torus_gradient, lambda p: np.zeros((len(p), 3)), "hessians",
     "hessian returned shape (5, 3) for 5 points (an array of shape (5, 3)): it must return one 3 x 3 matrix per "
     "point, shape (N, 3, 3)"),
    (torus_phi, torus_gradient, lambda p: np.full((len(p), 3, 3), np.nan), "hessians", "hessian returned [[nan, nan"),
    (torus_phi, lambda p: 0.0 * torus_gradient(p), None, "project",
     "gradient returned [0.0, 0.0, 0.0] at p = ["),
    (torus_phi, lambda p: 0.0 * torus_gradient(p), None, "normal", "the surface has no normal at p = ["),
], ids=["phi scalar", "phi (N, 2)", "phi not numbers", "gradient (N,)", "gradient transposed", "gradient inf",
        "hessian (N, 3)", "hessian nan", "zero gradient: project", "zero gradient: normal"])
def test_an_implicit_surface_says_which_function_returned_what(phi, gradient, hessian, call, text):
    """Each function's return is checked where the surface evaluates it: a wrong shape was a raw reshape error, a
    transposed gradient (3, N) garbage, a zero or NaN gradient a NaN normal (scipy's ValueError later)."""
    surface = ImplicitSurface(phi, gradient, hessian)
    points = TORUS_POINTS[0] if call == "project" else TORUS_POINTS  # project takes one point
    with pytest.raises(GeometryError) as caught:
        getattr(surface, call)(points)
    assert str(caught.value).startswith("ImplicitSurface: ") and text in str(caught.value), str(caught.value)


@pytest.mark.parametrize("args, text", [
    ((0.5, torus_gradient), "phi must be a function of points (N, 3) that returns one value per point, shape (N,), "
                            "got 0.5 (float)"),
    ((torus_phi, None), "gradient must be a function of points (N, 3) that returns one row D = dphi/dp per point"),
    ((torus_phi, torus_gradient, np.eye(3)), "hessian must be a function of points (N, 3) that returns one 3 x 3 "
                                             "matrix per point, shape (N, 3, 3) (or None: central differences"),
], ids=["phi a number", "gradient None", "hessian an array"])
def test_an_implicit_surface_of_what_is_not_a_function_is_refused_when_made(args, text):
    """A non-callable phi was a TypeError at plan time."""
    with pytest.raises(GeometryError, match="^ImplicitSurface: " + re.escape(text)):
        ImplicitSurface(*args)


def boxes(*offsets, size=1.0):
    """Unit boxes (``size``) at ``offsets``, one mesh: separate bodies, as a CAD export of several solids."""
    import trimesh

    parts = [trimesh.creation.box((size, size, size)) for _ in offsets]
    for part, offset in zip(parts, offsets):
        part.apply_translation(offset)
    return trimesh.util.concatenate(parts)


def test_a_mesh_of_bodies_that_overlap_or_nest_is_refused():
    """Two overlapping watertight boxes passed every check, and phi inside both was +0.25 (free space: ray
    parity counts two crossings); a box inside a box the same. Bodies whose bounding boxes are apart still work."""
    from toppra_contact.geometry.mesh import MeshSurface

    overlapping = boxes([0.0, 0.0, 0.0], [0.5, 0.0, 0.0])
    assert overlapping.is_watertight and overlapping.volume > 0.0  # what the old checks asked
    with pytest.raises(GeometryError, match=r"^the mesh has 2 separate bodies \(closed surfaces\), and the bounding "
                                            r"boxes of bodies 0 and 1 meet \(\[-0\.5, -0\.5, -0\.5\] to \[0\.5, 0\.5, "
                                            r"0\.5\] m and \[0\.0, -0\.5, -0\.5\] to \[1\.0, 0\.5, 0\.5\] m\).*merge "
                                            r"them into one closed surface \(a boolean union\)"):
        MeshSurface(overlapping)
    import trimesh

    nested = trimesh.util.concatenate([boxes([0.0, 0.0, 0.0]), boxes([0.0, 0.0, 0.0], size=0.5)])
    with pytest.raises(GeometryError, match="bounding boxes of bodies 0 and 1 meet"):
        MeshSurface(nested)
    apart = MeshSurface(boxes([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]))
    np.testing.assert_allclose(apart.phi(np.array([[0.0, 0.0, 0.0], [2.25, 0.0, 0.0], [1.0, 0.0, 0.0]])),
                               [-0.5, -0.25, 0.5], atol=1e-12)


def test_a_mesh_with_a_vertex_that_is_not_finite_is_refused(tmp_path):
    """A NaN vertex was accepted (its volume NaN, not negative); from a file trimesh drops it with its triangles,
    which then read as a hole: both name the vertex."""
    import trimesh

    from toppra_contact.geometry.mesh import MeshSurface

    box = boxes([0.0, 0.0, 0.0])
    vertices = box.vertices.copy()
    vertices[3] = [0.5, np.nan, 0.5]
    broken = trimesh.Trimesh(vertices, box.faces, process=False)
    first = int(np.flatnonzero((box.faces == 3).any(axis=1))[0])
    with pytest.raises(GeometryError, match=rf"^the mesh's vertex 3 is \[0\.5, nan, 0\.5\] \(in triangle {first}, counted "
                                            r"from 0\): every vertex must be a finite point \(metres\); fix the part's mesh$"):
        MeshSurface(broken)
    broken.export(tmp_path / "part.stl")  # an STL repeats the vertex in each of its triangles
    with pytest.raises(GeometryError, match=rf"^the mesh's vertex \d+ is \[0\.5, nan, 0\.5\] \(in triangle {first}, "
                                            r"counted from 0\); \d+ vertices are not finite"):
        MeshSurface(tmp_path / "part.stl")


@pytest.mark.parametrize("tolerance", [np.inf, np.nan, "1e-4", True, None, 0.0, -1e-4])
def test_a_mesh_tolerance_that_is_no_positive_finite_length_is_refused(tolerance):
    """tolerance = inf was accepted (every dip into the part allowed), "1e-4" a raw TypeError."""
    from toppra_contact.geometry.mesh import MeshSurface

    with pytest.raises(GeometryError, match=r"^mesh_tolerance must be a positive finite length in metres, got "
                                            + re.escape(repr(tolerance)) + r": give the faceting's depth"):
        MeshSurface(boxes([0.0, 0.0, 0.0]), tolerance=tolerance)
    assert MeshSurface(boxes([0.0, 0.0, 0.0]), tolerance=np.float32(1e-3)).depth_tolerance == pytest.approx(1e-3)


def test_a_mesh_file_that_is_missing_or_a_folder_says_so(tmp_path):
    """A missing file read "it is not a valid STL, OBJ or PLY file"."""
    from toppra_contact.geometry.mesh import MeshSurface

    with pytest.raises(GeometryError, match=f"^no mesh file {re.escape(str(tmp_path / 'none.stl'))}: it is missing; "
                                            "give the path of the part's STL, OBJ or PLY file$"):
        MeshSurface(tmp_path / "none.stl")
    with pytest.raises(GeometryError, match=f"^{re.escape(str(tmp_path))} is a folder, not a mesh file"):
        MeshSurface(str(tmp_path))
