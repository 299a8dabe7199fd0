r"""Constraint surfaces :math:`\phi(p) \ge 0` (paper eq. 1.1, 2.4).

A surface gives the constraint function :math:`\phi(p)` (positive in free
space, zero on the surface) and its gradient :math:`D(p) = \partial\phi/\partial p`
(eq. 2.2), both in 3-D world coordinates. The contact force on the tool is
:math:`f = D^T(p) \lambda` with :math:`\lambda \ge 0` (eq. 2.2, 2.5), so it
always points into free space.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from .exceptions import GeometryError
from .segments import HelixSegment, Segment


#: Relative step of the central differences in :meth:`Surface.hessian`.
HESSIAN_STEP = 1e-5


class Surface(abc.ABC):
    """A constraint surface :math:`\\phi(p) = 0` bounding free space :math:`\\phi(p) > 0`."""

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
        self, entry: np.ndarray, exit: np.ndarray, direction: str, s_start: float
    ) -> Segment:
        """Unit-speed curve on the surface from ``entry`` (at ``s_start``) to ``exit``."""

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

    def distance(self, p: np.ndarray) -> float:
        """Euclidean distance from ``p`` to the surface."""
        return float(np.linalg.norm(np.asarray(p, dtype=float) - self.project(p)))

    def normal(self, p: np.ndarray) -> np.ndarray:
        """Unit normal :math:`D^T / |D|`, pointing into free space."""
        d = self.gradient(p)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Cylinder(Surface):
    r"""Infinite circular cylinder, free space outside.

    :math:`\phi(p) = |(p - c)_\perp|^2 - r^2`, with :math:`(p - c)_\perp` the part of
    :math:`p - c` orthogonal to the unit axis :math:`a`. With :math:`c = (0, 1.5, 0)`,
    :math:`a = e_z`, :math:`r = 0.5` this is the paper's circle (5.2), scale included,
    so that :math:`D = (2x, 2(y - 1.5), 0)` as in (5.3).
    """

    center: np.ndarray
    axis: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        axis = np.asarray(self.axis, dtype=float)
        norm = np.linalg.norm(axis)
        if not norm > 0.0:
            raise GeometryError("cylinder axis must be a non-zero vector")
        if not self.radius > 0.0:
            raise GeometryError(f"cylinder radius must be positive, got {self.radius}")
        object.__setattr__(self, "axis", axis / norm)
        object.__setattr__(self, "center", np.asarray(self.center, dtype=float))
        object.__setattr__(self, "radius", float(self.radius))

    def _radial(self, p: np.ndarray) -> np.ndarray:
        rel = np.asarray(p, dtype=float) - self.center
        return rel - (rel @ self.axis)[..., None] * self.axis

    def phi(self, p: np.ndarray) -> np.ndarray:
        rho = self._radial(p)
        return np.sum(rho * rho, axis=-1) - self.radius**2

    def gradient(self, p: np.ndarray) -> np.ndarray:
        return 2.0 * self._radial(p)

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return 2.0 * (np.eye(3) - np.outer(self.axis, self.axis))

    def project(self, p: np.ndarray) -> np.ndarray:
        rho = self._radial(p)
        norm = np.linalg.norm(rho)
        if norm == 0.0:
            raise GeometryError(f"point {np.asarray(p).tolist()} lies on the cylinder axis")
        return np.asarray(p, dtype=float) + (self.radius / norm - 1.0) * rho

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
        self, entry: np.ndarray, exit: np.ndarray, direction: str, s_start: float
    ) -> Segment:
        """Circular arc (same height) or helix (different heights) about the axis.

        ``direction`` is the sense of travel about the axis by the right-hand
        rule: ``"ccw"`` (increasing angle) or ``"cw"``.
        """
        if direction not in ("ccw", "cw"):
            raise GeometryError(
                f"cylinder: direction must be 'ccw' or 'cw' (sense about the axis), got '{direction}'"
            )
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
