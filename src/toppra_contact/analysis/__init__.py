"""Analysis stage: dense checks of a plan, simulation on the constrained robot and in MuJoCo under a controller, phase plane, figures.

Everything here reads a finished :class:`~toppra_contact.planning.trajectory.ContourPlan`;
nothing feeds back into planning.

The names below are imported on first use (PEP 562): importing one module of the stage does not
import the others (a plan needs neither matplotlib nor meshcat nor MuJoCo).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from ..planning.animation import animate_plan  # the plan's own page, kept here by name too
    from .checks import check_plan
    from .controller import JointPD
    from .figures import plot_plan
    from .force_control import ForceControl
    from .force_sensor import ForceSensor
    from .impedance import CartesianImpedance
    from .mujoco_engine import MujocoSimulation, simulate_mujoco
    from .perturbation import Perturbation
    from .simulate import Simulation, simulate_plan

_SOURCES = {
    "animate_plan": "..planning.animation",
    "check_plan": ".checks",
    "JointPD": ".controller",
    "plot_plan": ".figures",
    "ForceControl": ".force_control",
    "ForceSensor": ".force_sensor",
    "CartesianImpedance": ".impedance",
    "MujocoSimulation": ".mujoco_engine",
    "simulate_mujoco": ".mujoco_engine",
    "Perturbation": ".perturbation",
    "Simulation": ".simulate",
    "simulate_plan": ".simulate",
}
__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(_SOURCES[name], __name__), name)
