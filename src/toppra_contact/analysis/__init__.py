"""Analysis stage: dense checks of a plan, simulation on the constrained robot and in MuJoCo, phase plane, figures.

Everything here reads a finished :class:`~toppra_contact.planning.trajectory.ContourPlan`;
nothing feeds back into planning.
"""

from .animation import animate_plan
from .checks import check_plan
from .figures import plot_plan
from .mujoco_engine import MujocoSimulation, simulate_mujoco
from .simulate import Simulation, simulate_plan

__all__ = ["MujocoSimulation", "Simulation", "animate_plan", "check_plan", "plot_plan", "simulate_mujoco", "simulate_plan"]
