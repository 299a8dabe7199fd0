"""Planning stage: feasibility before the solve, gridpoints, TOPP-RA, and the plan it gives.

Paper Sections 4.2-4.3: Theorem 4.1 splits the problem at rest points, each
piece one TOPP-RA instance; the result is a :class:`ContourPlan` s(t).

The names below are imported on first use (PEP 562): importing one module of the stage does not
import the others (a plan needs neither matplotlib nor meshcat nor MuJoCo).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from .planner import plan_contour, plan_path
    from .trajectory import ContourPlan

_SOURCES = {
    "plan_contour": ".planner",
    "plan_path": ".planner",
    "ContourPlan": ".trajectory",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_SOURCES[name], __name__), name)
