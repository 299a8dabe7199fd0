"""The normal force as a decision variable: exact elimination, optimality, the chosen force.

With ``normal_force = {min, max}`` the force f enters T = a u + b x + g - w f
linearly and is eliminated by Fourier-Motzkin, so the planner solves the
relaxation of every fixed-force problem with a force inside the band.
"""

import dataclasses
import json

import numpy as np
import pytest

from toppra_contact import plan_contour
from toppra_contact.constraints.elimination import eliminate_force
from toppra_contact.constraints.terms import ContactTerms
from toppra_contact.constraints.forces import ForceBand, ForceTable

from .cli_runner import run_cli
from .conftest import SIGMA, replace_contact
from .sigma_dynamics import assert_sigma_torques

BAND = (0.5, 1.0)  # at most ~1.03 N can be held at Case 1's entry while setting off from rest
FIXED = (0.5, 0.75, 0.9, 1.0)


def band(lo, hi):
    return ForceBand(ForceTable.constant(lo), ForceTable.constant(hi))


def _best_margin(terms, limit, u, x):
    """Independent test: max over f in the band of the smallest torque slack (> 0: some f works).

    Each slack is linear in f, so their minimum is concave and piecewise linear:
    its maximum on [f_lo, f_hi] is at an end or where two slacks cross.
    """
    T0 = terms.a * u + terms.b * x + terms.g  # torque without contact: T = T0 - w f
    # slack_r(f) = s0_r + k_r f for hi - T >= 0 and T - lo >= 0
    s0 = np.hstack([limit[:, 1] - T0, T0 - limit[:, 0]])
    k = np.hstack([terms.w, -terms.w])
    candidates = [terms.f_lo, terms.f_hi]
    for r in range(k.shape[1]):
        for q in range(r + 1, k.shape[1]):
            with np.errstate(divide="ignore", invalid="ignore"):
                f = (s0[:, q] - s0[:, r]) / (k[:, r] - k[:, q])
            candidates.append(np.where(np.isfinite(f), np.clip(f, terms.f_lo, terms.f_hi), terms.f_lo))
    return np.max([np.min(s0 + k * f[:, None], axis=1) for f in candidates], axis=0)


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_elimination_is_exact(n):
    """Random rows: the eliminated rows hold iff a force in the band keeps every torque in its box.

    Points within 1e-9 of the boundary (either test) are skipped: there the two
    tests may disagree by rounding only. A fifth of the joints get w_i = 0 (a
    joint the contact does not load) and a fifth of the bands zero width.
    """
    rng = np.random.default_rng(n)
    N = 4000
    w = rng.normal(size=(N, n)) * (rng.random((N, n)) > 0.2)
    f_lo = rng.uniform(0, 1, N)
    f_hi = np.where(rng.random(N) > 0.2, f_lo + rng.uniform(0, 2, N), f_lo)
    scale = 0.6 if n < 3 else 0.3  # about half the points feasible
    terms = ContactTerms(*(scale * rng.normal(size=(N, n)) for _ in range(3)), w, f_lo, f_hi)
    limit = np.stack([-rng.uniform(0.5, 2, n), rng.uniform(0.5, 2, n)], axis=1)
    u, x = rng.normal(size=(N, 1)), rng.uniform(0, 2, (N, 1))
    alpha, beta, gamma = eliminate_force(terms, limit)
    assert alpha.shape == (N, n * n + n)
    assert np.all((np.abs(alpha) + np.abs(beta) + np.abs(gamma)).max(axis=1) > 0)  # no empty row 0 <= 0
    eliminated = (alpha * u + beta * x + gamma).max(axis=1)
    direct = _best_margin(terms, limit, u, x)
    clear = (np.abs(eliminated) > 1e-9) & (np.abs(direct) > 1e-9)
    assert clear.sum() > 0.99 * N
    assert 0.1 * N < (direct[clear] > 0).sum() < 0.9 * N  # both outcomes are exercised
    np.testing.assert_array_equal(eliminated[clear] <= 0, direct[clear] > 0)


@pytest.fixture(scope="module", params=["case1_task", "case2_task"])
def band_case(request):
    task = request.getfixturevalue(request.param)
    fixed = {f: plan_contour(replace_contact(task, normal_force=ForceTable.constant(f))) for f in FIXED}
    return task, plan_contour(replace_contact(task, normal_force=band(*BAND))), fixed


def test_band_is_no_slower_than_any_fixed_force_inside(band_case):
    """tf(band) <= tf(f) for f in the band, and the speed dominates at every gridpoint.

    The band's eliminated rows admit, at every gridpoint, every (u, x) that a
    fixed force in the band admits, so its discretized problem is a relaxation
    and TOPP-RA's profile, the pointwise largest admissible one, dominates.
    Tolerance 1e-9 (relative) for rounding in the seidel LPs.
    """
    _, chosen, fixed = band_case
    for f, plan in fixed.items():
        assert chosen.tf <= plan.tf * (1 + 1e-9), f
        assert np.all(chosen.sd >= plan.sd - 1e-9), f


def test_case1_band_beats_its_lower_end(case1_task):
    """On Case 1 a larger force than the band's minimum helps somewhere: tf(band) < tf(0.5 N).

    Both the force and the centripetal acceleration need the robot to push towards
    the circle's centre, so the smaller force is usually better; but the torque box
    is not round: near the entry (n at -75 deg) a larger f lowers |T_x| and leaves
    more for the tangential acceleration. 3.3434 s against 3.3489 s at 1000
    gridpoints; we ask for a gain of at least 1e-3 s.
    """
    low = plan_contour(replace_contact(case1_task, normal_force=ForceTable.constant(BAND[0])))
    chosen = plan_contour(replace_contact(case1_task, normal_force=band(*BAND)))
    assert chosen.tf < low.tf - 1e-3


@pytest.mark.parametrize("case", ["case1_task", "case2_task"])
def test_zero_width_band_is_the_fixed_force(case, request, case1_plan, case2_plan):
    """{min = 1, max = 1} gives the fixed-force plan.

    A band of zero width on the grid leaves nothing to choose: the planner uses
    the fixed force's rows (constraint.chooses_force), so tf agrees within 1e-12
    relative and sd within 1e-9.
    """
    task = request.getfixturevalue(case)
    fixed = case1_plan if case == "case1_task" else case2_plan
    plan = plan_contour(replace_contact(task, normal_force=band(1.0, 1.0)))
    assert plan.laws[0].chosen
    assert plan.tf == pytest.approx(fixed.tf, rel=1e-12)
    np.testing.assert_allclose(plan.sd, fixed.sd, atol=1e-9)


def test_chosen_force_is_in_band_and_holds_every_torque(band_case):
    """Dense samples: f in [0.5, 1] on contact, 0 off it; |T_i| <= 1; f is the band's middle unless a torque binds.

    Torque tolerance 1e-6: the rows hold at both ends of each interval, inside it
    the error is O(delta^2) (below 1e-8 here). The rule: f = 0.75 N, or some joint
    torque at its limit (within 1e-6) that stops f from moving towards 0.75.
    """
    _, plan, _ = band_case
    out = plan.sample(3)
    f, tau, s = out["normal_force"], out["tau"], out["s"]
    s1, s2 = plan.joint_path.cartesian.contact_intervals[0]
    inside = (s > s1) & (s < s2)
    assert np.all(f[inside] >= BAND[0]) and np.all(f[inside] <= BAND[1])
    assert np.all(f[(s < s1) | (s > s2)] == 0.0)
    assert np.abs(tau).max() <= 1.0 + 1e-6
    off_middle = inside & (np.abs(f - 0.75) > 1e-9)
    assert np.all(np.abs(tau[off_middle]).max(axis=1) >= 1.0 - 1e-6)
    # the force really varies (0.50-0.70 N in Case 1, 0.50-0.54 N in Case 2, where the
    # torques bind almost all along the contact): it is chosen, not an end of the band
    assert f[inside].max() - f[inside].min() > 0.01


def test_out_arrays_with_a_band_obey_pinocchio_dynamics(tmp_path):
    """--out torques are RNEA minus J^T n f with the chosen f, and the JSON reports the chosen range."""
    text = (SIGMA / "case2.toml").read_text().replace('urdf = "sigma.urdf"', f'urdf = "{SIGMA / "sigma.urdf"}"')
    text = text.replace("normal_force = 1.0 ", "normal_force = { min = 0.5, max = 1.0 } ")
    task = tmp_path / "band.toml"
    task.write_text(text)
    out = tmp_path / "band.npz"
    res = run_cli("plan", task, "--gridpoints", "600", "--json", "--out", out)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    (contact,) = summary["contacts"]
    assert contact["force_chosen"] is True
    assert BAND[0] <= contact["normal_force"]["min"] < contact["normal_force"]["max"] <= BAND[1]
    d = np.load(out)
    assert_sigma_torques(d, stride=5)
    assert np.abs(d["tau"]).max() <= 1 + 1e-6


def test_band_plans_scale_exactly_with_the_limits(case1_task):
    """Torque limits and the band both k times larger: every torque row is the same up to k, so
    tf(k) sqrt(k) = tf(1) and the chosen force is k times the one at k = 1 (to 1e-9, rounding).

    SIGMA's limits are 1, where the band's rows' normalization (the largest half-width) is 1 too:
    this is the test that sees it (scaled torques and forces, a scale of k)."""
    base = plan_contour(replace_contact(case1_task, normal_force=band(*BAND)), 300)
    for k in (4.0, 0.25):
        task = replace_contact(dataclasses.replace(case1_task, torque_limit=case1_task.torque_limit * k),
                               normal_force=band(BAND[0] * k, BAND[1] * k))
        plan = plan_contour(task, 300)
        assert plan.tf * np.sqrt(k) == pytest.approx(base.tf, rel=1e-9)
        chosen = plan.summary()["contacts"][0]["normal_force"]
        expected = base.summary()["contacts"][0]["normal_force"]
        assert chosen["max"] == pytest.approx(k * expected["max"], rel=1e-9)
