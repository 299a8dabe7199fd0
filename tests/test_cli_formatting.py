"""The lines the CLI prints: ``format_summary``, ``format_binding``, ``format_checks``, ``format_simulation``,
``format_robustness``, ``format_check``, the controller in words and the times.

Written for the mutants of those functions (docs/development.md, "Score"). Each is given a plan, a report or a
check written here by hand (plain objects with the fields the printer reads), so the expected lines follow
from those numbers and the layouts docs/usage.md, docs/verification.md and docs/limits.md show; no plan is made.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact import cli
from toppra_contact.analysis.command_check import LimitSample, TrajectoryCheck


@pytest.mark.parametrize("t, text", [
    (0.0, "0.0000"), (4.5, "4.5000"), (0.0125, "0.0125"), (99999.5, "99999.5000"), (-0.5, "-0.5000"),
    (0.00125, "0.00125"), (-0.00125, "-0.00125"), (123456.0, "1.235e+05"), (-123456.0, "-1.235e+05"),
    (1e-7, "1e-07"), (100000.5, "1e+05"),
])
def test_times_are_to_a_tenth_of_a_millisecond_or_four_significant_digits(t: float, text: str) -> None:
    """``_seconds``: 4 decimals from 0.01 s up to 1e5 s (and 0 itself), 4 significant digits outside, either sign."""
    assert cli._seconds(t) == text


def _transition(s: float, tangent: bool, rest: bool, impulse: float = 0.0) -> SimpleNamespace:
    return SimpleNamespace(s=s, tangent=tangent, rest=rest, impulse=impulse)


def _plan(**changes) -> SimpleNamespace:
    """A plan as format_summary reads it: a 50-gridpoint TOPP-RA plan of one contact, numbers chosen by hand."""
    contacts = [{"t_entry": 1.25, "t_exit": 3.75, "normal_force": {"min": 2.5, "max": 10.0}, "force_chosen": False,
                 "friction": 0.0}]
    fields = dict(
        durations={"approach": 1.25, "contact": 2.5, "retract": 0.75}, tf=4.5, t_entry=1.25, t_exit=3.75,
        transitions=[_transition(1.0, True, False, 0.125), _transition(2.0, False, False, 7.0),
                     _transition(3.0, False, True, 9.0)],
        laws=[SimpleNamespace(chosen=False, friction=0.0)], gravity_compensated=False, margin=None,
        joint_path=SimpleNamespace(cartesian=SimpleNamespace(segments=[SimpleNamespace(resampling=None)])),
        gridpoints=np.linspace(0.0, 4.0, 50), solve_seconds=0.0125, contacts=contacts,
    )
    fields.update(changes)
    plan = SimpleNamespace(**fields)
    plan.summary = lambda: {"contacts": plan.contacts}
    return plan


@pytest.fixture
def bindings(monkeypatch) -> list:
    """planning.summary.binding stubbed: nothing binds; records the plans it is asked about."""
    from toppra_contact.planning import summary

    asked = []
    monkeypatch.setattr(summary, "binding", lambda plan: asked.append(plan) or {"approach": [], "contact": [],
                                                                              "retract": []})
    return asked


HEAD = [
    "case: tf = 4.5000 s",
    "  approach 1.2500 s | contact 2.5000 s | retract 0.7500 s",
    "  entry  s = 1.0000, t = 1.2500 s: tangent, moving, impulse 0.125",
    "  exit   s = 3.0000, t = 3.7500 s: not tangent, at rest",
]
NOTHING_BINDS = ["  binds in approach nothing", "  binds in contact  nothing", "  binds in retract  nothing"]


def test_a_summary_names_the_times_the_entry_and_exit_the_bindings_and_the_solver(bindings) -> None:
    """The first and last transitions (not the middle one), each described; one constant law without friction
    prints no contact line; TOPP-RA's grid size and time."""
    plan = _plan()
    assert cli.format_summary(plan, "case").splitlines() == [
        *HEAD, *NOTHING_BINDS, "  50 gridpoints, TOPP-RA in 0.013 s"]
    assert bindings == [plan]


def test_a_summary_describes_a_transition_tangent_at_rest_and_one_neither(bindings) -> None:
    plan = _plan(transitions=[_transition(0.5, True, True, 0.0), _transition(0.75, False, False, 0.0)])
    lines = cli.format_summary(plan, "case").splitlines()
    assert lines[2:4] == ["  entry  s = 0.5000, t = 1.2500 s: tangent, at rest, impulse 0",
                          "  exit   s = 0.7500, t = 3.7500 s: not tangent, moving"]


@pytest.mark.parametrize("laws, chosen, friction, tail", [
    ([SimpleNamespace(chosen=True, friction=0.0)], True, 0.0, " (chosen), friction 0"),
    ([SimpleNamespace(chosen=False, friction=0.3)], False, 0.3, ", friction 0.3"),
    ([SimpleNamespace(chosen=False, friction=0.0)] * 2, False, 0.0, ", friction 0"),
])
def test_a_chosen_force_friction_or_a_second_contact_prints_each_contacts_line(bindings, laws, chosen, friction,
                                                                               tail) -> None:
    """docs/usage.md: a contact line per contact when a force is chosen, there is friction, or there are two."""
    contacts = [{"t_entry": 1.25, "t_exit": 3.75, "normal_force": {"min": 2.5, "max": 10.0},
                 "force_chosen": chosen, "friction": friction},
                {"t_entry": 4.0, "t_exit": 4.25, "normal_force": {"min": 12.34567, "max": 12.34567},
                 "force_chosen": False, "friction": 0.0}]
    lines = cli.format_summary(_plan(laws=laws, contacts=contacts), "case").splitlines()
    assert lines[4:6] == [f"  contact 1: t = 1.2500 to 3.7500 s, normal force 2.5 to 10 N{tail}",
                          "  contact 2: t = 4.0000 to 4.2500 s, normal force 12.35 to 12.35 N, friction 0"]
    assert lines[6:9] == NOTHING_BINDS


def test_a_summary_says_gravity_compensation_and_the_margin(bindings) -> None:
    margin = SimpleNamespace(describe=lambda: "torque 0.8, acceleration 0.9, jerk 1, torque rate 1")
    lines = cli.format_summary(_plan(gravity_compensated=True, margin=margin), "case").splitlines()
    assert lines[4:6] == [
        "  torque limits on the command T - g(q): the robot adds gravity itself",
        "  planned with margin torque 0.8, acceleration 0.9, jerk 1, torque rate 1: torque, acceleration, jerk and "
        "torque rate within that fraction of their limits (the ratios below are of the margined limits)",
    ]


def test_a_dense_cam_curve_says_how_far_its_fit_strays(bindings) -> None:
    """A segment resampled from CAM points: a line per contact that has a curve, numbered among all contacts."""
    curve = {"points": 40, "intervals": 12, "max_deviation": 1.234e-5, "tolerance": 1e-4}
    contacts = [{"t_entry": 1.0, "t_exit": 2.0}, {"t_entry": 2.5, "t_exit": 3.0, "curve": curve}]
    segments = [SimpleNamespace(resampling=None), SimpleNamespace(resampling={"points": 40})]
    plan = _plan(contacts=contacts, joint_path=SimpleNamespace(cartesian=SimpleNamespace(segments=segments)))
    lines = cli.format_summary(plan, "case").splitlines()
    assert lines[4:5] == ["  contact 2 curve: 40 points fitted by least squares on 12 knot intervals, each point "
                          "within 1.2e-05 m (tolerance 0.0001 m)"]
    assert lines[5:8] == NOTHING_BINDS
    segments[1].resampling = None  # not resampled: no curve line even where a contact has one
    assert cli.format_summary(plan, "case").splitlines()[4:7] == NOTHING_BINDS


@pytest.mark.parametrize("iterations, pieces", [((3, 4), "7 iterations, 2 pieces"), ((5,), "5 iterations, 1 piece")])
def test_a_third_order_plan_names_its_programs_work(bindings, iterations, pieces) -> None:
    """docs/limits.md: ``third-order program in X s (N iterations, pieces; TOPP-RA's plan first: tf = ...)``."""
    plan = _plan(solver=[SimpleNamespace(iterations=i) for i in iterations], solve_seconds=1.5,
                 second_order=SimpleNamespace(tf=5.0))
    assert cli.format_summary(plan, "case").splitlines()[-1] == (
        f"  50 gridpoints, third-order program in 1.500 s ({pieces}; TOPP-RA's plan first: tf = 5.0000 s)")


def test_binding_lines_name_each_limit_its_joint_and_peak(monkeypatch) -> None:
    """One line per segment, the segment's name padded to 8, ``kind joint ratio`` (or the kind alone for a limit
    of no joint) to 4 decimals, in the order given; ``nothing`` where none binds."""
    from toppra_contact.planning import summary

    found = {
        "approach": [{"limit": "joint_speed", "joint": "j1", "ratio": 1.0},
                     {"limit": "tool_speed", "joint": None, "ratio": 0.99995}],
        "contact": [],
        "retract": [{"limit": "torque", "joint": "j2", "ratio": 0.99991}],
    }
    plan = object()
    monkeypatch.setattr(summary, "binding", lambda p: found if p is plan else None)
    assert cli.format_binding(plan) == [
        "  binds in approach joint speed j1 1.0000, tool speed 1.0000",
        "  binds in contact  nothing",
        "  binds in retract  torque j2 0.9999",
    ]


CHECKS = {"dense_samples": 397, "max_torque_ratio": 0.5, "max_contact_error": 1.234e-13,
          "contact_force_error": 2.5e-12, "contact_force_error_measure": "relative"}


def test_the_dense_checks_line() -> None:
    """docs/limits.md's line: samples, |T|/limit to 6 decimals, |phi| and the force error to 2 digits."""
    assert cli.format_checks(CHECKS) == ("  dense checks on 397 samples: max |T|/limit 0.500000, max |phi| in contact "
                                         "1.2e-13, normal force error 2.5e-12 (relative)")


def test_the_dense_checks_line_of_an_absolute_error_gravity_compensation_jerk_and_torque_rate() -> None:
    checks = {**CHECKS, "contact_force_error_measure": "absolute", "max_jerk_ratio": 0.25,
              "max_torque_rate_ratio": 0.75}
    assert cli.format_checks(checks, True) == (
        "  dense checks on 397 samples: max |T - g(q)|/limit 0.500000, max |phi| in contact 1.2e-13, normal force "
        "error 2.5e-12 N, max |jerk|/limit 0.250000, max |torque rate|/limit 0.750000")
    del checks["max_jerk_ratio"]
    assert cli.format_checks(checks).endswith("error 2.5e-12 N, max |torque rate|/limit 0.750000")


def _report(**changes) -> dict:
    """A rigid run's report as Simulation.report writes it, numbers chosen by hand."""
    report = {
        "perturbation": {"payload": 0.5, "mass_scale": 1.1, "approach_error": 0.001, "tilt": 0.0, "friction": None},
        "controller": {"name": "pd", "kp": 100.0, "kd": 5.0},
        "integrator": {"steps_per_interval": 4, "max_step": 0.00125, "baumgarte_omega": 5.0},
        "engine": {"name": "rigid", "description": "the rigid constrained model (2.1)-(2.7)"},
        "contact_lost": False, "contact_lost_at": None, "contact_missed_at": None,
        "max_path_deviation": 0.000125, "max_joint_deviation": 0.0025, "max_contact_error": 3.25e-9,
        "min_normal_force": 9.5, "max_normal_force": 10.25, "contact_force_error": 0.025, "touchdown_speed": 0.0012,
        "max_penetration": 4e-6, "max_tangential_deviation": 5e-5, "process_force_error": 0.0125,
        "max_torque_ratio": 0.98766, "margin": None,
    }
    report.update(changes)
    return report


RESULTS = [
    "  max deviation from the planned path  0.000125 m (joints 0.0025)",
    "  max |phi| in contact                 3.25e-09",
    "  normal force in contact              9.500000 .. 10.250000 N, largest relative error 0.025",
    "  contact lost (lambda < 0)            no",
    "  touch-down speed (normal)            0.0012 m/s",
    "  deepest penetration                  4e-06 m",
    "  sideways from the path in contact    5e-05 m",
    "  force error from 50 ms after entry   0.0125",
    "  largest |T|/limit applied            0.9877",
]


def test_a_rigid_runs_account(monkeypatch) -> None:
    """The integrator, the controller, the model errors given (in the order of verify's options; a zero tilt and no
    friction left out), the drift's stabilisation, then each result with its unit (docs/verification.md)."""
    assert cli.format_simulation(_report(), "case").splitlines() == [
        "case: simulated with RK4, 4 steps per plan interval (largest step 0.00125 s), feed-forward torques and a "
        "joint PD (100 / 5)",
        "  model error: payload 0.5 kg, surface moved 0.001 m along its normal, masses x 1.1",
        "  constraint drift: Baumgarte, omega = 5 1/s (the force below is the exact multiplier, without that term)",
        *RESULTS,
    ]


def test_a_mujoco_run_with_no_model_error_a_lost_contact_and_a_margin() -> None:
    """No integrator: the engine's description (MuJoCo without one), no drift line; no model error line; the contact
    lost and missed with their times; |phi| only where reported; the torque of the real limits under a margin."""
    perturbation = {"payload": 0.0, "mass_scale": 1.0, "approach_error": 0.0, "tilt": 0.0, "friction": None}
    report = _report(perturbation=perturbation, integrator=None, engine={"description": "MuJoCo 3, 1 ms steps"},
                     contact_lost=True, contact_lost_at=2.5, contact_missed_at=3.0,
                     margin={"torque": 0.8, "acceleration": 0.8, "jerk": 0.8, "torque_rate": 0.8})
    del report["max_contact_error"]
    lines = cli.format_simulation(report, "case").splitlines()
    assert lines == [
        "case: simulated with MuJoCo 3, 1 ms steps, feed-forward torques and a joint PD (100 / 5)",
        RESULTS[0], *RESULTS[2:3],
        "  contact lost (lambda < 0)            yes, from t = 2.5000 s; no touch-down on the contact planned from "
        "t = 3.0000 s",
        *RESULTS[4:8], RESULTS[8] + " (of the real limits; planned within margin 0.8)",
    ]
    del report["engine"]
    assert lines[0].replace("MuJoCo 3, 1 ms steps", "MuJoCo") == cli.format_simulation(report, "case").splitlines()[0]


def test_a_runs_account_of_the_other_model_errors_no_drift_term_events_and_impacts() -> None:
    """A tilt and friction; omega 0 is "not stabilised"; the force loop's events (its window numbered from 1, never
    engaged, released); each entry's impulse against (3.2)'s, or "none"."""
    events = [{"window": 0, "engaged": 1.25, "t_entry": 1.2, "released": 3.5},
              {"window": 1, "engaged": None, "t_entry": 4.0}]
    report = _report(perturbation={"tilt": 0.02, "friction": 0.4},
                     controller={"name": "pd", "kp": 0.0, "kd": 0.0, "events": events},
                     integrator={"steps_per_interval": 8, "max_step": 0.5, "baumgarte_omega": 0.0},
                     entries=[{"t": 1.25, "impulse": 0.5, "impulse_formula": 0.25},
                              {"t": 3.0, "impulse": 1e-5, "impulse_formula": 0.0}])
    lines = cli.format_simulation(report, "case").splitlines()
    assert lines[:3] == [
        "case: simulated with RK4, 8 steps per plan interval (largest step 0.5 s), feed-forward torques only",
        "  model error: surface tilted 0.02 rad, friction 0.4",
        "  constraint drift: not stabilised (the force below is the exact multiplier, without that term)",
    ]
    assert lines[3:12] == RESULTS
    assert lines[12:] == [
        "  force loop on contact 1    engaged t = 1.2500 s (planned entry 1.2000 s), released at t = 3.5000 s",
        "  force loop on contact 2    engaged never (planned entry 4.0000 s)",
        "  impacts at entry                     t = 1.2500 s: xi = 0.5 ((3.2) gives 0.25); t = 3.0000 s: xi = 1e-05 "
        "((3.2) gives 0)",
    ]
    assert cli.format_simulation(_report(entries=[]), "case").splitlines()[-1] == (
        "  impacts at entry                     none")
    no_perturbation = _report()
    del no_perturbation["perturbation"]
    assert cli.format_simulation(no_perturbation, "case").splitlines()[1].startswith("  constraint drift")
    no_controller = _report()
    del no_controller["controller"]  # a report of no controller: the plan's torques alone
    assert cli.format_simulation(no_controller, "case").splitlines()[0].endswith(", feed-forward torques only")
    slow = _report(integrator={"steps_per_interval": 4, "max_step": 0.00125, "baumgarte_omega": 0.5})
    drift = cli.format_simulation(slow, "case").splitlines()[2]
    assert drift.startswith("  constraint drift: Baumgarte, omega = 0.5 1/s")


GAINS = {"translation": 1000.0, "rotation": 50.0, "translation_damping": 60.0, "rotation_damping": 2.5}
IMPEDANCE = "a Cartesian impedance (1000 N/m, 50 N m/rad; 60 N s/m, 2.5 N m s/rad)"


@pytest.mark.parametrize("controller, text", [
    ({}, "feed-forward torques only"),
    ({"name": "pd", "kp": [0.0, 0.0], "kd": [0.0, 0.0]}, "feed-forward torques only"),
    ({"name": "pd", "kp": [0.0, 0.0], "kd": [0.0, 1.0]}, "feed-forward torques and a joint PD (0,0 / 0,1)"),
    ({"name": "pd", "kp": [2.0, 0.0], "kd": [0.0, 0.0]}, "feed-forward torques and a joint PD (2,0 / 0,0)"),
    ({"name": "pd", "kp": 100.0}, "feed-forward torques and a joint PD (100 / 0)"),
    ({"name": "pd", "kd": 5.0}, "feed-forward torques and a joint PD (0 / 5)"),
    ({"name": "impedance", "gains": GAINS}, f"feed-forward torques and {IMPEDANCE}"),
    ({"name": "impedance", "gains": None},
     "feed-forward torques and a Cartesian impedance (0 N/m, 0 N m/rad; 0 N s/m, 0 N m s/rad)"),
    ({"name": "force", "gains": GAINS, "kp": 1.0, "ki": 400.0, "sensor": {"noise": 0.1, "lag": 0.002}},
     f"feed-forward torques, {IMPEDANCE} in the tangent plane and a force loop along the normal (PI 1 / 400 1/s; "
     "sensor noise 0.1 N, lag 0.002 s)"),
    ({"name": "force", "gains": GAINS, "kp": 2.0, "ki": 0.5},
     f"feed-forward torques, {IMPEDANCE} in the tangent plane and a force loop along the normal (PI 2 / 0.5 1/s; "
     "sensor noise 0 N, lag 0 s)"),
])
def test_the_controller_in_words(controller: dict, text: str) -> None:
    """A report's ``controller`` (as the controllers' describe() writes it) in words; a PD with every gain 0 is the
    plan's torques alone."""
    assert cli._describe_controller(controller) == text


def _run(case: str, **changes) -> dict:
    run = {"case": case, "controller": "pd 100/5", "max_path_deviation": 0.00125, "max_tangential_deviation": 2.5e-4,
           "process_force_error": 0.0125, "touchdown_speed": 0.002, "max_torque_ratio": 0.875,
           "process_contact_lost": False, "contact_missed_at": None, "failed": []}
    run.update(changes)
    return run


CRITERIA = {"force_error": 0.05, "touchdown_speed": 0.01, "tangential_deviation": 0.001}


def test_the_robustness_table() -> None:
    """docs/verification.md's table: the criteria, a header, one row per run with its contact (held, lost, missed)
    and verdict, each column at its width."""
    runs = [_run("nominal"), _run("payload +0.5 kg", controller="plan only", process_contact_lost=True,
                                  contact_missed_at=2.0, failed=["contact lost"]),
            _run("tilt 0.01 rad", contact_missed_at=2.0, max_path_deviation=12.5)]
    assert cli.format_robustness(runs, "case", "rigid", CRITERIA).splitlines() == [
        "case: robustness (rigid engine); criteria: force within 0.05 from 50 ms after entry, contact held, "
        "touch-down <= 0.01 m/s, sideways <= 0.001 m, torques within the limits",
        "  model            controller         deviation m sideways m  force err touch-down  torque contact  verdict",
        "  nominal          pd 100/5               0.00125    0.00025     0.0125      0.002   0.875 held     ok",
        "  payload +0.5 kg  plan only              0.00125    0.00025     0.0125      0.002   0.875 lost     fails",
        "  tilt 0.01 rad    pd 100/5                  12.5    0.00025     0.0125      0.002   0.875 missed   ok",
    ]
    head = cli.format_robustness([], "case", "mujoco", CRITERIA, {"torque": 0.8, "acceleration": 0.9, "jerk": 1.0,
                                                                  "torque_rate": 1.0}).splitlines()[0]
    assert head.endswith("(mujoco engine); criteria: force within 0.05 from 50 ms after entry, contact held, "
                         "touch-down <= 0.01 m/s, sideways <= 0.001 m, torques within the real limits (planned within "
                         "margin torque 0.8, acceleration 0.9, jerk 1, torque rate 1)")


def test_the_robustness_table_names_the_steps_a_run_passed_with() -> None:
    """A row decided the integrator's is of the run that passes, and its verdict names the steps: ``--substeps``
    where they set every interval's count, else ``--refine`` (a stiff controller's intervals took more); a row
    still changing with the steps is ``not converged``, not ``fails``."""
    integrator = {"steps_per_interval": 4, "most_steps_per_interval": 16, "refine": 4}
    fed = _run("nominal", integrator=integrator, step_check={"verdict": "integration_error", "chosen": {"refine": 4}})
    stiff = _run("nominal", integrator={**integrator, "most_steps_per_interval": 3560},
                 step_check={"verdict": "integration_error", "chosen": {"refine": 4}})
    unsettled = _run("tilted", failed=["sideways 0.002 m > 0.001 m"],
                     step_check={"verdict": "not_converged", "chosen": {"refine": 1}})
    plans = _run("payload", failed=["force error 4.89 > 0.05"], step_check={"verdict": "plan_fails",
                                                                            "chosen": {"refine": 1}})
    rows = cli.format_robustness([fed, stiff, unsettled, plans], "case", "rigid", CRITERIA).splitlines()[2:]
    assert [row[row.index("held") + 9:] for row in rows] == ["ok at --substeps 16", "ok at --refine 4",
                                                            "not converged", "fails"]


def _sample(quantity: str, ratio: float, t: float = 0.25) -> LimitSample:
    return LimitSample(t=t, joint="panda_joint2", quantity=quantity, value=2.0 * ratio, limit=2.0, ratio=ratio,
                       unit="rad/s")


def test_the_check_summary() -> None:
    """docs/limits.md's check output: rows and rate, the verdict against the limits named, a line per quantity
    checked (its peak, joint, time, value and limit) and per quantity not checked (why)."""
    result = TrajectoryCheck(source="polish.csv", rate=1000.0, rows=1506, joints=("panda_joint2",),
                             gravity_compensated=False,
                             peaks={"velocity": _sample("velocity", 0.5), "torque_rate": _sample("torque_rate", 0.25)},
                             unchecked={"jerk": "no limit for it"})
    assert cli.format_check(result, "franka_panda").splitlines() == [
        "polish.csv: 1506 rows at 1000 Hz, within the limits of franka_panda",
        "  velocity      peak 0.5000 of the limit (panda_joint2 at t = 0.25 s: 1 rad/s, limit 2 rad/s)",
        "  torque rate   peak 0.2500 of the limit (panda_joint2 at t = 0.25 s: 0.5 rad/s, limit 2 rad/s)",
        "  jerk          not checked: no limit for it",
    ]
    failing = TrajectoryCheck(source="polish.csv", rate=1000.0, rows=1506, joints=("panda_joint2",),
                              gravity_compensated=True, first_violation=_sample("velocity", 1.5))
    assert cli.format_check(failing, "franka_panda").splitlines() == [
        "polish.csv: 1506 rows at 1000 Hz, NOT within the limits of franka_panda (torque: the command tau - g(q), "
        "the robot adds gravity)"]
