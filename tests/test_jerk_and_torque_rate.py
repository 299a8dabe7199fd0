"""planning/rates.py: joint jerk and torque rate at samples, against the chain rule on functions written by hand.

The joint path and the torque terms are replaced by analytic functions of s with a breakpoint at
s = 1 (other functions on each side, so a stencil or a sample that takes the wrong side shows):
Q(s), a(s), b(s), g(s), w(s), f(s) below, their derivatives written out by hand. The expected
values are the module docstring's

    qddd  = Q''' sd^3 + 3 Q'' sd sdd + Q' sddd,
    Tdot  = (a' sdd + b' sd^2 + c') sd + a sddd + 2 b sd sdd,   c = g - w f,

and the command's rate Tdot - g' sd; rates.py instead differentiates a, b, c and Q'' numerically
(fourth-order stencils of step 0.02 x the interval), so agreement to 1e-5 checks the stencils,
their sides and the assembly together (the one-sided stencils' truncation, h^4 / 5 |f^(5)|, is some 1e-6 here).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from toppra_contact.planning import rates

BREAK = 1.0
GRID = np.array([0.0, 0.5, 1.0, 1.5, 2.0])


def _piece(s: np.ndarray, side: str) -> np.ndarray:
    """0 left of the breakpoint (and at it from the left), 1 right of it."""
    return np.where((s < BREAK) | ((s == BREAK) & (side == "left")), 0, 1)


def _q(s: np.ndarray, side: str, order: int) -> np.ndarray:
    """d^order Q / ds^order: (sin s, s^3) left of the break, (cos 2s, 2 s^2 + s) right of it; shape (N, 2)."""
    left = _piece(s, side) == 0
    x = [np.sin(s), np.cos(s), -np.sin(s), -np.cos(s)][order]
    y = [s**3, 3 * s**2, 6 * s, 6 + 0 * s][order]
    x2 = [np.cos(2 * s), -2 * np.sin(2 * s), -4 * np.cos(2 * s), 8 * np.sin(2 * s)][order]
    y2 = [2 * s**2 + s, 4 * s + 1, 4 + 0 * s, 0 * s][order]
    return np.stack([np.where(left, x, x2), np.where(left, y, y2)], axis=1)


def _terms(s: np.ndarray, side: str, derivative: bool = False) -> dict[str, np.ndarray]:
    """a, b, g, w (N, 2) and f (N,), or their d/ds: each an exponential, a polynomial or a sine of s, other on each side."""
    k = np.where(_piece(s, side) == 0, 1.0, -2.0)[:, None]  # the right-hand piece: other amplitudes and rates
    e = np.exp(0.5 * k * s[:, None])
    values = {
        "a": np.hstack([1.0 + s[:, None] ** 2 * k, e]),
        "b": np.hstack([np.sin(k * s[:, None]), s[:, None] * k]),
        "g": np.hstack([np.cos(s[:, None]) * k, 3.0 * s[:, None] ** 2]),
        "w": np.hstack([s[:, None] ** 3, k * np.cos(s[:, None])]),
        "f": 2.0 + k[:, 0] * s**2,
    }
    if not derivative:
        return values
    return {
        "a": np.hstack([2.0 * s[:, None] * k, 0.5 * k * e]),
        "b": np.hstack([k * np.cos(k * s[:, None]), k + 0 * s[:, None]]),
        "g": np.hstack([-np.sin(s[:, None]) * k, 6.0 * s[:, None]]),
        "w": np.hstack([3.0 * s[:, None] ** 2, -k * np.sin(s[:, None])]),
        "f": 2.0 * k[:, 0] * s,
    }


class HandPath:
    """The joint path's interface as rates.py reads it: dof, and evaluate(s, side) with B = Q', Bbar = Q''."""

    dof = 2

    def evaluate(self, s: np.ndarray, side: str) -> SimpleNamespace:
        s = np.asarray(s, dtype=float)
        return SimpleNamespace(s=s, side=side, q=_q(s, side, 0), B=_q(s, side, 1), Bbar=_q(s, side, 2))


def hand_terms(joint, laws, samples, side):
    """contact_terms' result for the hand-written functions; f_lo = f (a requested force)."""
    assert isinstance(joint, HandPath) and laws == ["law"] and samples.side == side
    t = _terms(samples.s, side)
    return SimpleNamespace(a=t["a"], b=t["b"], g=t["g"], w=t["w"], f_lo=t["f"], f_hi=t["f"])


@pytest.fixture
def hand(monkeypatch):
    monkeypatch.setattr(rates, "contact_terms", hand_terms)


def _plan(**fields) -> SimpleNamespace:
    return SimpleNamespace(gridpoints=GRID, joint_path=HandPath(), laws=["law"], **fields)


def _expected(s: np.ndarray, left: np.ndarray, sd, sdd, sddd) -> dict[str, np.ndarray]:
    """The chain rule at each sample, on its own side (left-hand where ``left``)."""
    out = {"qddd": np.empty((s.size, 2)), "tau_rate": np.empty((s.size, 2)), "tau_cmd_rate": np.empty((s.size, 2))}
    for side, mask in (("left", left), ("right", ~left)):
        if not mask.any():
            continue
        x, v, acc, jerk = s[mask], sd[mask, None], sdd[mask, None], sddd[mask, None]
        q1, q2, q3 = (_q(x, side, k) for k in (1, 2, 3))
        t, dt = _terms(x, side), _terms(x, side, derivative=True)
        dc = dt["g"] - dt["w"] * t["f"][:, None] - t["w"] * dt["f"][:, None]
        out["qddd"][mask] = q3 * v**3 + 3.0 * q2 * v * acc + q1 * jerk
        rate = (dt["a"] * acc + dt["b"] * v**2 + dc) * v + t["a"] * jerk + 2.0 * t["b"] * v * acc
        out["tau_rate"][mask] = rate
        out["tau_cmd_rate"][mask] = rate - dt["g"] * v
    return out


#: Samples (interval, fraction): each interval's start and end (the breakpoint's two sides among them),
#: the middle, and 1.8 and 2.6 steps from either end of the breakpoint's intervals (one-sided stencils within
#: 2.5 steps of an end: a central one at 1.8 would reach across the breakpoint).
SAMPLES = [(0, 0.0), (0, 0.5), (1, 0.3), (1, 1.0 - 0.036), (1, 1.0 - 0.052), (1, 1.0), (2, 0.0), (2, 0.036),
           (2, 0.052), (2, 0.7), (3, 0.01), (3, 0.99), (3, 1.0)]


def _states(samples, seed: int = 0):
    interval = np.array([i for i, _ in samples])
    fraction = np.array([f for _, f in samples])
    s = GRID[interval] + fraction * (GRID[interval + 1] - GRID[interval])
    rng = np.random.default_rng(seed)
    sd, sdd, sddd = rng.uniform(0.3, 2.0, s.size), rng.uniform(-3.0, 3.0, s.size), rng.uniform(-5.0, 5.0, s.size)
    return interval, fraction, {"s": s, "sd": sd, "sdd": sdd, "sddd": sddd}


@pytest.mark.parametrize("compensated", [True, False])
def test_jerk_and_torque_rate_are_the_chain_rule(hand, compensated: bool) -> None:
    """qddd, tau_rate (and tau_cmd_rate for a gravity-compensated plan) at samples on both sides of the breakpoint."""
    interval, fraction, states = _states(SAMPLES)
    got = rates.third_order_states(_plan(gravity_compensated=compensated), interval, fraction, states)
    left = fraction > 0.0  # a sample inside its interval or at its end: left-hand (the same inside)
    expected = _expected(states["s"], left, states["sd"], states["sdd"], states["sddd"])
    assert set(got) == ({"qddd", "tau_rate", "tau_cmd_rate"} if compensated else {"qddd", "tau_rate"})
    for name in got:
        np.testing.assert_allclose(got[name], expected[name], rtol=1e-5, atol=1e-5, err_msg=name)


def test_a_plan_without_the_flag_is_not_gravity_compensated(hand) -> None:
    """A plan object without ``gravity_compensated`` (an older one) gets no command rate."""
    interval, fraction, states = _states(SAMPLES[:3])
    assert set(rates.third_order_states(_plan(), interval, fraction, states)) == {"qddd", "tau_rate"}


@pytest.mark.parametrize("where", ["starts", "ends", "inside"])
def test_samples_all_on_one_side(hand, where: str) -> None:
    """Only interval starts (right-hand limits, forward stencils), only ends (left-hand ones, backward stencils),
    or only samples well inside (central stencils): every quantity still filled in, as the chain rule says."""
    fraction = {"starts": 0.0, "ends": 1.0, "inside": 0.5}[where]
    interval, fraction, states = _states([(i, fraction) for i in range(4)], seed=1)
    got = rates.third_order_states(_plan(gravity_compensated=True), interval, fraction, states)
    expected = _expected(states["s"], fraction > 0.0, states["sd"], states["sdd"], states["sddd"])
    for name in got:
        np.testing.assert_allclose(got[name], expected[name], rtol=1e-5, atol=1e-5, err_msg=name)


def test_the_stencils_differentiate_quartics_exactly_inside_their_interval() -> None:
    """_stencil's points stay in the sample's own interval (forward from a start, backward to an end, central
    between), its weights give d/ds of any quartic to rounding, and a point is left-hand unless its stencil is
    a forward one (which starts at the interval's start, a right-hand limit)."""
    plan = SimpleNamespace(gridpoints=GRID)
    interval, fraction, states = _states(SAMPLES)
    s = states["s"]
    offsets, weights, left = rates._stencil(plan, interval, s, fraction)
    points = s[:, None] + offsets
    h = 0.02 * 0.5
    lo, hi = GRID[interval][:, None], GRID[interval + 1][:, None]
    assert np.all((points >= lo - 1e-15) & (points <= hi + 1e-15))
    quartic = np.polynomial.Polynomial([0.3, -1.0, 2.0, 0.7, -1.5])
    np.testing.assert_allclose((weights * quartic(points)).sum(axis=1), quartic.deriv()(s), rtol=1e-9, atol=1e-9)
    forward = np.isclose(offsets[:, 4], 4 * h) & np.isclose(offsets[:, 1], h)
    backward = np.isclose(offsets[:, 4], -4 * h)
    central = ~forward & ~backward
    np.testing.assert_array_equal(forward, fraction < 2.5 * 0.02)
    np.testing.assert_array_equal(backward, fraction > 1.0 - 2.5 * 0.02)
    np.testing.assert_allclose(offsets[central], np.tile(np.array([-2, -1, 1, 2, 0]) * h, (central.sum(), 1)), atol=1e-15)
    np.testing.assert_allclose(weights[central, 4], 0.0, atol=0.0)
    np.testing.assert_array_equal(left, np.broadcast_to(((fraction > 0.0) & ~forward)[:, None], left.shape))
