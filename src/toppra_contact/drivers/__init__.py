"""Drivers: a plan run on a real arm (a Franka through franky, :mod:`.franka`), and franky-sim with a
task's table in its scene (:mod:`.franky_sim`), the stage on top of planning and analysis (docs/robot.md).

franky and franky-sim are optional extras (``pip install -e ".[franka]"``): nothing here imports them
until a run asks for them.
"""

from .franka import DEFAULT_GAINS, Gains, RunResult, run_on_franka
from .reference import Reference, reference_from_file, reference_from_plan

__all__ = ["DEFAULT_GAINS", "Gains", "Reference", "RunResult", "reference_from_file", "reference_from_plan", "run_on_franka"]
