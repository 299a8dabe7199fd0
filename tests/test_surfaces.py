"""Plane and sphere (and the cylinder's helix): phi, D, projection and contact curves in 3-D.

Closed forms: a plane's phi is the signed distance and D its unit normal; a
sphere's phi = +-(|p - c|^2 - r^2) with D = +-2 (p - c). The contact curves are
unit-speed, lie on the surface to rounding (1e-12), join entry to exit, and
their normal turns uniformly at ``normal_turn_rate`` (checked against the
surface's own normal on 201 samples to 1e-12).
"""

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import GeometryError, contour_path
from toppra_contact.geometry.surfaces import Cylinder, Plane, Sphere, Surface

PLANE = Plane([0.0, 0.0, 0.1], [0.0, 0.0, 2.0])
BALL = Sphere([0.5, 0.0, 0.1], 0.15)
BOWL = Sphere([0.5, 0.0, 0.1], 0.15, inside=True)
rng = np.random.default_rng(3)


def test_plane_is_the_signed_distance():
    p = rng.uniform(-1, 1, (20, 3))
    np.testing.assert_allclose(PLANE.phi(p), p[:, 2] - 0.1, atol=1e-15)
    np.testing.assert_allclose(PLANE.gradient(p), np.tile([0, 0, 1.0], (20, 1)))
    for x in p:
        np.testing.assert_allclose(PLANE.project(x), [x[0], x[1], 0.1], atol=1e-15)
        assert PLANE.distance(x) == pytest.approx(abs(x[2] - 0.1), abs=1e-15)


@pytest.mark.parametrize("sphere, sign", [(BALL, 1.0), (BOWL, -1.0)])
def test_sphere_phi_gradient_and_normal(sphere, sign):
    p = rng.uniform(-1, 1, (20, 3))
    rel = p - sphere.center
    np.testing.assert_allclose(sphere.phi(p), sign * (np.sum(rel**2, axis=1) - 0.15**2), atol=1e-15)
    np.testing.assert_allclose(sphere.gradient(p), sign * 2 * rel, atol=1e-15)
    # the normal points into free space: away from the center outside, towards it in a bowl
    on = sphere.project(p[0])
    assert np.linalg.norm(on - sphere.center) == pytest.approx(0.15, abs=1e-15)
    assert sphere.phi(on + 1e-3 * sphere.normal(on)) > 0.0
    # D is the gradient of phi (central differences, step 1e-6: error ~1e-12)
    h = 1e-6
    fd = [(sphere.phi(p[1] + h * e) - sphere.phi(p[1] - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(fd, sphere.gradient(p[1]), atol=1e-9)


def _check_curve(surface, curve, entry, exit, length=None):
    s = np.linspace(curve.s_start, curve.s_end, 201)
    P = curve(s)
    np.testing.assert_allclose(surface.phi(P), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(curve(s, 1), axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(P[0], entry, atol=1e-12)
    np.testing.assert_allclose(P[-1], exit, atol=1e-12)
    # the tangent stays in the tangent plane, and the normal turns uniformly
    np.testing.assert_allclose(np.sum(surface.normal(P) * curve(s, 1), axis=1), 0.0, atol=1e-12)
    w = surface.normal_turn_rate(curve)
    n0 = surface.normal(P[0])
    turned = np.array([pin.exp3(w * (si - curve.s_start)) @ n0 for si in s])
    np.testing.assert_allclose(turned, surface.normal(P), atol=1e-12)
    if length is not None:
        assert curve.length == pytest.approx(length, rel=1e-12)


def test_plane_contact_curve_is_the_straight_segment():
    a, b = np.array([0.4, -0.1, 0.1]), np.array([0.5, 0.3, 0.1])
    curve = PLANE.contact_curve(a, b, None, 0.2)
    _check_curve(PLANE, curve, a, b, np.linalg.norm(b - a))
    np.testing.assert_allclose(curve(np.array([0.3]), 2), 0.0)
    with pytest.raises(GeometryError, match="unique"):
        PLANE.contact_curve(a, b, "ccw", 0.0)


@pytest.mark.parametrize("sphere", [BALL, BOWL])
def test_sphere_contact_curve_is_a_great_circle_arc(sphere):
    c, r = sphere.center, sphere.radius
    a = c + r * np.array([np.sin(-0.6), 0.3, np.cos(-0.6)]) / np.linalg.norm([np.sin(-0.6), 0.3, np.cos(-0.6)])
    b = c + r * np.array([0.2, np.sin(0.7), np.cos(0.7)]) / np.linalg.norm([0.2, np.sin(0.7), np.cos(0.7)])
    angle = np.arccos((a - c) @ (b - c) / r**2)
    short = sphere.contact_curve(a, b, None, 0.0)
    long = sphere.contact_curve(a, b, "long", 0.0)
    _check_curve(sphere, short, a, b, r * angle)
    _check_curve(sphere, long, a, b, r * (2 * np.pi - angle))
    # a great circle: every point in the plane through the center, entry and exit
    axis = np.cross(a - c, b - c)
    for curve in (short, long):
        P = curve(np.linspace(curve.s_start, curve.s_end, 51))
        np.testing.assert_allclose((P - c) @ axis, 0.0, atol=1e-14)
        # curvature 1/r towards the center (a geodesic of the sphere)
        np.testing.assert_allclose(curve(np.array([0.05]), 2)[0], -(curve(np.array([0.05]))[0] - c) / r**2, atol=1e-12)
    with pytest.raises(GeometryError, match="antipodal"):
        sphere.contact_curve(a, 2 * c - a, None, 0.0)
    with pytest.raises(GeometryError, match="short"):
        sphere.contact_curve(a, b, "ccw", 0.0)


def test_cylinder_helix_normal_turns_about_the_axis():
    cyl = Cylinder([0.0, 1.5, 0.0], [0.0, 0.0, 1.0], 0.5)
    a = np.array([0.5, 1.5, 0.0])
    b = np.array([0.0, 2.0, 0.3])
    _check_curve(cyl, cyl.contact_curve(a, b, None, 0.0), a, b)
    _check_curve(cyl, cyl.contact_curve(a, b, "cw", 0.0), a, b)


def test_quadratic_touch_down_on_a_plane_is_tangent_and_free():
    """On a plane the quadratic blend gives phi(P(s)) = phi(p0) ((s - s1)/s1)^2 > 0 before s1."""
    path = contour_path(PLANE, [0.4, -0.05, 0.3], [0.45, 0.0, 0.1], [0.45, 0.35, 0.1], None, "quadratic")
    _, s1, s2, sf = path.breakpoints
    s = np.linspace(0, s1, 101)
    np.testing.assert_allclose(PLANE.phi(path(s)), 0.2 * ((s - s1) / s1) ** 2, atol=1e-14)
    np.testing.assert_allclose(path.evaluate([s1], 1, "left"), path.evaluate([s1], 1, "right"), atol=1e-14)
    assert PLANE.normal(path(s1)) @ path.evaluate([s1], 1, "left")[0] == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(GeometryError, match="unique"):
        contour_path(PLANE, [0.4, -0.05, 0.3], [0.45, 0.0, 0.1], [0.45, 0.35, 0.1], None, "line", "cw")


@pytest.mark.parametrize("surface", [PLANE, BALL, BOWL])
def test_hessians_are_the_closed_forms(surface):
    """Plane: 0; sphere: +-2 I; against Surface.hessian's central differences (exact for quadratic phi, 1e-8)."""
    from toppra_contact.geometry.surfaces import Surface

    p = np.array([0.3, -0.2, 0.4])
    expected = np.zeros((3, 3)) if surface is PLANE else (-2.0 if surface.inside else 2.0) * np.eye(3)
    np.testing.assert_array_equal(surface.hessian(p), expected)
    np.testing.assert_allclose(Surface.hessian(surface, p), expected, atol=1e-8)


CYLINDER = Cylinder([0.0, 1.5, 0.0], [0.3, 0.0, 1.0], 0.5)


@pytest.mark.parametrize("surface", [PLANE, BALL, BOWL, CYLINDER])
def test_phi_along_a_polynomial_curve_is_the_composed_polynomial(surface):
    """phi_polynomial(C)(x) = phi(sum_k C_k x^k) on 101 x for a random cubic (rounding, 1e-13 relative)."""
    coeffs = rng.normal(size=(4, 3)) * 0.4
    x = np.linspace(-1.0, 1.0, 101)
    points = np.polynomial.polynomial.polyval(x, coeffs).T
    composed = np.polynomial.polynomial.polyval(x, surface.phi_polynomial(coeffs))
    np.testing.assert_allclose(composed, surface.phi(points), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("surface", [PLANE, BALL, BOWL, CYLINDER])
def test_first_order_distance_grows_with_phi(surface):
    """What phi_polynomial promises: phi/|D| is an increasing function of phi alone.

    On 2000 random points sorted by phi, phi/|D| never decreases (exactly, up to
    rounding: 1e-15), so the deepest point of a curve is where phi is least.
    """
    from toppra_contact.geometry.path import _signed_distance

    points = surface.project(np.zeros(3)) + rng.normal(size=(2000, 3)) * 0.1
    if surface is BOWL:  # inside the bowl's ball is free space; stay off its center (|D| = 0)
        points = points[np.linalg.norm(points - BOWL.center, axis=1) > 1e-3]
    order = np.argsort(surface.phi(points))
    depth = _signed_distance(surface, points[order])
    assert np.all(np.diff(depth) >= -1e-15)


@pytest.mark.parametrize("make, text", [
    (lambda: Cylinder([0.0, np.nan, 0.0], [0.0, 0.0, 1.0], 0.5), "cylinder center must be 3 finite numbers (x, y, z), got [0.0, nan, 0.0]"),
    (lambda: Cylinder([0.0, 1.5], [0.0, 0.0, 1.0], 0.5), "cylinder center must be 3 finite numbers (x, y, z), got [0.0, 1.5]"),
    (lambda: Cylinder([0.0, 1.5, 0.0], [0.0, 1.0], 0.5), "cylinder axis must be 3 finite numbers"),
    (lambda: Cylinder([0.0, 1.5, 0.0], [0.0, 0.0, 1.0], np.inf), "cylinder radius must be positive and finite, got inf m"),
    (lambda: Plane([0.0, 0.0, np.inf], [0.0, 0.0, 1.0]), "plane point must be 3 finite numbers"),
    (lambda: Plane([0.0, 0.0, 0.0], ["a", 0.0, 1.0]), "plane normal must be 3 finite numbers"),
    (lambda: Sphere([0.0, 0.0], 0.2), "sphere center must be 3 finite numbers"),
    (lambda: Sphere([0.0, 0.0, 0.0], np.nan), "sphere radius must be positive and finite, got nan m"),
])
def test_a_surface_made_in_python_needs_finite_3_vectors(make, text):
    """A task file's surface keys are checked by the parser; made in Python, a NaN or 2-vector center was kept and
    failed later (a broadcast error, or NaN everywhere): a GeometryError naming it, at once."""
    with pytest.raises(GeometryError) as caught:
        make()
    assert str(caught.value).startswith(text)


# normals where the gradient is zero or not finite: none, said, not NaN


class _Crossed(Plane):
    """The plane z = 0 crossed by the plane x = 0.3: phi = z (x - 0.3), whose gradient (z, 0, x - 0.3)
    vanishes on z = 0 at x = 0.3, a user's surface whose normal is undefined at one point of a stroke."""

    def phi(self, p):
        p = np.asarray(p, dtype=float)
        return p[..., 2] * (p[..., 0] - 0.3)

    def gradient(self, p):
        p = np.asarray(p, dtype=float)
        return np.stack([p[..., 2], np.zeros(p.shape[:-1]), p[..., 0] - 0.3], axis=-1)

    normal = Surface.normal  # the base class's D / |D|, as any surface of a user's that gives phi and D


@pytest.mark.parametrize("surface, point, says", [
    (Cylinder([0.0, 1.5, 0.0], [0.0, 0.0, 1.0], 0.5), [0.0, 1.5, 0.2], "Cylinder: the surface has no normal at p = [0.0, 1.5, 0.2] m"),
    (BALL, [0.5, 0.0, 0.1], "Sphere: the surface has no normal at p = [0.5, 0.0, 0.1] m"),
    (_Crossed([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), [0.3, 0.0, 0.0], "_Crossed: the surface has no normal at p = [0.3, 0.0, 0.0] m"),
], ids=["cylinder axis", "sphere centre", "a user's surface"])
def test_a_normal_where_the_gradient_vanishes_is_refused_naming_the_point(surface, point, says):
    """D / |D| with D = 0 was NaN (and a RuntimeWarning at most), which the constraint rows took for numbers."""
    points = np.array([[0.9, 0.0, 0.05], point, [0.9, 0.0, 0.05]])
    with pytest.raises(GeometryError) as caught:
        surface.normal(points)
    assert str(caught.value).startswith(says) and "length is 0" in str(caught.value), str(caught.value)
    assert caught.value.point_index == 1


@pytest.mark.parametrize("gradient, length", [([np.nan, 0.0, 1.0], "nan"), ([1e200, 1e200, 0.0], "inf")],
                         ids=["nan", "overflows"])
def test_a_normal_whose_gradient_is_not_finite_is_refused(gradient, length):
    """|D| = inf gave the normal 0, NaN gave NaN: neither is a direction."""

    class Odd(_Crossed):
        def gradient(self, p):
            return np.broadcast_to(np.array(gradient), np.shape(p)).copy()

    with pytest.raises(GeometryError, match=f"whose length is {length}"):
        Odd([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).normal(np.zeros(3))


def test_the_contact_directions_name_s_where_the_normal_is_undefined():
    """The planner's normals (robot.dynamics.contact_directions) come with the s of the point: a contact
    piece on the crossed planes from x = 0.5 to 0.1 passes x = 0.3 at s = 0.2 m, then lifts off."""
    from toppra_contact.geometry.path import ContourPath
    from toppra_contact.geometry.segments import PolynomialSegment
    from toppra_contact.robot.dynamics import contact_directions

    surface = _Crossed([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    stroke = PolynomialSegment.line([0.5, 0.0, 0.0], [0.1, 0.0, 0.0], 0.0)
    retract = PolynomialSegment.line([0.1, 0.0, 0.0], [0.0, 0.0, -0.2], stroke.s_end)
    path = ContourPath([stroke, retract], [surface, None])
    s = np.append(np.linspace(0.0, 0.4, 41), retract.s_end)  # every 0.01 m on the stroke, and the end
    assert stroke(0.2)[0].tolist() == [0.3, 0.0, 0.0]
    with pytest.raises(GeometryError) as caught:
        contact_directions(path, s, "right", 0.0)
    assert str(caught.value).startswith(
        "at s = 0.2 m on the contact piece [0, 0.4] m: _Crossed: the surface has no normal at p = [0.3, 0.0, 0.0] m"
    ), str(caught.value)
    assert np.all(np.isfinite(contact_directions(path, s + 1e-3, "right", 0.0)))
