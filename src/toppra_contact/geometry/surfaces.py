r"""Constraint surfaces :math:`\phi(p) \ge 0` (paper eq. 1.1, 2.4).

A surface gives the constraint function :math:`\phi(p)` (positive in free
space, zero on the surface) and its gradient :math:`D(p) = \partial\phi/\partial p`
(eq. 2.2), both in 3-D world coordinates. The contact force on the tool is
:math:`f = D^T(p) \lambda` with :math:`\lambda \ge 0` (eq. 2.2, 2.5), so it
always points into free space.

Each surface builds its own contact curve between an entry and an exit point
(:meth:`Surface.contact_curve`): the straight segment on a :class:`Plane`, the
great-circle arc on a :class:`Sphere`, the circular arc or helix on a
:class:`Cylinder`. On each of these curves the unit normal turns uniformly, at
the constant angular velocity :meth:`Surface.normal_turn_rate`, which is what the
tool orientation of ``orientation = "normal"`` follows.
"""

from __future__ import annotations

import abc
import functools
from dataclasses import dataclass

import numpy as np

from ..exceptions import GeometryError
from .segments import HelixSegment, PolynomialSegment, Segment


#: Relative step of the central differences in :meth:`Surface.hessian`.
HESSIAN_STEP = 1e-5


def _not_own_arc(kind: str) -> GeometryError:
    """The normal of a surface turns at a constant rate only along the surface's own arcs (helices)."""
    return GeometryError(
        f"{kind}: normal_turn_rate is defined along the surface's own arcs only; a curve of another kind "
        "(one fitted through points) gives its normal field by normal_derivatives instead"
    )


def _read_only(value: np.ndarray) -> np.ndarray:
    """A quadric's constant Hessian, kept on the instance (``functools.cached_property``: the simulators
    ask for it at every step) and shared by every caller, so not to be written to."""
    value.flags.writeable = False
    return value


class Surface(abc.ABC):
    """A constraint surface :math:`\\phi(p) = 0` bounding free space :math:`\\phi(p) > 0`.

    Attributes:
        directions: The values ``contact_curve`` accepts for ``direction``, the
            default first; empty if the contact curve is unique (no direction).
    """

    directions: tuple[str, ...] = ()
    #: True where phi is quadratic in p (its Hessian the same everywhere).
    constant_hessian: bool = False

    @abc.abstractmethod
    def phi(self, p: np.ndarray) -> np.ndarray:
        """Constraint function :math:`\\phi(p)` for points of shape (3,) or (N, 3)."""

    @abc.abstractmethod
    def gradient(self, p: np.ndarray) -> np.ndarray:
        """Row vector :math:`D(p) = \\partial\\phi/\\partial p`, shape (3,) or (N, 3)."""

    @abc.abstractmethod
    def project(self, p: np.ndarray) -> np.ndarray:
        """Closest point of the surface to ``p`` (shape (3,))."""

    @abc.abstractmethod
    def contact_curve(
        self, entry: np.ndarray, exit: np.ndarray, direction: str | None, s_start: float
    ) -> Segment:
        """Unit-speed curve on the surface from ``entry`` (at ``s_start``) to ``exit``.

        ``direction`` is one of :attr:`directions` (None for the default).
        """

    @abc.abstractmethod
    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        """Angular velocity w (world axes, per unit s) of the unit normal along ``curve``.

        ``curve`` is one this surface's :meth:`contact_curve` built; along it
        n(P(s)) = exp((s - s_start) [w]x) n(P(s_start)).
        """

    def _direction(self, direction: str | None) -> str | None:
        """The direction to use, or a GeometryError naming the allowed ones."""
        name = type(self).__name__.lower()
        if not self.directions:
            if direction is not None:
                raise GeometryError(
                    f"{name}: the contact curve is unique, 'direction' does not apply (got '{direction}'): remove it"
                )
            return None
        if direction is None:
            return self.directions[0]
        if direction not in self.directions:
            raise GeometryError(
                f"{name}: direction must be one of {list(self.directions)}, got '{direction}'"
            )
        return direction

    def phi_polynomial(self, coeffs: np.ndarray) -> np.ndarray | None:
        """:math:`\\phi(P(x))` along a polynomial curve :math:`P(x) = \\sum_k c_k x^k` (``coeffs`` (K, 3)).

        Coefficients in increasing powers of x, or None where :math:`\\phi` is not
        a polynomial in p (this default). A surface that gives them must have its
        first-order distance :math:`\\phi / |D|` increasing with :math:`\\phi` alone,
        so that the deepest point of a polynomial piece is where :math:`\\phi(P)`
        is least (the free-space check of :mod:`toppra_contact.path`).
        """
        return None

    def hessian(self, p: np.ndarray) -> np.ndarray:
        """Second derivative :math:`\\partial^2\\phi/\\partial p^2` at a point (3,), shape (3, 3).

        It enters the constraint drift :math:`\\dot p^T \\nabla^2\\phi\\, \\dot p` of the
        constrained dynamics. This default differentiates :meth:`gradient` by central
        differences, exact up to rounding when :math:`\\phi` is quadratic; surfaces
        override it with the closed form.
        """
        p = np.asarray(p, dtype=float)
        h = HESSIAN_STEP * max(1.0, float(np.linalg.norm(p)))
        steps = h * np.eye(3)
        return (self.gradient(p + steps) - self.gradient(p - steps)).T / (2.0 * h)

    def hessians(self, p: np.ndarray) -> np.ndarray:
        """:meth:`hessian` at points (N, 3), shape (N, 3, 3): central differences of :meth:`gradient`, batched."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        if self.constant_hessian:
            return np.broadcast_to(self.hessian(p[0] if p.size else np.zeros(3)), (p.shape[0], 3, 3))
        if type(self).hessian is not Surface.hessian:  # a closed form
            return np.array([self.hessian(x) for x in p]).reshape(-1, 3, 3)
        return self._differenced_hessians(p)

    def _differenced_hessians(self, p: np.ndarray) -> np.ndarray:
        """Central differences of :meth:`gradient` at points (N, 3), as :meth:`hessian` takes them."""
        h = HESSIAN_STEP * np.maximum(1.0, np.linalg.norm(p, axis=1))[:, None, None]
        steps = h * np.eye(3)  # (N, 3, 3): row j the step along axis j
        ahead = self.gradient((p[:, None, :] + steps).reshape(-1, 3)).reshape(-1, 3, 3)
        behind = self.gradient((p[:, None, :] - steps).reshape(-1, 3)).reshape(-1, 3, 3)
        return ((ahead - behind) / (2.0 * h)).transpose(0, 2, 1)

    def project_many(self, p: np.ndarray) -> np.ndarray:
        """:meth:`project` of points (N, 3), shape (N, 3)."""
        return np.array([self.project(x) for x in np.asarray(p, dtype=float).reshape(-1, 3)]).reshape(-1, 3)

    def distance(self, p: np.ndarray) -> float:
        """Euclidean distance from ``p`` to the surface."""
        return float(np.linalg.norm(np.asarray(p, dtype=float) - self.project(p)))

    def normal(self, p: np.ndarray) -> np.ndarray:
        """Unit normal :math:`D^T / |D|`, pointing into free space; a GeometryError where |D| is 0 or not finite."""
        return unit_normals(self, self.gradient(p), p)


def unit_normals(surface: Surface, gradient: np.ndarray, p: np.ndarray) -> np.ndarray:
    """:math:`D^T / |D|` of gradients D at points p ((3,) or (N, 3)); a GeometryError naming the first point
    where |D| is 0 or not finite (a user's phi, or a cylinder's axis, a sphere's centre), where there is no
    normal: the division would give NaN normals that every later stage takes for numbers.

    The error's ``point_index`` is that point's row, so that a caller that knows the points' s can name it.
    """
    d = np.asarray(gradient, dtype=float)
    with np.errstate(over="ignore"):  # an overflowing |D| is refused below, by name
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
    # two reductions, not a mask over every sample: the hot path's normals cost no more (NaN fails both)
    if norm.size and not (norm.min() > 0.0 and norm.max() < np.inf):
        flat, rows = np.asarray(p, dtype=float).reshape(-1, 3), d.reshape(-1, 3)
        k = int(np.argmin((norm.reshape(-1) > 0.0) & (norm.reshape(-1) < np.inf)))
        error = GeometryError(
            f"{type(surface).__name__}: the surface has no normal at p = {(np.round(flat[k], 6) + 0.0).tolist()} m: the gradient "
            f"D = dphi/dp there is {rows[k].tolist()}, whose length is {float(norm.reshape(-1)[k]):.3g}, so D/|D| is "
            "undefined: keep the path off the surface's singular points (a cylinder's axis, a sphere's centre), or "
            "give a phi whose gradient is finite and non-zero wherever the path touches the surface"
        )
        error.point_index = k
        raise error
    return d / norm


def _squared_norm(coeffs: np.ndarray) -> np.ndarray:
    """|V(x)|^2 for the polynomial vector V(x) = sum_k coeffs[k] x^k (coeffs (K, 3)), increasing powers."""
    return sum(np.convolve(c, c) for c in coeffs.T)  # the product of two power series: (2K - 1,)


def _vector(what: str, value) -> np.ndarray:
    """``value`` as a point or direction in space: 3 finite numbers, else a GeometryError naming ``what``."""
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        vector = None
    if vector is None or vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise GeometryError(f"{what} must be 3 finite numbers (x, y, z), got {value!r}")
    return vector


def _radius(what: str, radius) -> float:
    """A positive finite radius (m), else a GeometryError naming ``what``."""
    if not (np.isfinite(radius) and radius > 0.0):
        raise GeometryError(f"{what} radius must be positive and finite, got {radius} m")
    return float(radius)


@dataclass(frozen=True)
class Cylinder(Surface):
    r"""Infinite circular cylinder, free space outside.

    :math:`\phi(p) = |(p - c)_\perp|^2 - r^2`, with :math:`(p - c)_\perp` the part of
    :math:`p - c` orthogonal to the unit axis :math:`a`. With :math:`c = (0, 1.5, 0)`,
    :math:`a = e_z`, :math:`r = 0.5` this is the paper's circle (5.2), scale included,
    so that :math:`D = (2x, 2(y - 1.5), 0)` as in (5.3).
    """

    constant_hessian = True

    center: np.ndarray
    axis: np.ndarray
    radius: float
    directions = ("ccw", "cw")

    def __post_init__(self) -> None:
        axis = _vector("cylinder axis", self.axis)
        norm = np.linalg.norm(axis)
        if not norm > 0.0:
            raise GeometryError("cylinder axis must be a non-zero vector")
        object.__setattr__(self, "radius", _radius("cylinder", self.radius))
        object.__setattr__(self, "axis", axis / norm)
        object.__setattr__(self, "center", _vector("cylinder center", self.center))

    def _radial(self, p: np.ndarray) -> np.ndarray:
        rel = np.asarray(p, dtype=float) - self.center
        return rel - (rel @ self.axis)[..., None] * self.axis

    def phi(self, p: np.ndarray) -> np.ndarray:
        rho = self._radial(p)
        return (rho * rho).sum(axis=-1) - self.radius**2

    def gradient(self, p: np.ndarray) -> np.ndarray:
        return 2.0 * self._radial(p)

    @functools.cached_property
    def _hessian(self) -> np.ndarray:
        return _read_only(2.0 * (np.eye(3) - np.outer(self.axis, self.axis)))

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return self._hessian

    def phi_polynomial(self, coeffs: np.ndarray) -> np.ndarray:
        """|rho(x)|^2 - r^2, rho the radial part of P(x) - c; phi / |D| = phi / (2 sqrt(phi + r^2)) grows with phi."""
        rel = np.array(coeffs, dtype=float)
        rel[0] -= self.center
        rho = rel - (rel @ self.axis)[:, None] * self.axis
        phi = _squared_norm(rho)
        phi[0] -= self.radius**2
        return phi

    def project(self, p: np.ndarray) -> np.ndarray:
        rho = self._radial(p)
        norm = np.linalg.norm(rho)
        if norm == 0.0:
            raise GeometryError(f"point {np.asarray(p).tolist()} m lies on the cylinder axis")
        return np.asarray(p, dtype=float) + (self.radius / norm - 1.0) * rho

    def project_many(self, p: np.ndarray) -> np.ndarray:
        """:meth:`project` of each point (N, 3) at once (a CAM curve's many points)."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        rho = self._radial(p)
        norm = np.linalg.norm(rho, axis=1)
        for k in np.flatnonzero(norm == 0.0)[:1]:
            raise GeometryError(f"point {p[k].tolist()} m lies on the cylinder axis")
        return p + (self.radius / norm - 1.0)[:, None] * rho

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors (e1, e2) with (e1, e2, axis) right-handed."""
        helper = np.eye(3)[int(np.argmin(np.abs(self.axis)))]
        e1 = np.cross(helper, self.axis)
        e1 /= np.linalg.norm(e1)
        return e1, np.cross(self.axis, e1)

    def cylindrical(self, p: np.ndarray) -> tuple[float, float]:
        """Angle about the axis (right-hand rule, from ``frame()[0]``) and height along it."""
        e1, e2 = self.frame()
        rel = np.asarray(p, dtype=float) - self.center
        return float(np.arctan2(rel @ e2, rel @ e1)), float(rel @ self.axis)

    def contact_curve(
        self, entry: np.ndarray, exit: np.ndarray, direction: str | None, s_start: float
    ) -> Segment:
        """Circular arc (same height) or helix (different heights) about the axis.

        ``direction`` is the sense of travel about the axis by the right-hand
        rule: ``"ccw"`` (increasing angle, the default) or ``"cw"``.
        """
        direction = self._direction(direction)
        theta1, h1 = self.cylindrical(entry)
        theta2, h2 = self.cylindrical(exit)
        turn = (theta2 - theta1) % (2.0 * np.pi)
        if direction == "cw":
            turn = turn - 2.0 * np.pi if turn > 0.0 else 0.0
        if turn == 0.0 and h1 == h2:
            raise GeometryError("cylinder: entry and exit are the same point")
        e1, e2 = self.frame()
        return HelixSegment(
            self.center, e1, e2, self.axis, self.radius, (theta1, theta1 + turn), (h1, h2), s_start
        )

    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        """The radial normal turns about the axis at d(theta)/ds."""
        if not isinstance(curve, HelixSegment):
            raise _not_own_arc("cylinder")
        return curve.omega * self.axis


@dataclass(frozen=True)
class Plane(Surface):
    r"""Plane through ``point`` with unit ``normal`` pointing into free space.

    :math:`\phi(p) = n \cdot (p - p_0)`, the signed distance, so :math:`D = n^T`
    and :math:`|D| = 1`. The contact curve is the straight segment from entry to
    exit, which is unique: a plane takes no ``direction``.
    """

    constant_hessian = True

    point: np.ndarray
    normal_vector: np.ndarray

    def __post_init__(self) -> None:
        normal = _vector("plane normal", self.normal_vector)
        norm = np.linalg.norm(normal)
        if not norm > 0.0:
            raise GeometryError("plane normal must be a non-zero vector")
        object.__setattr__(self, "normal_vector", normal / norm)
        object.__setattr__(self, "point", _vector("plane point", self.point))

    def phi(self, p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=float) - self.point) @ self.normal_vector

    def gradient(self, p: np.ndarray) -> np.ndarray:
        out = np.empty(np.shape(p))
        out[...] = self.normal_vector
        return out

    def normal(self, p: np.ndarray) -> np.ndarray:
        """The unit normal: the gradient is one already."""
        return self.gradient(p)

    @functools.cached_property
    def _hessian(self) -> np.ndarray:
        return _read_only(np.zeros((3, 3)))

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return self._hessian

    def phi_polynomial(self, coeffs: np.ndarray) -> np.ndarray:
        """n . (P(x) - p_0); phi / |D| = phi (|D| = 1)."""
        phi = np.asarray(coeffs, dtype=float) @ self.normal_vector
        phi[0] -= self.point @ self.normal_vector
        return phi

    def project(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return p - self.phi(p) * self.normal_vector

    def project_many(self, p: np.ndarray) -> np.ndarray:
        """:meth:`project` of each point (N, 3) at once."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        return p - self.phi(p)[:, None] * self.normal_vector

    def contact_curve(
        self, entry: np.ndarray, exit: np.ndarray, direction: str | None, s_start: float
    ) -> Segment:
        """Unit-speed straight segment from entry to exit (5.5 on the plane)."""
        self._direction(direction)
        if np.linalg.norm(np.asarray(exit, float) - np.asarray(entry, float)) == 0.0:
            raise GeometryError("plane: entry and exit are the same point")
        return PolynomialSegment.line(entry, exit, s_start)

    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        """The normal of a plane does not turn."""
        return np.zeros(3)


@dataclass(frozen=True)
class Sphere(Surface):
    r"""Sphere of ``radius`` about ``center``; free space outside, or inside for a bowl.

    :math:`\phi(p) = \pm(|p - c|^2 - r^2)` (``+`` outside, ``-`` with ``inside``), the
    same scale as the cylinder's, so :math:`D = \pm 2 (p - c)^T`. The contact
    curve is an arc of the great circle through entry and exit: ``direction =
    "short"`` (default) takes the minor arc, ``"long"`` the major one. Antipodal
    entry and exit lie on infinitely many great circles and are an error.
    """

    constant_hessian = True

    center: np.ndarray
    radius: float
    inside: bool = False
    directions = ("short", "long")

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _radius("sphere", self.radius))
        object.__setattr__(self, "center", _vector("sphere center", self.center))
        object.__setattr__(self, "inside", bool(self.inside))

    @property
    def _sign(self) -> float:
        return -1.0 if self.inside else 1.0

    def phi(self, p: np.ndarray) -> np.ndarray:
        rel = np.asarray(p, dtype=float) - self.center
        return self._sign * ((rel * rel).sum(axis=-1) - self.radius**2)

    def gradient(self, p: np.ndarray) -> np.ndarray:
        return self._sign * 2.0 * (np.asarray(p, dtype=float) - self.center)

    @functools.cached_property
    def _hessian(self) -> np.ndarray:
        return _read_only(self._sign * 2.0 * np.eye(3))

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return self._hessian

    def phi_polynomial(self, coeffs: np.ndarray) -> np.ndarray:
        """+-(|P(x) - c|^2 - r^2); phi / |D| = phi / (2 sqrt(r^2 +- phi)) grows with phi on either side."""
        rel = np.array(coeffs, dtype=float)
        rel[0] -= self.center
        phi = _squared_norm(rel)
        phi[0] -= self.radius**2
        return self._sign * phi

    def project(self, p: np.ndarray) -> np.ndarray:
        rel = np.asarray(p, dtype=float) - self.center
        norm = np.linalg.norm(rel)
        if norm == 0.0:
            raise GeometryError(f"point {np.asarray(p).tolist()} m is the sphere's center")
        return self.center + self.radius * rel / norm

    def project_many(self, p: np.ndarray) -> np.ndarray:
        """:meth:`project` of each point (N, 3) at once."""
        rel = np.asarray(p, dtype=float).reshape(-1, 3) - self.center
        norm = np.linalg.norm(rel, axis=1)
        for k in np.flatnonzero(norm == 0.0)[:1]:
            raise GeometryError(f"point {(rel[k] + self.center).tolist()} m is the sphere's center")
        return self.center + self.radius * rel / norm[:, None]

    def contact_curve(
        self, entry: np.ndarray, exit: np.ndarray, direction: str | None, s_start: float
    ) -> Segment:
        """Unit-speed arc of the great circle from entry to exit."""
        direction = self._direction(direction)
        e1 = (np.asarray(entry, dtype=float) - self.center) / self.radius
        rel2 = (np.asarray(exit, dtype=float) - self.center) / self.radius
        angle = float(np.arctan2(np.linalg.norm(np.cross(e1, rel2)), e1 @ rel2))
        if angle == 0.0:
            raise GeometryError("sphere: entry and exit are the same point")
        ortho = rel2 - (rel2 @ e1) * e1
        if np.linalg.norm(ortho) < 1e-9:
            raise GeometryError(
                "sphere: entry and exit are antipodal, so no single great circle joins them: move one"
            )
        e2 = ortho / np.linalg.norm(ortho)
        if direction == "long":
            angle -= 2.0 * np.pi
        axis = np.cross(e1, e2)
        return HelixSegment(self.center, e1, e2, axis, self.radius, (0.0, angle), (0.0, 0.0), s_start)

    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        """The radial normal turns about the great circle's axis at d(theta)/ds = +-1/r."""
        if not isinstance(curve, HelixSegment):
            raise _not_own_arc("sphere")
        return curve.omega * curve.axis

