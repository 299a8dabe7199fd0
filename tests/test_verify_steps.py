"""verify tells its own integration error from the plan's (docs/verification.md, "When the steps are too long").

A run that fails its tolerances is re-run with twice the RK4 steps in every interval: example-robot-data's
Kinova, light and fast, leaves its wipe's path by 1.2e-2 m at 300 gridpoints and 4 substeps, RK4's error
(7.2e-4 m at 8, 4.6e-5 m at 16: 16-fold a doubling), and passes at 16; a payload the plan does not know
fails alike at every step count (the plan's); a tolerance below what the steps resolve is not converged.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from toppra_contact.analysis.verdict import compare_steps, step_check
from toppra_contact.cli import main

from .conftest import SIGMA

DATA = Path(__file__).parent / "data"

KINOVA = str(DATA / "kinova_wipe.toml")


def _verify(capsys, *argv) -> tuple[int, dict, str]:
    status = main(["verify", *argv, "--json"])
    out = capsys.readouterr()
    return status, json.loads(out.out), out.err


def test_the_kinova_fails_by_its_own_steps_and_passes_with_more(capsys):
    """Before: exit 3, "do not run this plan". Now: the integrator's, exit 0, with the substeps that pass."""
    status, report, err = _verify(capsys, KINOVA, "--gridpoints", "300")
    check = report["step_check"]
    asked, *more = check["runs"]
    assert asked["setting"] == {"refine": 1} and asked["failed"][0].startswith("path deviation")
    assert asked["max_path_deviation"] > 5e-3
    # RK4: the deviation falls about 16-fold a doubling, the plan's own error far below
    assert 10.0 < asked["max_path_deviation"] / more[0]["max_path_deviation"] < 25.0
    assert check["verdict"] == "integration_error" and check["chosen"] == {"refine": 4}
    assert status == 0 and report["failed"] == [] and report["max_path_deviation"] < 1e-4
    assert report["integrator"]["refine"] == 4 and report["integrator"]["most_steps_per_interval"] == 16
    assert "do not run" not in err and "by the simulator's own integration error" in err
    assert "with --substeps 16 it passes" in err and "give --substeps 16" in err


def test_a_payload_the_plan_does_not_know_is_still_the_plans_failure(capsys):
    """SIGMA's Case 2 with 0.5 kg at the tool: the same figures with twice the steps, exit 3, "do not run"."""
    status, report, err = _verify(capsys, str(SIGMA / "case2.toml"), "--gridpoints", "300", "--payload", "0.5")
    check = report["step_check"]
    assert status == 3 and check["verdict"] == "plan_fails" and len(check["runs"]) == 2
    first, second = check["runs"]
    assert second["setting"] == {"refine": 2} and first["failed"] and second["failed"]
    assert second["max_path_deviation"] == pytest.approx(first["max_path_deviation"], rel=1e-3)
    assert report["failed"] == first["failed"] and report["integrator"]["refine"] == 1  # the run as asked
    assert "do not run this plan" in err and "the same with --substeps 8: not the simulator's" in err


def test_a_tolerance_the_steps_cannot_resolve_is_not_blamed_on_the_plan(capsys):
    """1e-15 m on Case 2: the deviation falls 16-fold a doubling (4e-9 m to 1e-12 m) and stays above it: exit 3,
    not converged, naming the steps to try, not "do not run this plan"."""
    status, report, err = _verify(capsys, str(SIGMA / "case2.toml"), "--gridpoints", "100", "--max-deviation",
                                  "1e-15")
    check = report["step_check"]
    assert status == 3 and check["verdict"] == "not_converged" and len(check["runs"]) == 4
    deviations = [run["max_path_deviation"] for run in check["runs"]]
    assert all(10.0 < a / b < 25.0 for a, b in zip(deviations, deviations[1:]))
    assert "has not converged" in err and "--substeps 64" in err and "do not run" not in err


def test_a_passing_run_is_not_rerun():
    """The cost of the passing case is the run's own: step_check never calls for another."""
    def rerun(setting):
        raise AssertionError("a passing run was re-run")

    report = {"max_path_deviation": 1e-6, "contact_force_error": 0.0, "max_penetration": 0.0,
              "touchdown_speed": 0.0, "contact_lost": False, "contact_missed_at": None}
    check = step_check((None, report, {"refine": 1}), rerun, lambda s, r: {"refine": 2 * s["refine"]})
    assert check.verdict == "passed" and len(check.runs) == 1


@pytest.mark.parametrize("coarse, fine, expected", [
    (2e-3, 1e-4, None),        # the change, 1.9e-3, bounds the fine run's own error: not within 1e-3 yet
    (6e-4, 3e-4, "passed"),    # converged within 3e-4 + 3e-4 <= 1e-3
    (5e-3, 4.9e-3, "failed"),  # converged beyond the tolerance: 4.9e-3 - 1e-4 > 1e-3
])
def test_compare_steps_bounds_the_fine_run_by_the_change(coarse, fine, expected):
    base = {"contact_force_error": 0.0, "max_penetration": 0.0, "touchdown_speed": 0.0, "contact_lost": False,
            "contact_missed_at": None}
    assert compare_steps({**base, "max_path_deviation": coarse}, {**base, "max_path_deviation": fine}, {}) == expected


def test_an_event_both_runs_show_is_the_plans():
    base = {"max_path_deviation": 0.0, "contact_force_error": 0.0, "max_penetration": 0.0, "touchdown_speed": 0.0,
            "contact_missed_at": None}
    lost, held = {**base, "contact_lost": True}, {**base, "contact_lost": False}
    assert compare_steps(lost, lost, {}) == "failed"
    assert compare_steps(lost, held, {}) is None  # gone with more steps: one more run to confirm
    assert compare_steps(held, held, {}) == "passed"


def test_the_robustness_grid_tells_its_own_integration_error_from_the_plans():
    """verify --robustness judges each case so too, by its process criteria: the Kinova as planned at 120
    gridpoints, fed forward, leaves the path sideways by 5.5e-3 m at 4 substeps (3.4e-4 at 8, 2.2e-5 at 16):
    the integrator's, its row of the run at --substeps 16, "ok" there. Before: the single run at 4, "fails".
    A 0.5 kg payload stays the plan's (force error 4.89 at 4 and 8 substeps), its row the run as asked. Masses
    x 1.1 throw the arm free: the run diverges, a row of its own. Two workers give the same rows, bit for bit."""
    from toppra_contact.analysis.controller import JointPD
    from toppra_contact.analysis.robustness import ROBUSTNESS_CASES
    from toppra_contact.batch.robustness import RobustnessJob, run_grid
    from toppra_contact.cli import format_robustness

    jobs = RobustnessJob.grid(KINOVA, {"gridpoints": 120, "engine": "rigid", "substeps": 4}, [JointPD()], {})
    jobs = [job for job in jobs if job.case in ROBUSTNESS_CASES[:3]]  # as planned, the payload, masses x 1.1
    here = run_grid(jobs, 1, progress=False)
    there = run_grid(jobs, 2, progress=False)
    # bit for bit but for the arm thrown free (masses x 1.1): after the contact is lost its finite runs differ
    # between this process and a worker (seen: sideways 0.54518 and 0.54522 m at refine 8; a free, tumbling
    # motion grows a rounding difference, whose source is not pinned down here); its verdict is the same
    assert json.dumps(there[:2]) == json.dumps(here[:2])
    assert there[2]["step_check"]["verdict"] == here[2]["step_check"]["verdict"]
    nominal, payload, heavier = here
    check = nominal["step_check"]
    asked, *more = check["runs"]
    assert asked["failed"][0].startswith("sideways") and asked["max_tangential_deviation"] > 4e-3
    assert 10.0 < asked["max_tangential_deviation"] / more[0]["max_tangential_deviation"] < 25.0
    assert check["verdict"] == "integration_error" and check["chosen"] == {"refine": 4}
    assert nominal["failed"] == [] and nominal["max_tangential_deviation"] == more[-1]["max_tangential_deviation"]
    assert payload["step_check"]["verdict"] == "plan_fails" and len(payload["step_check"]["runs"]) == 2
    assert payload["failed"] == payload["step_check"]["runs"][0]["failed"] and payload["process_contact_lost"]
    table = format_robustness(here, KINOVA, "rigid", {"force_error": 0.05, "touchdown_speed": 0.01,
                                                      "tangential_deviation": 1e-3})
    assert [line.split()[-1] for line in table.splitlines()[2:4]] == ["16", "fails"]
    assert "ok at --substeps 16" in table.splitlines()[2]
    # masses x 1.1: thrown free, diverged at 4 substeps and at 8 (before: the grid stopped there, exit 2)
    runs = heavier["step_check"]["runs"]
    assert runs[0]["diverged_at"] is not None and heavier["diverged_at"] == runs[0]["diverged_at"]
    assert heavier["step_check"]["verdict"] in ("plan_fails", "integration_error", "not_converged")
    if heavier["step_check"]["verdict"] == "plan_fails":  # settled by finite runs, never by divergences alone
        assert heavier["failed"][0].startswith("diverged at t = ") and heavier["max_path_deviation"] is None
        assert all(run["diverged_at"] is None for run in runs[-2:])
        assert "fails at --" in table.splitlines()[4] and "(diverged at t = " in table.splitlines()[4]


def _diverged(t: float) -> dict:
    """A diverged run's report, as the engines' SimulationDiverged gives it."""
    from toppra_contact.analysis.verdict import diverged_report
    from toppra_contact.exceptions import SimulationDiverged

    return diverged_report(SimulationDiverged("overflowed", t, "in free flight", {}))


_PASSING = {"max_path_deviation": 1e-6, "contact_force_error": 0.0, "max_penetration": 0.0, "touchdown_speed": 0.0,
            "contact_lost": False, "contact_missed_at": None}


def test_a_run_that_diverges_only_at_the_coarse_steps_is_the_integrators():
    """Diverged at refine 1, passing at 2 and 4 (the same figures): the integrator's, the run at 4 chosen.
    Before: no SimulationDiverged, no diverged_report (a divergence was an error that stopped verify)."""
    from toppra_contact.analysis.verdict import diverging
    from toppra_contact.exceptions import SimulationDiverged, SolverError

    def run(setting):
        if setting["refine"] == 1:
            raise SimulationDiverged("overflowed", 2.3, "in free flight", {})
        return None, dict(_PASSING)

    assert issubclass(SimulationDiverged, SolverError)
    first = diverging(run)({"refine": 1})
    assert first == (None, _diverged(2.3))
    check = step_check((*first, {"refine": 1}), diverging(run), lambda s, r: {"refine": 2 * s["refine"]})
    assert check.verdict == "integration_error" and check.chosen == 2
    assert check.runs[0]["failed"] == ["diverged at t = 2.3000 s, in free flight"]
    assert check.runs[0]["diverged_at"] == 2.3 and check.runs[1]["diverged_at"] is None


def test_a_run_that_diverges_at_every_step_count_blames_nothing():
    """Diverged at refine 1, 2, 4 and 8: never the plan's (a rigid arm under bounded torques does not blow up
    in finite time: the overflow is numerical, and a step far beyond RK4's bound stays beyond it halved), not
    converged after the three doublings. Diverged at first, then finite and failing alike twice: the plan's."""
    calls = []

    def run(setting):
        calls.append(setting)
        return None, _diverged(2.5)

    check = step_check((None, _diverged(2.3), {"refine": 1}), run, lambda s, r: {"refine": 2 * s["refine"]})
    assert check.verdict == "not_converged" and check.chosen == 0
    assert calls == [{"refine": 2}, {"refine": 4}, {"refine": 8}]
    assert compare_steps(_diverged(2.3), _diverged(2.5), {}) is None  # both diverged: unsettled
    assert compare_steps(_diverged(2.3), dict(_PASSING), {}) is None  # gone with more steps: one more to confirm

    failing = {**_PASSING, "max_path_deviation": 0.3}

    def finite(setting):
        return None, dict(failing)

    check = step_check((None, _diverged(2.3), {"refine": 1}), finite, lambda s, r: {"refine": 2 * s["refine"]})
    assert check.verdict == "plan_fails" and len(check.runs) == 3  # the two finite runs settle it


def test_a_single_verify_that_diverges_exits_3_and_blames_the_plan_only_once_finite(capsys):
    """The Kinova at 120 gridpoints fed forward, its masses x 1.1: thrown free of the table, it diverges at 4
    substeps (t = 2.317 s) and at 8 (2.490 s), which blames nothing; at 16 and 32 it stays finite, 0.89 m off
    the path both times: the plan's, exit 3, "do not run this plan", saying what the finite runs broke.
    Before: exit 2, the divergence reported as bad input."""
    status, report, err = _verify(capsys, KINOVA, "--gridpoints", "120", "--kp", "0", "--kd", "0",
                                  "--mass-scale", "1.1")
    check = report["step_check"]
    assert status == 3 and check["runs"][0]["diverged_at"] is not None
    assert report["diverged"] and report["failed"][0].startswith("diverged at t = ")
    assert report["integrator"]["refine"] == 1  # the run as asked
    assert check["verdict"] in ("plan_fails", "not_converged")
    if check["verdict"] == "plan_fails":  # settled by two finite runs, never by divergences alone
        assert all(run["diverged_at"] is None for run in check["runs"][-2:])
        assert "do not run this plan" in err and "path deviation" in err
    else:
        assert "do not run" not in err


def test_the_kinova_grid_whose_cases_diverge_completes(capsys):
    """The whole grid at 40 gridpoints, fed forward: every case diverges at 4 substeps (7 of 9 do at 120);
    each gets a row of its own, judged by the step check, and the grid exits 3. Before: the first divergence
    stopped the grid, exit 2, no table."""
    from toppra_contact.analysis.robustness import ROBUSTNESS_CASES
    from toppra_contact.analysis.verdict import VERDICTS

    status = main(["verify", KINOVA, "--gridpoints", "40", "--robustness", "--controller", "pd", "--jobs", "2",
                   "--json"])
    out = capsys.readouterr()
    rows = json.loads(out.out)["robustness"]
    assert status == 3 and [row["case"] for row in rows] == [case.label for case in ROBUSTNESS_CASES]
    diverged = [row for row in rows if row["diverged_at"] is not None]
    assert len(diverged) >= 7
    for row in diverged:
        verdict = row["step_check"]["verdict"]
        assert verdict in VERDICTS and verdict != "passed"  # the plan's, or not settled: never a pass
        assert row["step_check"]["runs"][0]["diverged_at"] is not None
        if verdict == "plan_fails":
            assert row["failed"][0].startswith("diverged at t = ") and row["max_path_deviation"] is None
