"""Dense checks in every plan, and the ``verify`` / ``--no-rest`` command line."""

import json

import numpy as np
import pytest

from toppra_contact import check_plan
from toppra_contact.analysis.checks import failed_checks

from .cli_runner import run_cli
from .conftest import SIGMA

def run(*args):
    """The command in this process, answered as by a real one (tests/cli_runner.py)."""
    return run_cli(*args)


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_plan_json_has_the_dense_checks(case):
    """A time-optimal plan saturates a limit: max |T|/limit is 1 within toppra's margin: above by at
    most 1e-6, below by at most 1e-5 (the planner keeps |a| 1e-8 / 2 delta of each row's range free for
    toppra's forward-pass margin, 2e-6 at 400 gridpoints, see scaling.py); the tool is on the circle
    (|phi| <= 1e-12) and the torques hold the force (1e-9)."""
    res = run("plan", SIGMA / f"{case}.toml", "--json", "--gridpoints", 400)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert 1.0 - 1e-5 <= out["max_torque_ratio"] <= 1.0 + 1e-6
    assert out["max_contact_error"] <= 1e-12 and out["contact_error_measure"] == "phi"
    assert out["max_contact_distance"] <= 1e-12
    assert out["contact_force_error"] <= 1e-9
    assert out["dense_samples"] == 4 * 399 + 1


def test_dense_checks_catch_violations(case2_plan):
    """The checks can fail: halved limits double the ratio, a tool moved 1 mm off the circle gives
    the |phi| of (5.2) there, a requested force 10 % above what the torques hold gives 0.1 / 1.1."""
    samples = case2_plan.sample()
    base = check_plan(case2_plan, samples)
    limit = case2_plan.torque_limit
    try:
        case2_plan.torque_limit = limit / 2
        assert check_plan(case2_plan, samples)["max_torque_ratio"] == pytest.approx(2 * base["max_torque_ratio"])
    finally:
        case2_plan.torque_limit = limit
    moved = dict(samples, q=samples["q"] + np.array([0.0, -1e-3]) * samples["in_contact"][:, None])
    q = moved["q"][samples["in_contact"]]
    phi = q[:, 0] ** 2 + (q[:, 1] - 1.5) ** 2 - 0.25  # (5.2)
    assert 5e-4 < np.abs(phi).max() < 1e-3
    assert check_plan(case2_plan, moved)["max_contact_error"] == pytest.approx(np.abs(phi).max(), rel=1e-9)
    # the distance to the circle, |q - c| - r, is the 1 mm moved within its first-order change of phi
    distance = np.abs(np.hypot(q[:, 0], q[:, 1] - 1.5) - 0.5).max()
    assert 5e-4 < distance < 1e-3
    assert check_plan(case2_plan, moved)["max_contact_distance"] == pytest.approx(distance, rel=1e-9)
    assert failed_checks(check_plan(case2_plan, moved))[0].startswith("max_contact_distance = ")
    asked = dict(samples, normal_force=samples["normal_force"] * 1.1)
    assert check_plan(case2_plan, asked)["contact_force_error"] == pytest.approx(0.1 / 1.1, rel=1e-6)


@pytest.mark.parametrize("side", [0, 1])
def test_each_side_of_the_torque_box_is_checked_on_its_own(case1_plan, side):
    """Case 1 is bang-bang (the tool starts and stops at rest, twice): the joint forces reach both limits of
    the box, -1 and +1 (5.17), within toppra's margin (asserted below). Halving one side of the box alone (the lower, then
    the upper limit) makes the torques on that side of zero twice their limit: the ratio is 2 (within the
    plan's 1e-5 margin, as test_plan_json_has_the_dense_checks), and the check names the torque."""
    samples = case1_plan.sample()
    limit = case1_plan.torque_limit.copy()
    tau = case1_plan.command_torques(samples)
    reached = tau.min() if side == 0 else tau.max()
    assert abs(reached) == pytest.approx(1.0, abs=1e-5)  # the side halved below is reached
    halved = limit.copy()
    halved[:, side] /= 2
    try:
        case1_plan.torque_limit = halved
        checks = check_plan(case1_plan, samples)
    finally:
        case1_plan.torque_limit = limit
    assert checks["max_torque_ratio"] == pytest.approx(2.0, abs=2e-5)
    assert failed_checks(checks) == [f"max_torque_ratio = {checks['max_torque_ratio']:.7g} > {1 + 1e-6:.7g}"]


@pytest.mark.parametrize("scale, fails", [(1.001, True), (0.999, False)])
def test_a_plan_a_tenth_of_a_percent_over_its_torque_limits_fails_its_checks(case1_plan, scale, fails):
    """The dense torque check allows 1e-6 above the limit (checks.CHECK_TOLERANCES, docs/verification.md):
    Case 1's plan, saturating its box, is 0.1 % over limits tightened by 1/1.001 and fails; under limits
    loosened by 1/0.999 it passes (0.1 % inside, far from the tolerance either way)."""
    samples = case1_plan.sample()
    limit = case1_plan.torque_limit.copy()
    try:
        case1_plan.torque_limit = limit / scale
        checks = check_plan(case1_plan, samples)
    finally:
        case1_plan.torque_limit = limit
    assert checks["max_torque_ratio"] == pytest.approx(scale, abs=2e-5)
    assert bool(failed_checks(checks)) is fails


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_verify_json(case):
    res = run("verify", SIGMA / f"{case}.toml", "--json", "--gridpoints", 300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("max_path_deviation", "max_contact_error", "contact_force_error", "contact_lost", "entry_impulse"):
        assert key in out
    assert out["max_contact_error"] <= 1e-4 and out["contact_force_error"] <= 0.01
    assert out["contact_lost"] is False and abs(out["entry_impulse"]) <= 1e-9
    assert out["integrator"]["method"] == "RK4" and out["plan"]["gridpoints"] == 300


def test_verify_no_rest_warns_and_shows_the_impact():
    res = run("verify", SIGMA / "case1.toml", "--no-rest", "--json", "--gridpoints", 300, "--substeps", 2)
    assert res.returncode == 3, res.stderr  # the run leaves verify's tolerances (issue 18)
    warnings = [line for line in res.stderr.splitlines() if line]
    # the planner's two kinks without rest, then verify's one line on what failed
    assert len(warnings) == 3 and all(line.startswith("toppra-contact: warning:") for line in warnings)
    assert "verify's tolerances" in warnings[-1] and "contact lost" in warnings[-1]
    out = json.loads(res.stdout)
    assert out["entry_impulse"] > 0.1
    assert out["entry_impulse"] == pytest.approx(out["plan"]["entry"]["impulse"], rel=1e-5)
    assert out["plan"]["entry"]["rest"] is False and out["contact_lost"] is True
    assert out["integrator"]["steps_per_interval"] == 2


def test_verify_human_output_says_how_it_is_integrated():
    res = run("verify", SIGMA / "case2.toml", "--gridpoints", 200, "--baumgarte", 0)
    assert res.returncode == 0, res.stderr
    assert "RK4" in res.stdout and "not stabilised" in res.stdout and "contact lost (lambda < 0)            no" in res.stdout


@pytest.mark.parametrize("args", [("--substeps", 0), ("--baumgarte", -1), ("--substeps", "x")])
def test_bad_verify_options_exit_2_with_one_line(args):
    res = run("verify", SIGMA / "case2.toml", *args)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


def test_the_force_error_is_relative_to_each_samples_own_request_on_a_ramp(shipped_plan):
    """robots/ur5/wipe_table_cell.toml ramps its 20 N on and off over 2 cm. Asked 10 % more than the torques
    hold only where the ramp is between 1 % and 50 % of the 20 N, the error is 0.1 / 1.1 relative to those
    samples' own requests (above the floor of 1e-3 of the largest, checks.FORCE_FLOOR_FRACTION), not the
    0.05 x 0.1 / 1.1 or less it would be relative to the largest request."""
    plan = shipped_plan("ur5/wipe_table_cell.toml")
    samples = plan.sample()
    force = samples["normal_force"]
    largest = force.max()
    assert largest == pytest.approx(20.0)
    low = (force > 0.01 * largest) & (force < 0.5 * largest)
    assert low.sum() >= 10  # the ramps are sampled
    asked = dict(samples, normal_force=np.where(low, 1.1 * force, force))
    checks = check_plan(plan, asked)
    assert checks["contact_force_error_measure"] == "relative"
    assert checks["contact_force_error"] == pytest.approx(0.1 / 1.1, rel=1e-4)
