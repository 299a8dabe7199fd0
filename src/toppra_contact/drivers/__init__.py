"""Drivers: a plan run on a real arm (a Franka through franky, :mod:`.franka`), and franky-sim with a
task's table in its scene (:mod:`.franky_sim`), the stage on top of planning and analysis (docs/robot.md).

franky and franky-sim are optional extras (``pip install -e ".[franka]"``): nothing here imports them
until a run asks for them, and the names below are imported when first used, so that the command
line's ``--help`` (which registers ``run`` from :mod:`.command`) imports no NumPy.
"""

from __future__ import annotations

import importlib

_NAMES = {
    "DEFAULT_GAINS": "franka", "Gains": "franka", "RunResult": "franka", "run_on_franka": "franka",
    "Reference": "reference", "reference_from_file": "reference", "reference_from_plan": "reference",
    "Drive": "drive", "FrankySimDrive": "drive", "franky_sim_drive": "drive",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
