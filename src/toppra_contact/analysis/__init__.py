"""Analysis stage: dense checks of a plan, simulation on the constrained robot and in MuJoCo under a controller, phase plane, figures.

Everything here reads a finished :class:`~toppra_contact.planning.trajectory.ContourPlan`;
nothing feeds back into planning.
"""

from .animation import animate_plan
from .checks import check_plan
from .controller import JointPD
from .figures import plot_plan
from .force_control import ForceControl
from .force_sensor import ForceSensor
from .impedance import CartesianImpedance
from .mujoco_engine import MujocoSimulation, simulate_mujoco
from .perturbation import Perturbation
from .simulate import Simulation, simulate_plan

__all__ = ["CartesianImpedance", "ForceControl", "ForceSensor", "JointPD", "MujocoSimulation", "Perturbation",
           "Simulation", "animate_plan", "check_plan", "plot_plan", "simulate_mujoco", "simulate_plan"]
