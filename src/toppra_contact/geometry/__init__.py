"""Geometry stage: surfaces, curve pieces, the contour path P(s) and the tool orientation R(s).

Paper Sections 4.1 and 5.1: the constraint surface phi(p) >= 0 (1.1), the
three-segment path (4.1)-(4.3) with impact-free entry (4.4). Nothing here knows
the robot.

The names below are imported on first use (PEP 562): importing one module of the stage does not
import the others (a plan needs neither matplotlib nor meshcat nor MuJoCo).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from .fitted import FittedSegment
    from .implicit import ImplicitSurface
    from .mesh import MeshSurface
    from .orientation import OrientationPath, orientation_path
    from .path import ContactCurve, ContourPath, contour_path, multi_contour_path
    from .surfaces import Cylinder, Plane, Sphere, Surface

_SOURCES = {
    "FittedSegment": ".fitted",
    "ImplicitSurface": ".implicit",
    "MeshSurface": ".mesh",
    "OrientationPath": ".orientation",
    "orientation_path": ".orientation",
    "ContactCurve": ".path",
    "ContourPath": ".path",
    "contour_path": ".path",
    "multi_contour_path": ".path",
    "Cylinder": ".surfaces",
    "Plane": ".surfaces",
    "Sphere": ".surfaces",
    "Surface": ".surfaces",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_SOURCES[name], __name__), name)
