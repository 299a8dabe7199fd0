"""planning/rest_map.py: s(xi) on a rest-to-rest piece against the module docstring's formulas.

Expected values are written here from the docstring's definition, independently of the code's
branches: p(t) = 6t^2 - 8t^3 + 3t^4 as a NumPy polynomial (its derivatives by ``Polynomial.deriv``),
R'(z) = p(z/lam) / (1 - 0.8 lam) on the head, 1 / (1 - 0.8 lam) on the plateau and p((1 - z)/lam) /
(1 - 0.8 lam) on the tail, R by SciPy's quadrature of that R', R'' and R''' by the chain rule,
and the docstring's R'''(0) = 12 / (lam^2 (1 - 0.8 lam)).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.integrate import quad

from toppra_contact.planning.rest_map import RAMP_FRACTION, RestMap, _p, _p_integral

P = Polynomial([0.0, 0.0, 6.0, -8.0, 3.0])


def _r_prime(z: float, lam: float, order: int = 0) -> float:
    """The docstring's R'(z) (order 0) and its derivatives d^order/dz^order (1, 2), by the chain rule on P."""
    k = 1.0 / (1.0 - 0.8 * lam)
    if z < lam:
        return k * P.deriv(order)(z / lam) / lam**order if order else k * P(z / lam)
    if z > 1.0 - lam:
        t = (1.0 - z) / lam
        return k * (-1.0 / lam) ** order * P.deriv(order)(t) if order else k * P(t)
    return k if order == 0 else 0.0


def test_p_and_its_derivatives_are_the_docstrings_quartic() -> None:
    """_p(t, 0 ... 3) is p, p', p'', p''' and _p_integral the integral of p from 0, at points in [0, 1] and beyond."""
    t = np.array([0.0, 0.1, 0.37, 0.5, 0.9, 1.0, 1.3])
    for order in range(4):
        np.testing.assert_allclose(_p(t, order), P.deriv(order)(t) if order else P(t), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(_p_integral(t), P.integ()(t), rtol=1e-13, atol=1e-13)
    assert P(1.0) == 1.0 and P.deriv(1)(1.0) == 0.0 and P.deriv(2)(1.0) == 0.0  # C^3 at the ramps' ends


@pytest.mark.parametrize("lam", [RAMP_FRACTION, 0.2, 0.5])
def test_derivatives_are_the_docstrings_map(lam: float) -> None:
    """s, s', s'', s''' on [s_a, s_b] = [0.4, 2.9] (length 2.5): s' = R'(z), s'' = R''(z) / L, s''' = R'''(z) / L^2,
    s - s_a = L times the quadrature of R'; the ends fixed (s(s_a) = s_a, s(s_b) = s_b)."""
    s_a, s_b = 0.4, 2.9
    L = s_b - s_a
    m = RestMap(s_a, s_b, lam)
    z = np.array([0.0, 0.05, 0.5 * lam, 0.999 * lam, 1.001 * lam, 0.5, 0.999 * (1 - lam), 1.001 * (1 - lam), 0.97, 1.0])
    z = z[(z >= 0.0) & (z <= 1.0)]
    s, d1, d2, d3 = m.derivatives(s_a + L * z)
    pieces = [0.0, lam, 1.0 - lam, 1.0]
    for k, zk in enumerate(z):
        integral = sum(quad(_r_prime, lo, min(hi, zk), args=(lam,), epsabs=1e-14, epsrel=1e-13)[0]
                       for lo, hi in zip(pieces[:-1], pieces[1:]) if lo < zk)
        assert s[k] == pytest.approx(s_a + L * integral, rel=1e-12, abs=1e-12)
        assert d1[k] == pytest.approx(_r_prime(zk, lam), rel=1e-12, abs=1e-12)
        assert d2[k] == pytest.approx(_r_prime(zk, lam, 1) / L, rel=1e-12, abs=1e-12)
        assert d3[k] == pytest.approx(_r_prime(zk, lam, 2) / L**2, rel=1e-12, abs=1e-12)
    assert s[0] == s_a and s[-1] == pytest.approx(s_b, rel=1e-15)
    # rest to third order at both ends, and the docstring's R'''(0) = R'''(1)
    assert d1[0] == d2[0] == 0.0 and d1[-1] == 0.0 and d2[-1] == pytest.approx(0.0, abs=1e-15)
    expected = 12.0 / (lam**2 * (1.0 - 0.8 * lam)) / L**2
    assert d3[0] == pytest.approx(expected, rel=1e-12) and d3[-1] == pytest.approx(expected, rel=1e-12)


def test_derivatives_agree_with_finite_differences_on_the_plateau_and_the_ramps() -> None:
    """s' and s'' are the central differences of s and s' (step 1e-6 of a piece of length 3): a check of the
    three derivatives together, not of each formula."""
    m = RestMap(-1.0, 2.0)
    xi = np.array([-0.9, -0.3, 0.5, 1.4, 1.95])
    h = 1e-6
    s, d1, d2, _ = m.derivatives(xi)
    sp, d1p, d2p, _ = m.derivatives(xi + h)
    sm, d1m, d2m, _ = m.derivatives(xi - h)
    np.testing.assert_allclose(d1, (sp - sm) / (2 * h), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(d2, (d1p - d1m) / (2 * h), rtol=1e-6, atol=1e-7)


def test_the_ramps_end_at_the_joints() -> None:
    """joints: s_a + L lam and s_b - L lam; s' is 1 / (1 - 0.8 lam) between them."""
    m = RestMap(1.0, 5.0, 0.25)
    np.testing.assert_allclose(m.joints, [2.0, 4.0], rtol=1e-15)
    assert m.length == 4.0
    _, d1, d2, d3 = m.derivatives(np.array([2.0, 3.0, 4.0]))
    np.testing.assert_allclose(d1, 1.0 / (1.0 - 0.2), rtol=1e-14)
    np.testing.assert_allclose(d2, 0.0, atol=1e-14)
    assert d3[1] == 0.0


def test_inverse_undoes_the_map() -> None:
    """xi(s(xi)) = xi, to 1e-12 inside and to 1e-5 at the ends, where s - s_a ~ (xi - s_a)^3 resolves xi only to
    about the cube root of a double's rounding; s outside the piece is clamped."""
    m = RestMap(0.5, 3.5)
    xi = np.concatenate([[0.5, 0.5 + 1e-3, 0.6], np.linspace(0.7, 3.3, 9), [3.4, 3.5 - 1e-3, 3.5]])
    s = m.derivatives(xi)[0]
    np.testing.assert_allclose(m.inverse(s), xi, rtol=0.0, atol=1e-5)
    inner = (xi > 0.7) & (xi < 3.3)
    np.testing.assert_allclose(m.inverse(s[inner]), xi[inner], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(m.inverse(np.array([0.0, 0.5, 3.5, 4.0])), [0.5, 0.5, 3.5, 3.5], atol=1e-5)
    assert m.inverse(np.array(2.0)).shape == ()
