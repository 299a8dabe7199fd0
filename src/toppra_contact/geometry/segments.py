"""Curve pieces P(s) of a contour path (paper Section 4.1, 5.1).

Each piece is defined on a closed parameter interval ``[s_start, s_end]`` and
evaluated in absolute path parameter s, so that its coefficients compare
directly with the paper's (5.8) and (5.12).
"""

from __future__ import annotations

import abc

import numpy as np
from numpy.polynomial import polynomial as npoly

from ..exceptions import GeometryError


class Segment(abc.ABC):
    """A smooth curve piece P(s), s in [s_start, s_end], in 3-D."""

    s_start: float
    s_end: float

    @abc.abstractmethod
    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        """P(s), P'(s) or P''(s) for s of shape (N,); returns shape (N, 3)."""

    @property
    def length(self) -> float:
        """Parameter length s_end - s_start."""
        return self.s_end - self.s_start


class PolynomialSegment(Segment):
    """P(s) = sum_k coeffs[k] s^k: the lines (5.5, 5.7) and quadratic blends (5.9, 5.11).

    Attributes:
        coeffs: Shape (degree + 1, 3), increasing powers of the absolute parameter s.
    """

    def __init__(self, coeffs: np.ndarray, s_start: float, s_end: float) -> None:
        self.coeffs = np.asarray(coeffs, dtype=float)
        self.s_start = float(s_start)
        self.s_end = float(s_end)
        self._derivatives = [self.coeffs, npoly.polyder(self.coeffs, 1), npoly.polyder(self.coeffs, 2)]

    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        c = self._derivatives[order] if order < 3 else npoly.polyder(self.coeffs, order)
        return npoly.polyval(np.asarray(s, dtype=float), c).T.reshape(-1, 3)

    @classmethod
    def line(cls, p_a: np.ndarray, p_b: np.ndarray, s_a: float) -> "PolynomialSegment":
        """Unit-speed straight line from p_a at s_a to p_b at s_a + |p_b - p_a| (5.5, 5.7)."""
        p_a, p_b = np.asarray(p_a, float), np.asarray(p_b, float)
        length = float(np.linalg.norm(p_b - p_a))
        if length == 0.0:
            raise GeometryError(f"zero-length line segment at {p_a.tolist()} m")
        unit = (p_b - p_a) / length
        return cls(np.array([p_a - s_a * unit, unit]), s_a, s_a + length)

    @classmethod
    def quadratic(
        cls,
        p_a: np.ndarray,
        s_a: float,
        p_b: np.ndarray,
        s_b: float,
        tangent: np.ndarray,
        s_tangent: float,
    ) -> "PolynomialSegment":
        """Quadratic through p_a at s_a and p_b at s_b with P'(s_tangent) = tangent.

        With s_tangent the end that touches the surface and tangent the contact
        curve's P' there, the path is C^1 at that breakpoint (5.9-5.12).
        """
        if not s_b > s_a:
            raise GeometryError(f"zero-length quadratic segment at {np.asarray(p_a).tolist()} m")
        rows = np.array(
            [[1.0, s_a, s_a**2], [1.0, s_b, s_b**2], [0.0, 1.0, 2.0 * s_tangent]]
        )
        rhs = np.array([p_a, p_b, tangent], dtype=float)
        return cls(np.linalg.solve(rows, rhs), s_a, s_b)

    @classmethod
    def hermite(
        cls,
        p_a: np.ndarray,
        s_a: float,
        tangent_a: np.ndarray,
        p_b: np.ndarray,
        s_b: float,
        tangent_b: np.ndarray,
    ) -> "PolynomialSegment":
        """Cubic with P(s_a) = p_a, P'(s_a) = tangent_a, P(s_b) = p_b, P'(s_b) = tangent_b.

        A transfer between two contact curves that is C^1 at both ends, so
        that neither the exit nor the next entry needs a stop (4.23, 4.24).
        """
        if not s_b > s_a:
            raise GeometryError(f"zero-length cubic segment at {np.asarray(p_a).tolist()} m")
        rows = np.array(
            [
                [1.0, s_a, s_a**2, s_a**3],
                [1.0, s_b, s_b**2, s_b**3],
                [0.0, 1.0, 2.0 * s_a, 3.0 * s_a**2],
                [0.0, 1.0, 2.0 * s_b, 3.0 * s_b**2],
            ]
        )
        rhs = np.array([p_a, p_b, tangent_a, tangent_b], dtype=float)
        return cls(np.linalg.solve(rows, rhs), s_a, s_b)


    @classmethod
    def through(cls, conditions: list[tuple[float, int, np.ndarray]], s_a: float, s_b: float) -> "PolynomialSegment":
        r"""The polynomial of degree len(conditions) - 1 with :math:`P^{(k)}(s) = v` for each (s, k, v).

        The curvature-continuous (G2) blends: with P, P' and P'' of the contact curve at the end
        that touches it and P at the other, a cubic; with both ends on curves, a quintic.
        """
        if not s_b > s_a:
            raise GeometryError(f"zero-length blend at {np.asarray(conditions[0][2]).tolist()} m")
        degree = len(conditions) - 1
        rows, rhs = [], []
        for s, order, value in conditions:
            row = np.zeros(degree + 1)
            for j in range(order, degree + 1):
                row[j] = np.prod(np.arange(j - order + 1, j + 1)) * s ** (j - order)
            rows.append(row)
            rhs.append(np.asarray(value, dtype=float))
        return cls(np.linalg.solve(np.array(rows), np.array(rhs)), s_a, s_b)


class HelixSegment(Segment):
    r"""Unit-speed helix (a circular arc when the height is constant) on a cylinder (5.6).

    :math:`P(s) = c + r(\cos\theta\, e_1 + \sin\theta\, e_2) + h\, a` with
    :math:`\theta, h` affine in s and :math:`|P'(s)| = 1`.
    """

    def __init__(
        self,
        center: np.ndarray,
        e1: np.ndarray,
        e2: np.ndarray,
        axis: np.ndarray,
        radius: float,
        theta: tuple[float, float],
        height: tuple[float, float],
        s_start: float,
    ) -> None:
        self.center, self.e1, self.e2, self.axis = (np.asarray(v, float) for v in (center, e1, e2, axis))
        self.radius = float(radius)
        self.theta0 = float(theta[0])
        self.h0 = float(height[0])
        dtheta = theta[1] - theta[0]
        dh = height[1] - height[0]
        length = float(np.hypot(self.radius * dtheta, dh))
        if length == 0.0:
            raise GeometryError("zero-length contact arc: entry and exit coincide")
        self.omega = dtheta / length  # dtheta/ds
        self.rate = dh / length  # dh/ds
        self.s_start = float(s_start)
        self.s_end = float(s_start) + length

    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        s = np.asarray(s, dtype=float).reshape(-1)
        theta = self.theta0 + self.omega * (s - self.s_start)
        cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
        r, w = self.radius, self.omega
        if order == 0:
            h = self.h0 + self.rate * (s - self.s_start)
            return self.center + r * (cos * self.e1 + sin * self.e2) + h[:, None] * self.axis
        if order == 1:
            return r * w * (-sin * self.e1 + cos * self.e2) + self.rate * self.axis
        if order == 2:
            return -r * w**2 * (cos * self.e1 + sin * self.e2)
        raise ValueError(f"order {order} is not supported")
