"""scripts/replay_mujoco.py: the UR5's --out rows replayed in MuJoCo with feed-forward torques only.

MuJoCo is an engine of its own (its own URDF parser, dynamics and soft contact): its inverse
dynamics reproduce the rows' torques, and the rows interpolated piecewise-linearly, applied
without feedback, follow the plan (issue 14's targets: the approach within 1e-4 m, touch-down
under 2 cm/s, the force within 1 N from 10 ms after touch-down).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import pytest

from toppra_contact import load_task, plan_contour

from toppra_contact.constraints.process import Touchdown

from .conftest import PANDA_TASK, UR5_TASK

pytest.importorskip("mujoco")
SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "replay_mujoco.py"


def _script():
    spec = importlib.util.spec_from_file_location("replay_mujoco", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ur5_rows_replayed_in_mujoco_follow_the_plan(shipped_plan):
    task = load_task(UR5_TASK)
    plan = shipped_plan("ur5/wipe_table.toml")  # the shipped grid: what a user replays
    report = _script().replay_plan(task, plan)
    assert report["inverse_dynamics"] <= 1e-12
    assert report["approach_deviation"] <= 1e-4  # m
    assert abs(report["t_touch"] - plan.t_entry) <= 2e-3  # s
    assert report["touchdown_speed"] < 0.02  # m/s
    assert report["force_error"] <= 1.0  # N
    assert report["planned_force"] == (20.0, 20.0)


def test_panda_guarded_touchdown_replayed_in_mujoco():
    """With ``touchdown = {speed = 0.005, distance = 0.002}`` (issue 14's judged case) the Panda's rows,
    replayed feed-forward, touch the ball at under 1 cm/s with the force within 0.5 N after 10 ms.
    This also holds the --out rows' density (OUT_INNER): from 3 points an interval the force was 43 N off."""
    task = dataclasses.replace(load_task(PANDA_TASK), touchdown=Touchdown(speed=0.005, distance=0.002))
    plan = plan_contour(task)
    report = _script().replay_plan(task, plan)
    assert report["approach_deviation"] <= 1e-4  # m
    assert report["touchdown_speed"] < 0.01  # m/s
    assert report["force_error"] <= 0.5  # N
