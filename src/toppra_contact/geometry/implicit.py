r"""A surface given by any smooth :math:`\phi` as Python functions (issue 15): a torus, a free form.

``ImplicitSurface(phi, gradient, hessian=None)``: :math:`\phi(p)` (positive in
free space) and :math:`D = \partial\phi/\partial p` for points (N, 3), the
Hessian optional (central differences of D otherwise). Its contact curves are
fitted through points (:mod:`.fitted`); the closest point is found by Newton
steps along D, :math:`p \leftarrow p - \phi D^T / |D|^2`, then as the foot of
the normal through p.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..exceptions import GeometryError
from .segments import Segment
from .surfaces import Surface, unit_normals

#: Newton's method stops when |phi| / |D| is below this (m).
PROJECT_TOLERANCE = 1e-14

#: What each function must return for points (N, 3): the shape after N, and in words.
_RETURNS = {
    "phi": ((), "one value per point, shape (N,)"),
    "gradient": ((3,), "one row D = dphi/dp per point, shape (N, 3)"),
    "hessian": ((3, 3), "one 3 x 3 matrix per point, shape (N, 3, 3)"),
}


def _point(p: np.ndarray) -> list[float]:
    return (np.round(p, 6) + 0.0).tolist()


class ImplicitSurface(Surface):
    """phi(p) >= 0 in free space, from functions of points (N, 3) -> (N,) and (N, 3) [and (N, 3, 3)].

    What the functions return is checked at every call (its shape, and finite: a NaN phi is no free space)
    and refused as a GeometryError naming the function and the point.
    """

    def __init__(
        self,
        phi: Callable[[np.ndarray], np.ndarray],
        gradient: Callable[[np.ndarray], np.ndarray],
        hessian: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        for name, function in (("phi", phi), ("gradient", gradient), ("hessian", hessian)):
            if not (callable(function) or (name == "hessian" and function is None)):
                none = " (or None: central differences of the gradient)" if name == "hessian" else ""
                raise GeometryError(
                    f"ImplicitSurface: {name} must be a function of points (N, 3) that returns "
                    f"{_RETURNS[name][1]}{none}, got {repr(function)[:60]} ({type(function).__name__})"
                )
        self._phi, self._gradient, self._hessian = phi, gradient, hessian

    @staticmethod
    def _checked(name: str, function: Callable[[np.ndarray], np.ndarray], points: np.ndarray) -> np.ndarray:
        """``function(points)`` for points (N, 3), refused unless of the shape and finite that ``name`` must be.

        NaN is the one value no comparison sees: the free-space checks would take a NaN phi for free space.
        """
        tail, what = _RETURNS[name]
        raw = function(points)
        try:
            out = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            raise GeometryError(
                f"ImplicitSurface: {name} returned {type(raw).__name__} {str(raw)[:60]!r} for points (N, 3), not "
                f"numbers: it must return {what}"
            ) from None
        n = points.shape[0]
        if out.shape != (n, *tail):
            turned = " (transposed: give one row per point)" if name == "gradient" and out.shape == (3, n) else ""
            raise GeometryError(
                f"ImplicitSurface: {name} returned shape {out.shape} for {n} point{'s' * (n != 1)} (an array of "
                f"shape ({n}, 3)){turned}: it must return {what}"
            )
        finite = np.isfinite(out.reshape(n, int(np.prod(tail)))).all(axis=1)
        if not finite.all():
            k = int(np.argmin(finite))
            value = out[k].tolist() if tail else float(out[k])
            raise GeometryError(
                f"ImplicitSurface: {name} returned {value} at p = {_point(points[k])} m: it must be finite wherever "
                "the path goes (the approach, the contact curve, the transfers and the retract): define it there"
            )
        return out

    def phi(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return self._checked("phi", self._phi, p.reshape(-1, 3)).reshape(p.shape[:-1])

    def gradient(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return self._checked("gradient", self._gradient, p.reshape(-1, 3)).reshape(p.shape)

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return self.hessians(np.asarray(p, dtype=float).reshape(1, 3))[0]

    def hessians(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        if self._hessian is None:
            return self._differenced_hessians(p)
        return self._checked("hessian", self._hessian, p)

    def _unit_gradient(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """D(x) and |D(x)| > 0 at a point (3,): where D vanishes the surface has no normal to step along."""
        D = self.gradient(x)
        norm = float(np.linalg.norm(D))
        if not 0.0 < norm < np.inf:  # |D| overflows for entries beyond 1e154: no step along D either
            raise GeometryError(
                f"ImplicitSurface: gradient returned {D.tolist()} at p = {_point(x)} m (phi = {float(self.phi(x)):.3g}): "
                "the surface has no normal there, so no point can be put onto it along D; give a phi whose "
                "gradient does not vanish on and near the surface"
            )
        return D, norm

    def normal(self, p: np.ndarray) -> np.ndarray:
        """Unit normal D^T / |D|, pointing into free space; a GeometryError where |D| is 0 or not finite (none there)."""
        return unit_normals(self, self.gradient(p), p)

    def project(self, p: np.ndarray) -> np.ndarray:
        """The foot of p on the surface: Newton along D, then the nearest point of the surface near it."""
        p = np.asarray(p, dtype=float)
        x = p.copy()
        for _ in range(100):
            D, norm = self._unit_gradient(x)
            step = float(self.phi(x)) / float(D @ D)
            x = x - step * D
            # slide along the surface towards the closest point: remove the tangential part of x - p
            G, length = self._unit_gradient(x)
            n = G / length
            rel = x - p
            x = x - (rel - (rel @ n) * n)
            if abs(step) * norm < PROJECT_TOLERANCE and np.linalg.norm(rel - (rel @ n) * n) < PROJECT_TOLERANCE:
                return x
        if abs(float(self.phi(x))) / self._unit_gradient(x)[1] > 1e-9:
            raise GeometryError(f"no point of the surface found near {np.round(p, 6).tolist()}")
        return x

    def contact_curve(self, entry, exit, direction, s_start) -> Segment:
        raise GeometryError("an implicit surface has no contact curve of its own: fit one through points (waypoints)")

    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        raise GeometryError(
            "orientation = 'normal' on an implicit surface follows the normal field of a curve fitted through "
            "points (normal_derivatives): this curve gives none"
        )
