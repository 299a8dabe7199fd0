"""toppra-contact: time-optimal contour following with contact forces on top of toppra.

The method is that of "Time-Optimal Control for a Robotic Contour Following
Problem": a three-segment path (free approach, contact along a curve on a
surface with a prescribed normal force, free retract), impact-free entry
(Theorem 3.1), and joint-torque limits turned into bounds on the path
acceleration, solved by TOPP-RA. Beyond the paper: force profiles, a contact
force chosen by the planner, Coulomb friction, several contacts in sequence.

The names below are imported on first use (PEP 562), so that
``import toppra_contact`` (and the command line's ``--help``) does not pay for
NumPy, toppra and Pinocchio; ``toppra_contact.X`` is the very object of its
submodule.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real imports, for type checkers and IDEs
    from .analysis.checks import check_plan
    from .analysis.command_check import TrajectoryCheck, check_trajectory
    from .analysis.controller import JointPD
    from .analysis.figures import plot_plan
    from .analysis.force_control import ForceControl
    from .analysis.force_sensor import ForceSensor
    from .analysis.impedance import CartesianImpedance
    from .analysis.perturbation import Perturbation
    from .analysis.simulate import Simulation, simulate_plan
    from .batch.runner import plan_many
    from .constraints.contact_torque import ContactTorqueConstraint
    from .constraints.forces import ContactLaw, ForceBand, ForceTable
    from .constraints.limits import JointAccelerationConstraint, JointLimits, joint_limits
    from .constraints.margin import Margin
    from .exceptions import (
        BatchError,
        DynamicsError,
        ExportError,
        GeometryError,
        KinematicsError,
        OutputError,
        RobotError,
        SolverError,
        TaskError,
        ToppraContactError,
        TrajectoryError,
    )
    from .geometry.implicit import ImplicitSurface
    from .geometry.mesh import MeshSurface
    from .geometry.orientation import OrientationPath, orientation_path
    from .geometry.path import ContactCurve, ContourPath, contour_path, multi_contour_path
    from .geometry.surfaces import Cylinder, Plane, Sphere, Surface
    from .planning.animation import animate_plan
    from .planning.planner import plan_contour, plan_path
    from .planning.trajectory import ContourPlan
    from .robot.dynamics import constant_force
    from .robot.impact import ImpactWarning
    from .robot.kinematics import JointPath
    from .robot.model import Robot
    from .task import ContactSegment, Task, load_task, parse_task

__all__ = [
    "BatchError",
    "CartesianImpedance",
    "ContactCurve",
    "ContactLaw",
    "ContactSegment",
    "ContactTorqueConstraint",
    "ContourPath",
    "ContourPlan",
    "Cylinder",
    "DynamicsError",
    "ExportError",
    "ForceBand",
    "ForceControl",
    "ForceSensor",
    "ForceTable",
    "GeometryError",
    "ImpactWarning",
    "ImplicitSurface",
    "JointAccelerationConstraint",
    "JointLimits",
    "JointPD",
    "JointPath",
    "KinematicsError",
    "Margin",
    "MeshSurface",
    "OrientationPath",
    "OutputError",
    "Perturbation",
    "Plane",
    "Robot",
    "RobotError",
    "Simulation",
    "SolverError",
    "Sphere",
    "Surface",
    "Task",
    "TaskError",
    "ToppraContactError",
    "TrajectoryCheck",
    "TrajectoryError",
    "animate_plan",
    "check_plan",
    "check_trajectory",
    "constant_force",
    "contour_path",
    "joint_limits",
    "load_task",
    "multi_contour_path",
    "orientation_path",
    "parse_task",
    "plan_contour",
    "plan_many",
    "plan_path",
    "plot_plan",
    "simulate_plan",
]

# Where each public name lives, as in the TYPE_CHECKING block above (tests check they agree).
_SOURCES: dict[str, str] = {
    "animate_plan": ".planning.animation",
    "check_plan": ".analysis.checks",
    "TrajectoryCheck": ".analysis.command_check",
    "check_trajectory": ".analysis.command_check",
    "JointPD": ".analysis.controller",
    "plot_plan": ".analysis.figures",
    "ForceControl": ".analysis.force_control",
    "ForceSensor": ".analysis.force_sensor",
    "CartesianImpedance": ".analysis.impedance",
    "Perturbation": ".analysis.perturbation",
    "Simulation": ".analysis.simulate",
    "simulate_plan": ".analysis.simulate",
    "plan_many": ".batch.runner",
    "ContactTorqueConstraint": ".constraints.contact_torque",
    "ContactLaw": ".constraints.forces",
    "ForceBand": ".constraints.forces",
    "ForceTable": ".constraints.forces",
    "JointAccelerationConstraint": ".constraints.limits",
    "JointLimits": ".constraints.limits",
    "joint_limits": ".constraints.limits",
    "Margin": ".constraints.margin",
    "BatchError": ".exceptions",
    "DynamicsError": ".exceptions",
    "ExportError": ".exceptions",
    "GeometryError": ".exceptions",
    "KinematicsError": ".exceptions",
    "OutputError": ".exceptions",
    "RobotError": ".exceptions",
    "SolverError": ".exceptions",
    "TaskError": ".exceptions",
    "ToppraContactError": ".exceptions",
    "TrajectoryError": ".exceptions",
    "ImplicitSurface": ".geometry.implicit",
    "MeshSurface": ".geometry.mesh",
    "OrientationPath": ".geometry.orientation",
    "orientation_path": ".geometry.orientation",
    "ContactCurve": ".geometry.path",
    "ContourPath": ".geometry.path",
    "contour_path": ".geometry.path",
    "multi_contour_path": ".geometry.path",
    "Cylinder": ".geometry.surfaces",
    "Plane": ".geometry.surfaces",
    "Sphere": ".geometry.surfaces",
    "Surface": ".geometry.surfaces",
    "plan_contour": ".planning.planner",
    "plan_path": ".planning.planner",
    "ContourPlan": ".planning.trajectory",
    "constant_force": ".robot.dynamics",
    "ImpactWarning": ".robot.impact",
    "JointPath": ".robot.kinematics",
    "Robot": ".robot.model",
    "ContactSegment": ".task",
    "Task": ".task",
    "load_task": ".task",
    "parse_task": ".task",
}


def __getattr__(name: str) -> Any:
    """Import a public name from its submodule on first use (PEP 562)."""
    try:
        source = _SOURCES[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(source, __name__), name)
    globals()[name] = value  # later look-ups find it here and do not come back
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
