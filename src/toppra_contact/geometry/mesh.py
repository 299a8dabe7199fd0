r"""A part given as a closed triangle mesh (STL, OBJ, PLY; metres), read by trimesh (issue 15).

:math:`\phi(p)` is the signed distance to the mesh, positive in free space
(outside; trimesh's own sign is the opposite), with :math:`D` the unit
direction from the closest point of the mesh, :math:`|D| = 1`. It serves the
free-space checks of the approach, transfers and retract, which may dip into
the facets by ``tolerance`` (the faceting's depth, within which the CAM points
must lie). The contact itself is not with the facets but with the ribbon of
the fitted CAM curve and its normals (:mod:`.ribbon`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import GeometryError
from .segments import Segment
from .surfaces import Surface

#: How far (m) a CAM point may be from the mesh, and a free piece may dip into it, by default.
MESH_TOLERANCE = 1e-4


class MeshSurface(Surface):
    """Signed distance to a watertight, outward-facing triangle mesh (a ``trimesh.Trimesh`` or a file)."""

    faceted = True

    def __init__(self, mesh, tolerance: float = MESH_TOLERANCE) -> None:
        import trimesh

        if isinstance(mesh, (str, Path)):
            try:
                mesh = trimesh.load_mesh(str(mesh), process=True)
            except Exception as exc:  # trimesh raises many kinds on a bad file
                # the reader's own words, with its kind: a bare KeyError says only 'x'
                raise GeometryError(
                    f"cannot read the mesh {Path(mesh).name} (trimesh: {type(exc).__name__}: {exc}): it is not a valid "
                    "STL, OBJ or PLY file; give the part's closed triangle mesh in one of those formats"
                ) from None
            if isinstance(mesh, trimesh.Scene):
                mesh = mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise GeometryError("the mesh has no triangles: give a closed triangle mesh of the part")
        if not mesh.is_watertight:
            raise GeometryError(
                "the mesh is not watertight (it has holes or open edges), so inside and outside are not defined: "
                "close it (e.g. trimesh's fill_holes) or give a closed mesh of the part"
            )
        if mesh.volume < 0.0:
            raise GeometryError(
                "the mesh's facet normals point inwards (negative volume): flip them (trimesh's invert) so they "
                "point out of the part, into free space"
            )
        if not tolerance > 0.0:
            raise GeometryError(f"mesh_tolerance must be positive, got {tolerance}")
        self.mesh = mesh
        self._last: dict = {}  # the last points asked: their closest points (and signed distances, once asked)
        self.depth_tolerance = float(tolerance)

    def _closest(self, p: np.ndarray):
        """The points (N, 3), their closest points on the mesh, distances (unsigned) and closest faces."""
        import trimesh

        flat = np.asarray(p, dtype=float).reshape(-1, 3)
        key = flat.tobytes()
        if key not in self._last:  # phi, D and the normal are asked of the same points in turn
            closest, distance, face = trimesh.proximity.closest_point(self.mesh, flat)
            self._last = {key: (flat, closest, distance, face)}
        return self._last[key]

    def _signed(self, p: np.ndarray):
        """As :meth:`_closest`, the distance signed (negative inside): the inside test only where it is asked
        (it casts rays, four times the cost of the closest points; a CAM curve's checks need none)."""
        flat, closest, distance, face = self._closest(p)
        key = (flat.tobytes(), "signed")
        if key not in self._last:
            inside = self.mesh.contains(flat) if flat.size else np.zeros(0, bool)
            self._last[key] = np.where(inside, -distance, distance)
        return flat, closest, self._last[key], face

    def phi(self, p: np.ndarray) -> np.ndarray:
        shape = np.shape(p)[:-1]
        return self._signed(p)[2].reshape(shape)

    def gradient(self, p: np.ndarray) -> np.ndarray:
        flat, closest, signed, face = self._signed(p)
        rel = flat - closest
        norm = np.linalg.norm(rel, axis=1, keepdims=True)
        facet = self.mesh.face_normals[face]
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(norm > 1e-12, np.sign(signed)[:, None] * rel / norm, facet)
        return out.reshape(np.shape(p))

    def project(self, p: np.ndarray) -> np.ndarray:
        return self._closest(p)[1].reshape(np.shape(p))

    def project_many(self, p: np.ndarray) -> np.ndarray:
        return self._closest(p)[1]

    def distance(self, p: np.ndarray) -> float:
        return float(self._closest(p)[2][0])

    def normal(self, p: np.ndarray) -> np.ndarray:
        """The outward normal of the facet closest to p: on the mesh the signed distance has no gradient."""
        return self.mesh.face_normals[self._closest(p)[3]].reshape(np.shape(p))

    def contact_curve(self, entry, exit, direction, s_start) -> Segment:
        raise GeometryError(
            "a mesh has no contact curve of its own between entry and exit: give the CAM points, "
            "[path] curve = \"stroke.csv\" with normals"
        )

    def normal_turn_rate(self, curve: Segment) -> np.ndarray:
        raise GeometryError("the contact on a mesh is with its CAM curve's ribbon, not the facets")
