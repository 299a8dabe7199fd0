"""verify with feedback and model error (issue 18): the perturbations against closed forms, and a run that fails.

The rigid engine (:mod:`toppra_contact.analysis.simulate`) with a :class:`Perturbation`:
the payload and the mass scale against what a point mass and a scaled model do to
Pinocchio's M(q) and gravity; a surface moved away against the free flight it leaves,
:math:`v = \\sqrt{2 a d}` with a the tool's normal acceleration without the contact force;
and ``verify``'s exit status and tolerances through the command line.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

from toppra_contact import SolverError, load_task, plan_contour, simulate_plan
from toppra_contact.analysis.perturbation import Perturbation
from toppra_contact.analysis.verdict import VERIFY_TOLERANCES, failed_verification
from toppra_contact.cli import main

from .conftest import SIGMA, UR5_TASK

#: SIGMA plans here: coarse, the figures compared are the simulation's, not the plan's resolution.
GRID = 300


@pytest.fixture(scope="module")
def case2_coarse():
    return plan_contour(dataclasses.replace(load_task(SIGMA / "case2.toml"), gridpoints=GRID))


def _json(capsys, *argv) -> tuple[int, dict, str]:
    status = main([*argv, "--json"])
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def test_payload_is_a_point_mass_and_mass_scale_scales_the_dynamics(ur5_plan):
    """M' - M = m J^T J and g' - g = m J^T (0, 0, 9.81) for a point mass m at the tool point; x K: K M, K g."""
    robot = ur5_plan.joint_path.robot
    rng = np.random.default_rng(3)
    heavy = Perturbation(payload=0.5).robot(robot)
    scaled = Perturbation(mass_scale=1.3).robot(robot)
    for _ in range(5):
        q = robot.q_reference + rng.uniform(-1.0, 1.0, robot.nq)
        J = robot.frame_jacobian(q)
        M = pin.crba(robot.model, robot.data, q)
        g = pin.computeGeneralizedGravity(robot.model, robot.data, q).copy()
        np.testing.assert_allclose(pin.crba(heavy.model, heavy.data, q), M + 0.5 * J.T @ J, atol=1e-12)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(heavy.model, heavy.data, q),
                                   g + 0.5 * J.T @ np.array([0.0, 0.0, 9.81]), atol=1e-11)
        np.testing.assert_allclose(pin.crba(scaled.model, scaled.data, q), 1.3 * M, atol=1e-12)
        v = rng.normal(size=robot.nq)
        np.testing.assert_allclose(pin.rnea(scaled.model, scaled.data, q, v, v),
                                   1.3 * pin.rnea(robot.model, robot.data, q, v, v), atol=1e-10)
        np.testing.assert_allclose(heavy.frame_position(q), robot.frame_position(q), atol=0)  # kinematics kept
    assert Perturbation().robot(robot) is robot


def test_pd_law_and_bad_values():
    pd = Perturbation(kp=100.0, kd=5.0)
    tau = pd.torque(np.array([1.0, 2.0]), np.array([0.1, 0.2]), np.array([1.0, 0.0]), np.array([0.2, 0.2]), np.zeros(2))
    np.testing.assert_allclose(tau, [1.0 + 10.0 - 5.0, 2.0])
    for bad in ({"kp": -1.0}, {"payload": np.nan}, {"mass_scale": 0.0}, {"approach_error": np.inf}):
        with pytest.raises(SolverError, match=next(iter(bad))):
            Perturbation(**bad)


def test_late_touchdown_speed_is_sqrt_2ad(case2_coarse):
    """Case 2's circle moved d away along its normal at the tangent entry: the tool flies on with the
    contact torques, accelerating towards it by a = n J M^-1 J^T n f (f the planned force), and meets it
    after sqrt(2 d / a) at sqrt(2 a d) (first order in d; 2 % for d = 1e-4 m on r = 0.5 m)."""
    plan = case2_coarse
    robot = plan.joint_path.robot
    entry = plan.at(plan.t_entry)
    q = entry["q"]
    J = robot.frame_jacobian(q)
    n = plan.joint_path.cartesian.surfaces[1].normal(robot.frame_position(q))
    a = float(n @ J @ np.linalg.solve(pin.crba(robot.model, robot.data, q), J.T @ n)) * float(entry["normal_force"])
    for d in (1e-4, 4e-4):
        report = simulate_plan(plan, perturbation=Perturbation(approach_error=-d)).report()
        (touch,) = report["entries"]
        assert touch["normal_speed"] == pytest.approx(np.sqrt(2.0 * a * d), rel=0.02)
        assert touch["delay"] == pytest.approx(np.sqrt(2.0 * d / a), rel=0.02)
        assert report["touchdown_speed"] == touch["normal_speed"]
        assert report["max_path_deviation"] >= d * 0.99  # it flew d away from the planned path before touching
    nominal = simulate_plan(plan).report()
    assert nominal["touchdown_speed"] < 1e-6 and nominal["entries"][0]["delay"] == 0.0


def test_surface_out_of_reach_is_never_touched(case2_coarse):
    report = simulate_plan(case2_coarse, perturbation=Perturbation(approach_error=-5.0)).report()
    assert report["contact_missed_at"] == pytest.approx(case2_coarse.t_entry)
    assert report["entries"] == []
    assert any("no touch-down" in f for f in failed_verification(report))


def test_a_surface_moved_towards_the_tool_is_met_before_the_entry(case2_coarse):
    """The tool meets a surface moved d towards it before the planned entry, and faster for larger d."""
    speeds = []
    for d in (1e-4, 1e-3):
        report = simulate_plan(case2_coarse, perturbation=Perturbation(approach_error=d)).report()
        first = report["entries"][0]
        assert first["delay"] < 0.0 and first["t"] < case2_coarse.t_entry
        speeds.append(first["normal_speed"])
    assert 0.0 < speeds[0] < speeds[1]


def test_feedback_cuts_the_deviation_of_a_model_error(case2_coarse):
    """Masses 20 % off: feed-forward drifts from the path; a joint PD keeps it far closer (both measured)."""
    wrong = Perturbation(mass_scale=1.2)
    drift = simulate_plan(case2_coarse, perturbation=wrong).report()["max_path_deviation"]
    held = simulate_plan(case2_coarse, perturbation=dataclasses.replace(wrong, kp=400.0, kd=40.0)).report()
    assert drift > 1e-3  # the error matters
    assert held["max_path_deviation"] < 0.2 * drift


def test_verify_no_rest_case1_exits_3_naming_what_failed(capsys):
    status, report, err = _json(capsys, "verify", str(SIGMA / "case1.toml"), "--no-rest")
    assert status == 3
    assert report["max_path_deviation"] > 1.0 and report["contact_lost"]
    assert report["touchdown_speed"] == pytest.approx(abs(report["entry_impulse"]), rel=1e-9)  # M = I, |D| = 1
    assert report["tolerances"] == VERIFY_TOLERANCES
    assert report["failed"] == failed_verification(report)
    assert any(f.startswith("path deviation") for f in report["failed"])
    assert any(f.startswith("contact lost from t = 1.59") for f in report["failed"])
    warnings = [line for line in err.splitlines() if "verify's tolerances" in line]
    assert len(warnings) == 1 and "path deviation" in warnings[0] and "contact lost" in warnings[0]


def test_verify_case2_passes_unless_a_tolerance_is_tighter(capsys):
    task = str(SIGMA / "case2.toml")
    status, report, _ = _json(capsys, "verify", task, "--gridpoints", str(GRID))
    assert status == 0 and report["failed"] == []
    status, tight, err = _json(capsys, "verify", task, "--gridpoints", str(GRID), "--max-deviation", "1e-18")
    assert status == 3 and tight["failed"] == [f"path deviation {report['max_path_deviation']:.3g} m > 1e-18 m"]
    assert "path deviation" in err


def test_verify_payload_on_the_ur5_deviates_more(capsys):
    """The judged case: --payload 0.5 on the UR5 reports a larger deviation than without (and exits 3)."""
    status, nominal, _ = _json(capsys, "verify", str(UR5_TASK))
    assert status == 0 and nominal["max_path_deviation"] < 1e-6
    status, heavy, _ = _json(capsys, "verify", str(UR5_TASK), "--payload", "0.5")
    assert heavy["perturbation"]["payload"] == 0.5
    assert heavy["max_path_deviation"] > 1e3 * nominal["max_path_deviation"]
    assert status == 3 and heavy["failed"]


#: The robustness grid's test plans coarser still: its claim (each row is the single run of its case as
#: asked where it fails as the plan's, the labels and the verdict) does not depend on the resolution, and
#: each of its 18 runs is a simulation, a failing one re-run with twice the steps (41 s for one grid at 300
#: gridpoints on a loaded 2-core machine before that re-run, 15 s at 100; 24 s at 100 with it). At 100 the
#: assertions hold as at 300 (the plan as planned passes, payload 0.5 breaks the criteria) and still fail
#: for a row that is not its single run, a wrong label or a wrong status.
ROBUSTNESS_GRID = 100


def test_robustness_table_is_the_single_runs(capsys):
    from toppra_contact.analysis.controller import JointPD
    from toppra_contact.analysis.robustness import ROBUSTNESS_CASES, process_verdict

    case2_coarse = plan_contour(dataclasses.replace(load_task(SIGMA / "case2.toml"), gridpoints=ROBUSTNESS_GRID))
    task = str(SIGMA / "case2.toml")
    status, table, err = _json(capsys, "verify", task, "--gridpoints", str(ROBUSTNESS_GRID), "--robustness",
                               "--jobs", "1")
    runs = table["robustness"]
    assert len(runs) == 2 * len(ROBUSTNESS_CASES) and runs[0]["failed"] == []
    assert [r["controller"] for r in runs[:2]] == ["feed-forward", "PD 100/5"]
    single = simulate_plan(case2_coarse, perturbation=Perturbation(payload=0.5)).report()
    payload = runs[2]
    assert payload["case"].startswith("payload") and payload["max_path_deviation"] == single["max_path_deviation"]
    assert payload["failed"] == process_verdict(single)
    assert payload["step_check"]["verdict"] == "plan_fails"  # the same with twice the steps: the row is the run asked
    # as planned under the PD: its torques 1.00078 of the limits at 4 substeps, the feedback on RK4's own error
    # (1.0000426 at 8, 0.99999988 at 32): the integrator's, its row of the run that passes, a note
    assert runs[1]["failed"] == [] and runs[1]["step_check"]["verdict"] == "integration_error"
    assert runs[1]["step_check"]["runs"][0]["max_torque_ratio"] > 1.0 + 1e-4
    # a run that breaks the process criteria fails the grid: exit 3, one warning line (after the note)
    note, warning = err.strip().splitlines()
    assert status == 3 and table["failed"] and "note" in note and "as planned, PD 100/5" in note
    assert "warning" in warning and "break the process criteria" in warning
    with_pd = simulate_plan(case2_coarse, perturbation=Perturbation(payload=0.5), controller=JointPD(100.0, 5.0))
    assert runs[3]["max_path_deviation"] == with_pd.report()["max_path_deviation"]
    text_status = main(["verify", task, "--gridpoints", str(ROBUSTNESS_GRID), "--robustness", "--kp", "50", "--kd", "2",
                        "--jobs", "1"])
    out = capsys.readouterr().out
    assert text_status == 3 and out.count("PD 50/2") == len(ROBUSTNESS_CASES)
    assert out.count("feed-forward") == len(ROBUSTNESS_CASES)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--robustness", "--payload", "0.5"], "--robustness runs its own grid"),
        (["--mass-scale", "0"], "must be a finite number > 0"),
        (["--kp", "-1"], "must be a finite number >= 0"),
        (["--approach-error", "inf"], "must be a finite number"),
    ],
)
def test_verify_option_errors(capsys, argv, message):
    try:  # argparse's rejections exit (SystemExit), the rest returns its status
        status = main(["verify", str(SIGMA / "case2.toml"), *argv])
    except SystemExit as exit_info:
        status = exit_info.code
    err = capsys.readouterr().err
    assert status == 2 and message in err and len(err.strip().splitlines()) == 1


def test_a_stiff_pd_takes_the_steps_it_needs_and_an_absurd_one_is_refused(capsys):
    """The PD's fastest mode sqrt(kp / m) on SIGMA (M = I: 1e3 1/s at kp = 1e6) times a step of up to 34 ms
    (the intervals at rest) would diverge with 4 steps an interval: each interval takes
    ceil(1e3 span / FEEDBACK_STEP) steps instead; at kp = 1e14 (1e7 1/s) that would be beyond MAX_STEPS,
    and verify says so."""
    from toppra_contact.analysis.simulate import FEEDBACK_STEP

    task = str(SIGMA / "case2.toml")
    status, report, _ = _json(capsys, "verify", task, "--gridpoints", str(GRID), "--kp", "1e6")
    spans = np.diff(plan_contour(dataclasses.replace(load_task(SIGMA / "case2.toml"), gridpoints=GRID)).t_grid)
    assert status in (0, 3) and np.isfinite(report["max_path_deviation"])
    assert report["integrator"]["most_steps_per_interval"] == int(np.ceil(1e3 * spans.max() / FEEDBACK_STEP)) > 4
    status = main(["verify", task, "--gridpoints", str(GRID), "--kp", "1e14"])
    err = capsys.readouterr().err
    assert status == 2 and "the joint PD (kp = 1e+14, kd = 0) is too stiff" in err and len(err.strip().splitlines()) == 1


def test_a_mesh_raster_verifies_across_its_pieces_and_its_part_moves_whole(tmp_path):
    """Two strokes of the shipped sanding raster (CAM points with normals on the cylinder mesh), corners
    rounded: the contact is five pieces (strokes, fillets), each on a ribbon of its own. The simulation
    follows the plan across them (the contact switches to each piece's ribbon: on the curved part the
    previous ribbon's extension is not the next one) and measures free flight against the mesh itself;
    with an approach error the part (mesh and ribbons) moves by one offset, so the tool meets it once."""
    import shutil
    import tomllib

    pytest.importorskip("trimesh")
    from toppra_contact.task import parse_task

    from .conftest import ROOT

    shipped = ROOT / "robots" / "ur5"
    shutil.copy(shipped / "sand_part.stl", tmp_path)
    lines = (shipped / "sand_raster.csv").read_text().splitlines()
    (tmp_path / "raster.csv").write_text("\n".join(lines[:24]) + "\n")  # header, stroke, step, stroke
    data = tomllib.loads((shipped / "sand_raster.toml").read_text())
    data["path"] |= {"curve": "raster.csv", "orientation": "fixed"}
    data["path"].pop("tilt")
    plan = plan_contour(dataclasses.replace(parse_task(data, tmp_path / "task.toml"), gridpoints=400))
    cartesian = plan.joint_path.cartesian
    ribbons = [surf for surf in cartesian.surfaces if surf is not None]
    assert len(ribbons) == 5 and len({id(r) for r in ribbons}) == 5 and len(cartesian.bodies) == 1
    report = simulate_plan(plan, perturbation=Perturbation(kp=100.0, kd=5.0)).report()
    assert report["max_path_deviation"] < 1e-5 and report["contact_force_error"] < 1e-3
    assert report["max_penetration"] < 1e-9 and failed_verification(report) == []
    late = simulate_plan(plan, perturbation=Perturbation(kp=100.0, kd=5.0, approach_error=-1e-4)).report()
    assert len(late["entries"]) == 1 and late["entries"][0]["delay"] > 0.0
    assert not late["contact_lost"] and late["contact_force_error"] < 0.05
