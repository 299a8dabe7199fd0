"""The controllers verify runs a plan on (issue 23): closed forms of the force loop, the engines' agreement, the CLI.

SIGMA pressing 1 N on its circle (tests/data/sigma_press.toml, a carriage of 1 g so that MuJoCo
takes it) under the force loop with a force sensor biased by b: the loop holds the *measured* force,
so the measured error e_m = f_r - (f + b) must vanish and the true force settle b below the request.

- Rigid engine: a push along J^T n changes the constraint force by exactly the push and the motion
  not at all (frictionless; SIGMA's tangential impedance does not couple into the normal, M ~ I), so
  from the touch-down on (1 + kp) e + ki z = kp b exactly, and e_m = -b / (1 + kp) exp(-r t),
  r = ki / (1 + kp), up to RK4's error in exp(-r h). With a filter of lag T_f the measured error
  obeys T_f e_m'' + (1 + kp) e_m' + ki e_m = 0: its slow root.
- MuJoCo: the contact is a stiff spring k_c (measured here as force / penetration), the tool a mass
  m along n, the loop's own damping D_n along n: (m / k_c) e''' + (D_n / k_c) e'' + (1 + kp) e' + ki e = 0,
  whose slowest root is r raised by the compliance (0.2 % here: k_c ~ 2e6 N/m).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from toppra_contact import load_task, plan_contour, simulate_plan
from toppra_contact.analysis.controller import JointPD
from toppra_contact.analysis.force_control import ForceControl
from toppra_contact.analysis.force_sensor import ForceSensor
from toppra_contact.analysis.impedance import CartesianImpedance
from toppra_contact.cli import main

DATA = Path(__file__).parent / "data"
PRESS = DATA / "sigma_press.toml"
#: the sensor's bias (N) that gives the loop something to correct on a plan it otherwise follows exactly
BIAS = 0.1


@pytest.fixture(scope="module")
def press():
    task = load_task(PRESS)
    return task, plan_contour(task)


def _engaged(sim) -> float:
    return sim.report()["controller"]["events"][0]["engaged"]


def test_rigid_force_loop_error_decays_exactly_at_ki_over_1_plus_kp(press):
    task, plan = press
    kp, ki = 1.0, 400.0
    controller = ForceControl(kp=kp, ki=ki, sensor=ForceSensor(bias=BIAS))
    sim = simulate_plan(plan, 8, controller=controller, until=plan.t_entry + 0.05)
    t_e = _engaged(sim)
    assert plan.t_entry <= t_e < plan.t_entry + 0.005  # a step or two after the planned entry: the part is there
    r = ki / (1.0 + kp)
    after = (sim.t > t_e) & (sim.t < t_e + 5.0 / r)
    measured_error = sim.requested_force - (sim.normal_force + BIAS)
    closed_form = -BIAS / (1.0 + kp) * np.exp(-r * (sim.t - t_e))
    # RK4 steps of h = 1.25 ms: exp(-r h) to (r h)^5 / 120 = 8e-6 a step
    np.testing.assert_allclose(measured_error[after], closed_form[after], rtol=1e-3)
    # the true force settles b below the request: the bias is what the loop cannot see
    assert abs(sim.normal_force[-1] - (sim.requested_force[-1] - BIAS)) < 1e-4 * BIAS


def test_rigid_force_loop_with_a_filter_has_the_slow_root_of_its_second_order_law(press):
    task, plan = press
    kp, ki, lag = 1.0, 400.0, 1e-3
    controller = ForceControl(kp=kp, ki=ki, sensor=ForceSensor(lag=lag, bias=BIAS))
    sim = simulate_plan(plan, 16, controller=controller, until=plan.t_entry + 0.06)
    t_e = _engaged(sim)
    slow = ((1.0 + kp) - np.sqrt((1.0 + kp) ** 2 - 4.0 * lag * ki)) / (2.0 * lag)  # 225.4 1/s
    fast = ((1.0 + kp) + np.sqrt((1.0 + kp) ** 2 - 4.0 * lag * ki)) / (2.0 * lag)  # 1775 1/s, gone after 5 ms
    tail = (sim.t > t_e + 5.0 / fast + 0.004) & (sim.t < t_e + 6.0 / slow)
    error = sim.requested_force - (sim.normal_force + BIAS)  # the true error's transient is the measured one's
    rate = -np.polyfit(sim.t[tail], np.log(np.abs(error[tail])), 1)[0]
    assert rate == pytest.approx(slow, rel=5e-3)
    assert abs(rate - ki / (1.0 + kp)) > 0.1 * slow  # the lag matters: 225 against 200 1/s


def test_mujoco_force_loop_decays_at_the_rate_of_gains_and_contact_stiffness(press):
    pytest.importorskip("mujoco")
    from toppra_contact.analysis.mujoco_engine import simulate_mujoco

    task, plan = press
    kp, ki = 1.0, 400.0
    controller = ForceControl(kp=kp, ki=ki, sensor=ForceSensor(bias=BIAS))
    sim = simulate_mujoco(task, plan, controller=controller, until=plan.t_entry + 0.06)
    t_e = _engaged(sim)
    # the contact's stiffness, measured where the force has settled: force over penetration
    k_c = sim.force[-1] / -sim.distance[-1]
    robot = plan.joint_path.robot
    entry = plan.at(plan.t_entry)
    J = robot.frame_jacobian(entry["q"])
    import pinocchio as pin

    n = task.contacts[0].surface.normal(robot.frame_position(entry["q"]))
    m = 1.0 / float(n @ J @ np.linalg.solve(pin.crba(robot.model, robot.data, entry["q"]), J.T) @ n)
    roots = np.roots([m / k_c, controller.damping / k_c, 1.0 + kp, ki])
    slow = float(np.min(np.abs(roots[np.abs(roots.imag) < 1e-9].real)))
    assert 1e6 < k_c < 1e8 and slow == pytest.approx(ki / (1.0 + kp), rel=0.01)
    window = (sim.t > t_e + 0.01) & (sim.t < t_e + 0.035)  # after the contact's own transient (a few ms)
    error = sim.requested_force - (sim.force + BIAS)
    rate = -np.polyfit(sim.t[window], np.log(np.abs(error[window])), 1)[0]
    assert rate == pytest.approx(slow, rel=0.02)
    assert abs(sim.force[-1] - (sim.requested_force[-1] - BIAS)) < 0.01 * BIAS


@pytest.mark.parametrize("name", ["pd", "impedance", "force"])
def test_every_controller_through_the_command_line(capsys, name):
    argv = ["verify", str(PRESS), "--controller", name, "--json"]
    if name == "pd":
        argv += ["--kp", "20", "--kd", "2"]
    status = main(argv)
    report = json.loads(capsys.readouterr().out)
    assert status == 0, report["failed"]
    controller = report["controller"]
    assert controller["name"] == name
    for key in ("max_tangential_deviation", "process_force_error", "process_contact_lost", "max_torque_ratio"):
        assert key in report
    if name == "pd":
        assert (controller["kp"], controller["kd"]) == (20.0, 2.0)
    else:
        gains = controller["gains"]
        assert gains["translation"] > 0 and "source" in gains
    if name == "force":
        assert controller["ki"] / (1 + controller["kp"]) == controller["decay_rate"]
        (event,) = controller["events"]
        assert event["engaged"] is not None and event["released"] is not None
        assert report["process_force_error"] < 1e-6  # the plan as it is, an ideal sensor


def test_controller_options_belong_to_their_controller(capsys):
    for argv, fragment in (
        (["--controller", "impedance", "--kp", "10"], "--kp/--kd are the joint PD's gains"),
        (["--stiffness", "100"], "--stiffness/--damping are the impedance's"),
        (["--controller", "impedance", "--force-ki", "10"], "--force-ki set the force loop"),
        (["--jobs", "2"], "--jobs runs --robustness's grid"),
    ):
        try:
            status = main(["verify", str(PRESS), *argv])
        except SystemExit as exit_info:
            status = exit_info.code
        err = capsys.readouterr().err
        assert status == 2 and fragment in err and len(err.strip().splitlines()) == 1


def test_impedance_law_is_the_planned_torque_on_the_plan(press):
    """On the planned state the impedance and the force loop add nothing: T = T_plan (no correction to make)."""
    task, plan = press
    robot = plan.joint_path.robot
    from toppra_contact.analysis.reference import control_reference

    ref = control_reference(plan, np.array([10, 150, 200]), np.array([0.5, 0.0, 0.3]))
    for controller in (CartesianImpedance(), JointPD(100.0, 5.0)):
        law = controller.law(robot, ref)
        for k in range(3):
            command = law.command(ref, k, ref.q[k], ref.qd[k], law.initial())
            np.testing.assert_allclose(command.torque(0.0), ref.tau[k], atol=1e-9)


GUARDED = DATA / "ur5_wipe_guarded.toml"


@pytest.fixture(scope="module")
def guarded():
    task = load_task(GUARDED)
    return task, plan_contour(task)


def test_both_engines_agree_on_the_ur5_wipe_with_the_table_1_mm_out_of_place(guarded):
    """The rigid engine and MuJoCo, the same controller and the table 1 mm out of place.

    Under the impedance the table 1 mm nearer is met early at the plan's normal speed there, and then
    the impedance presses on it by K_t x 1 mm = 20 N beyond the plan: both engines give that force
    error and touch-down speed to 10 %. Under the force loop the table 1 mm further is met by the
    search, at its 5 mm/s, in both. (The force loop's own error on a table in place, 1e-7 rigid and
    ~1e-2 in MuJoCo at a ramp's start, is the soft contact's transient, not the perturbation's.)
    """
    pytest.importorskip("mujoco")
    from toppra_contact.analysis.mujoco_engine import simulate_mujoco
    from toppra_contact.analysis.perturbation import Perturbation

    task, plan = guarded
    until = plan.t_exit + 0.01  # the whole contact (the search meets the table 1 mm further 0.2 s after the entry)
    for controller, error, keys in (
        (CartesianImpedance(), 1e-3, ("process_force_error", "touchdown_speed")),
        (ForceControl(), -1e-3, ("touchdown_speed",)),
    ):
        moved = Perturbation(approach_error=error)
        rigid = simulate_plan(plan, 4, perturbation=moved, controller=controller, until=until).report()
        soft = simulate_mujoco(task, plan, moved, controller=controller, until=until).report()
        for key in keys:
            assert soft[key] == pytest.approx(rigid[key], rel=0.1), (controller.name, key)
    assert rigid["touchdown_speed"] == pytest.approx(ForceControl().search, rel=0.1)


@pytest.mark.parametrize(
    "case, controller, verdict",
    [
        ("payload 0.5 kg", "force", []),
        ("payload 0.5 kg", "pd", ["force error", "touch-down", "sideways"]),
        ("masses x 0.9", "force", []),
        ("surface +1 mm", "impedance", ["force error"]),
        ("surface -1 mm", "force", ["force error", "contact lost"]),
        ("tilted 1 deg", "force", []),
        ("friction 0.3", "force", []),
    ],
)
def test_robustness_verdicts_one_perturbation_per_kind(guarded, case, controller, verdict):
    """The rows of verify --robustness on the guarded wipe (rigid engine), one model error of each kind.

    Under the force loop everything is met but a table 1 mm further: at the search's 5 mm/s it is found
    1 mm / 5 mm/s = 0.2 s after the planned entry, long after the 50 ms from which the force must be held
    (and at under 1 cm/s it cannot be found within 0.1 s). A joint PD 100/5 leaves a 0.5 kg payload's
    weight on the table (force error) and meets it at the sag's speed; the impedance presses a table
    1 mm nearer by 20 N more.
    """
    from toppra_contact.analysis.robustness import ROBUSTNESS_CASES
    from toppra_contact.batch.robustness import RobustnessJob, _PLANS, run_robustness_job

    task, plan = guarded
    chosen = {"force": ForceControl(), "pd": JointPD(100.0, 5.0), "impedance": CartesianImpedance()}[controller]
    (kind,) = [c for c in ROBUSTNESS_CASES if c.label == case]
    job = RobustnessJob(str(GUARDED), {"engine": "rigid", "substeps": 4}, chosen, kind)
    _PLANS.setdefault(job.key, (task, plan))
    row = run_robustness_job(job)
    assert [phrase.split(" ")[0] for phrase in row["failed"]] == [v.split(" ")[0] for v in verdict], row["failed"]
    if case == "surface -1 mm":
        (event,) = row["controller_settings"]["events"]
        assert event["engaged"] - plan.t_entry == pytest.approx(1e-3 / chosen.search, rel=0.05)
        assert row["touchdown_speed"] < 0.01


def test_robustness_runs_on_worker_processes_as_in_this_one(capsys):
    """verify --robustness as a batch: the runs on two spawned workers (each plans the task itself) give the
    rows they give in this process, and the progress bar goes to stderr."""
    from toppra_contact.analysis.robustness import ROBUSTNESS_CASES
    from toppra_contact.batch.robustness import RobustnessJob, run_grid

    jobs = RobustnessJob.grid(str(PRESS), {"engine": "rigid", "substeps": 4}, [ForceControl()], {})
    jobs = [job for job in jobs if job.case in ROBUSTNESS_CASES[:2]]  # as planned, the payload
    here = run_grid(jobs, 1, progress=True)
    err = capsys.readouterr().err
    assert "robustness" in err and "2/2" in err
    pooled = run_grid(jobs, 2, progress=False)
    # the same figures; to rounding only, since the workers run one BLAS thread (batch.worker) and this
    # process perhaps more, which sums in another order
    assert [_numbers(row) for row in pooled] == [pytest.approx(_numbers(row), rel=1e-9, abs=1e-15) for row in here]
    assert [row["failed"] for row in pooled] == [row["failed"] for row in here]
    assert [row["case"] for row in here] == ["as planned", "payload 0.5 kg"] and here[0]["failed"] == []


def _numbers(row, prefix: str = "") -> dict:
    """A row's numbers by their dotted key (events and settings included)."""
    out = {}
    items = row.items() if isinstance(row, dict) else enumerate(row)
    for key, value in items:
        if isinstance(value, (dict, list)):
            out.update(_numbers(value, f"{prefix}{key}."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[f"{prefix}{key}"] = float(value)
    return out


def test_a_joint_pd_with_a_gain_per_joint(case2_plan):
    """JointPD with one gain per joint (an arm's joint impedance, as a preset gives it): T = T_plan +
    K_p (q_d - q) + K_d (qd_d - qd) with diagonal K_p, K_d, worked out by hand; the same gains on every
    joint give the scalar PD's command; a wrong count or a negative gain is refused, naming it."""
    from types import SimpleNamespace

    from toppra_contact.exceptions import SolverError

    robot = case2_plan.joint_path.robot
    ref = SimpleNamespace(q=np.array([[1.0, 2.0]]), qd=np.array([[0.1, 0.2]]), tau=np.array([[5.0, 6.0]]))
    q, v = np.array([0.5, 1.0]), np.zeros(2)
    law = JointPD((2.0, 3.0), (0.5, 0.25)).law(robot)
    assert law.command(ref, 0, q, v, np.zeros(0)).tau == pytest.approx([5.0 + 1.0 + 0.05, 6.0 + 3.0 + 0.05], abs=1e-15)
    stiffness, damping = law.joint_gains(q)
    assert np.array_equal(stiffness, np.diag([2.0, 3.0])) and np.array_equal(damping, np.diag([0.5, 0.25]))
    same = JointPD((4.0, 4.0), (2.0, 2.0)).law(robot).command(ref, 0, q, v, np.zeros(0)).tau
    assert np.array_equal(same, JointPD(4.0, 2.0).law(robot).command(ref, 0, q, v, np.zeros(0)).tau)
    assert JointPD([1, 2], [3, 4]).kp == (1.0, 2.0)  # a tuple of floats, whatever sequence is given
    assert JointPD((0.0, 0.0), (0.0, 0.0)).label() == "feed-forward"
    assert JointPD((600.0, 50.0), (50.0, 15.0)).label() == "PD 600,50/50,15"
    with pytest.raises(SolverError, match="kp has 3 gains for a robot of 2 joints"):
        JointPD((1.0, 2.0, 3.0), 0.0).law(robot)
    with pytest.raises(SolverError, match="kp has 2 gains and kd 3"):
        JointPD((1.0, 2.0), (1.0, 2.0, 3.0))
    with pytest.raises(SolverError, match="kd must be finite numbers >= 0"):
        JointPD((1.0, 2.0), (1.0, -2.0))
