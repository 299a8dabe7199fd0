"""Constraints stage: the joint-torque constraint with the contact term, as toppra constraints.

Paper eqs. (4.10)-(4.14): the torques along the path are linear in
(s'', s'^2), so the box (4.12) becomes bounds on s'' given (s, s'). Also the
contact laws (force tables, bands, ramps, friction), velocity and acceleration limits,
process limits on the contact point's speed (tool speed, touch-down),
and the time scaling that keeps toppra's tolerances meaningful.

The names below are imported on first use (PEP 562): importing one module of the stage does not
import the others (a plan needs neither matplotlib nor meshcat nor MuJoCo).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from .contact_torque import ContactTorqueConstraint
    from .forces import ContactLaw, ForceBand, ForceTable
    from .limits import JointAccelerationConstraint, JointLimits, joint_limits
    from .process import ToolSpeed, ToolSpeedConstraint, Touchdown, TouchdownConstraint

_SOURCES = {
    "ContactTorqueConstraint": ".contact_torque",
    "ContactLaw": ".forces",
    "ForceBand": ".forces",
    "ForceTable": ".forces",
    "JointAccelerationConstraint": ".limits",
    "JointLimits": ".limits",
    "joint_limits": ".limits",
    "ToolSpeed": ".process",
    "ToolSpeedConstraint": ".process",
    "Touchdown": ".process",
    "TouchdownConstraint": ".process",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_SOURCES[name], __name__), name)
