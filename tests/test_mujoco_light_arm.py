"""MuJoCo on a light arm: example-robot-data's xArm7, whose wrist is light enough that a joint PD of 100 / 5
has a mode of 3.6e4 1/s, and the command held over MuJoCo's 1e-4 s steps made the run diverge.

MuJoCo then resets the robot to its rest posture and goes on (printing "Nan, Inf or huge value in QACC"), and
verify reported the reset robot's numbers (joints 1.2e4 rad off, 3.3e7 N) as if the run were the plan's.
"""

from __future__ import annotations

import numpy as np
import pytest

from toppra_contact import load_task, plan_contour
from toppra_contact.analysis import mujoco_engine
from toppra_contact.analysis.mujoco_engine import simulate_mujoco
from toppra_contact.analysis.perturbation import Perturbation
from toppra_contact.exceptions import SolverError

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("example_robot_data")

PD = Perturbation(kp=100.0, kd=5.0)
XARM7_WIPE = """
[robot]
example_robot_data = "xarm7"
frame = "link_eef"
tool_offset = [0.0, 0.0, 0.05]
q0 = [-1.738, -1.518, 1.222, 0.851, 1.296, 1.795, -0.927]
[limits]
torque = "urdf"
velocity = "urdf"
[surface]
kind = "plane"
point = [0.0, 0.0, 0.1]
normal = [0.0, 0.0, 1.0]
[path]
start = [0.4, 0.0, 0.25]
entry = [0.45, 0.05, 0.10]
exit = [0.45, 0.30, 0.10]
approach = "quadratic"
orientation = "normal"
[contact]
normal_force = 10.0
"""


@pytest.fixture(scope="module")
def xarm7(tmp_path_factory):
    path = tmp_path_factory.mktemp("xarm7") / "wipe.toml"
    path.write_text(XARM7_WIPE)
    task = load_task(path)
    return task, plan_contour(task, gridpoints=200)


def test_a_stiff_joint_pd_takes_the_steps_its_mode_needs(xarm7):
    """The first 5 ms of the plan under PD 100 / 5: MuJoCo's steps shortened to |lambda| h <= 0.5, the rigid
    engine's rule, and the run follows the plan (it diverged within 1.3 ms at 1e-4 s steps)."""
    task, plan = xarm7
    run = simulate_mujoco(task, plan, PD, until=0.005)
    report = run.report()
    assert report["engine"]["step"] < 2e-5
    assert report["max_joint_deviation"] < 1e-6 and report["max_path_deviation"] < 1e-6


def test_a_diverged_mujoco_run_is_an_error_not_a_report(xarm7, monkeypatch):
    """With the steps the run used to take (no more than 1e-4 s asks), MuJoCo's reset is a SolverError naming
    when, the step and what to do, not a report of the reset robot."""
    task, plan = xarm7
    monkeypatch.setattr(mujoco_engine, "steps_per_interval", lambda *args: np.ones(plan.gridpoints.size - 1, int))
    with pytest.raises(SolverError, match=r"MuJoCo's simulation diverged in the step from t = .* s to .* s .* "
                                          r"with steps of [0-9.e-]+ s: .*take shorter ones .*smaller gains") as error:
        simulate_mujoco(task, plan, PD, until=0.005)
    # a run that failed, which verify's step check judges (verdict.diverging), not a setting refused up front
    from toppra_contact.exceptions import SimulationDiverged

    assert isinstance(error.value, SimulationDiverged) and 0.0 <= error.value.t < 0.005
    assert "NaN or huge" in error.value.where and error.value.settings["engine"]["name"] == "mujoco"


def test_a_pd_too_stiff_for_any_step_count_is_refused_as_by_the_rigid_engine(xarm7):
    """Gains whose mode would need more than 2000 steps in an interval: the rigid engine's refusal."""
    task, plan = xarm7
    with pytest.raises(SolverError, match=r"the joint PD \(kp = 10000, kd = 500\) is too stiff for this plan's "
                                          r"intervals: .*use smaller gains \(--kp, --kd\) or a finer grid"):
        simulate_mujoco(task, plan, Perturbation(kp=1e4, kd=500.0), until=0.005)


def test_a_diverged_mujoco_run_through_verify_is_a_failed_run_not_bad_input(xarm7, tmp_path, monkeypatch, capsys):
    """The same steps through ``verify --engine mujoco``: not bad input (before: the one-line error, status 2)
    but a run that failed, judged with more steps: diverged at t = 0.0038 s with refine 1, the path within
    1.65e-5 m at 2 and at 4: the integrator's, exit 0, the run at 4 chosen and named in the note."""
    import json

    from toppra_contact.cli import main

    path = tmp_path / "wipe.toml"
    path.write_text(XARM7_WIPE)
    monkeypatch.setattr(mujoco_engine, "steps_per_interval", lambda *args: np.ones(xarm7[1].gridpoints.size - 1, int))
    status = main(["verify", str(path), "--engine", "mujoco", "--kp", "100", "--kd", "5", "--gridpoints", "200",
                   "--json"])
    out = capsys.readouterr()
    report = json.loads(out.out)
    first, *more = report["step_check"]["runs"]
    assert first["diverged_at"] is not None and "NaN or huge" in first["failed"][0]
    assert all(run["diverged_at"] is None for run in more)
    assert status == 0 and report["step_check"]["verdict"] == "integration_error"
    assert report["step_check"]["chosen"] == {"refine": 4} and report["engine"]["refine"] == 4
    assert report["failed"] == [] and report["max_path_deviation"] < 1e-4 and "diverged" not in report
    assert "by the simulator's own integration error" in out.err and "do not run" not in out.err
    assert "diverged at t = 0.0038 s" in out.err and "give --refine 4" in out.err
