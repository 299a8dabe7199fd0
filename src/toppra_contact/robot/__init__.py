"""Robot stage: the Pinocchio model, the joint path Q(s), the dynamics along it and the impact law.

Paper Sections 2-3 and eqs. (4.5)-(4.10): M(q) q'' + F(q, q') = T + J^T D^T lambda,
p = H(q), Q(s) = H^{-1}(P(s)), and the impulse (3.2) of Theorem 3.1.

The names below are imported on first use (PEP 562): importing one module of the stage does not
import the others (a plan needs neither matplotlib nor meshcat nor MuJoCo).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from .dynamics import constant_force
    from .impact import ImpactWarning
    from .kinematics import JointPath
    from .model import Robot

_SOURCES = {
    "constant_force": ".dynamics",
    "ImpactWarning": ".impact",
    "JointPath": ".kinematics",
    "Robot": ".model",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_SOURCES[name], __name__), name)
