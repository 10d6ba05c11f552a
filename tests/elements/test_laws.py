"""Constitutive laws ψ(s; k): derivatives vs finite differences and basic properties.

ψ_s is compared with a central FD of ψ and ψ_ss with a central FD of ψ_s (h = 1e-6,
rtol 1e-6), and each coefficient derivative (``law.derivative(name)``) with a central
FD of the law in that coefficient. Closed forms from the laws' docstrings are checked
at hand values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.elements import Exponential, Linear, Polynomial, Saturating
from tests._helpers import assert_close

LAWS = {
    "linear": Linear(),
    "poly_stiffening": Polynomial(c2=0.7, c3=2.0),
    "poly_softening": Polynomial(c2=-0.4, c3=-0.1),
    "exp_small": Exponential(s_c=0.05),
    "exp_large": Exponential(s_c=2.0),
    "sat_softening": Saturating(c3=-3.0),
    "sat_hardening": Saturating(c3=2.0),  # locks at |s| = 0.707, beyond the strains used
}


@pytest.fixture
def strains():
    return np.random.default_rng(5).uniform(-0.6, 0.6, size=50)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_derivatives_vs_fd(name, strains):
    law = LAWS[name]
    k = np.linspace(0.5, 20.0, strains.size)
    psi, psi_s, psi_ss = law(strains, k)
    h = 1e-6
    fd_s = (law(strains + h, k)[0] - law(strains - h, k)[0]) / (2 * h)
    fd_ss = (law(strains + h, k)[1] - law(strains - h, k)[1]) / (2 * h)
    assert_close(psi_s, fd_s, what=f"{name} psi_s")
    assert_close(psi_ss, fd_ss, what=f"{name} psi_ss")


@pytest.mark.parametrize("name", sorted(LAWS))
def test_zero_strain_and_linearity_in_k(name, strains):
    """ψ(0) = ψ_s(0) = 0, ψ_ss(0) = k (Hookean at small strain); ψ(s; c k) = c ψ(s; k)."""
    law = LAWS[name]
    psi, psi_s, psi_ss = law(np.zeros(3), np.array([1.0, 2.0, 5.0]))
    np.testing.assert_allclose(psi, 0.0, atol=1e-300)
    np.testing.assert_allclose(psi_s, 0.0, atol=1e-300)
    np.testing.assert_allclose(psi_ss, [1.0, 2.0, 5.0], rtol=1e-14)
    one = law(strains, np.ones_like(strains))
    three = law(strains, 3.0 * np.ones_like(strains))
    for a, b in zip(one, three):
        np.testing.assert_allclose(b, 3.0 * a, rtol=1e-14)


def test_linear_closed_form():
    psi, psi_s, psi_ss = Linear()(np.array([0.5]), np.array([4.0]))
    assert (psi[0], psi_s[0], psi_ss[0]) == pytest.approx((0.5, 2.0, 4.0))


def test_polynomial_closed_form():
    """ψ = k(s²/2 + c2 s³/3 + c3 s⁴/4): at s = 0.5, k = 2, c2 = 1, c3 = 4."""
    psi, psi_s, psi_ss = Polynomial(1.0, 4.0)(np.array([0.5]), np.array([2.0]))
    assert psi[0] == pytest.approx(2 * (0.125 + 0.125 / 3 + 0.0625))
    assert psi_s[0] == pytest.approx(2 * 0.5 * (1 + 0.5 + 1.0))  # force k s (1 + c2 s + c3 s²)
    assert psi_ss[0] == pytest.approx(2 * (1 + 1.0 + 3.0))


def test_exponential_closed_form_and_small_strain_limit():
    """ψ = k s_c² (cosh(s/s_c) - 1); for |s| << s_c it is Hookean to O((s/s_c)²)."""
    law = Exponential(s_c=0.2)
    psi, psi_s, psi_ss = law(np.array([0.2]), np.array([3.0]))
    assert psi[0] == pytest.approx(3 * 0.04 * (math.cosh(1.0) - 1))
    assert psi_s[0] == pytest.approx(3 * 0.2 * math.sinh(1.0))
    s = np.array([1e-3])
    lin = Linear()(s, np.array([3.0]))
    for a, b in zip(law(s, np.array([3.0])), lin):
        np.testing.assert_allclose(a, b, rtol=1e-4)


@pytest.mark.parametrize("s_c", [0.0, -1.0, float("nan")])
def test_exponential_rejects_bad_scale(s_c):
    with pytest.raises(ValueError, match="s_c must be > 0"):
        Exponential(s_c=s_c)


#: (law, coefficient name, rebuild with a new coefficient value)
COEFFICIENTS = {
    "poly_c2": (Polynomial(c2=0.7, c3=2.0), "c2", lambda v: Polynomial(c2=v, c3=2.0)),
    "poly_c3": (Polynomial(c2=0.7, c3=-0.4), "c3", lambda v: Polynomial(c2=0.7, c3=v)),
    "exp_rate": (Exponential(s_c=0.4), "rate", lambda v: Exponential(s_c=1.0 / v)),
    "exp_rate_small": (Exponential(s_c=500.0), "rate", lambda v: Exponential(s_c=1.0 / v)),
    "sat_c3_soft": (Saturating(c3=-3.0), "c3", lambda v: Saturating(c3=v)),
    "sat_c3_hard": (Saturating(c3=2.0), "c3", lambda v: Saturating(c3=v)),
}


def _coefficient(law, name):
    return 1.0 / law.s_c if name == "rate" else getattr(law, name)


@pytest.mark.parametrize("case", sorted(COEFFICIENTS))
def test_coefficient_derivatives_vs_fd(case, strains):
    """``law.derivative(name, scale)`` = scale × central FD in the coefficient."""
    law, name, rebuild = COEFFICIENTS[case]
    k = np.linspace(0.5, 20.0, strains.size)
    c = _coefficient(law, name)
    # relative step; at a small rate the law is nearly even in it (ψ ≈ ψ_lin + α rate²), so
    # a large step keeps round-off down at no truncation cost
    h = (0.1 if case == "exp_rate_small" else 1e-4) * abs(c)
    up, dn = rebuild(c + h)(strains, k), rebuild(c - h)(strains, k)
    got = law.derivative(name, scale=2.5)(strains, k)
    for i, what in enumerate(("psi", "psi_s", "psi_ss")):
        assert_close(got[i], 2.5 * (up[i] - dn[i]) / (2 * h), rtol=1e-5, what=f"{case} {what}")


def test_coefficient_derivatives_reject_unknown_names():
    for law in (Polynomial(), Exponential(1.0), Saturating()):
        with pytest.raises(ValueError, match="coefficient"):
            law.derivative("k")


def test_saturating_closed_form_limits():
    """ψ_s = k s / sqrt(1 - c3 s²): at s = 0.5, c3 = -3, k = 2; the softening force tends to
    k / sqrt(-c3) with a positive tangent; beyond the locking strain 1/sqrt(c3) values are NaN."""
    psi, psi_s, psi_ss = Saturating(-3.0)(np.array([0.5]), np.array([2.0]))
    r = math.sqrt(1 + 3 * 0.25)
    assert psi_s[0] == pytest.approx(2 * 0.5 / r)
    assert psi[0] == pytest.approx(2 * 0.25 / (1 + r))
    assert psi_ss[0] == pytest.approx(2 / r**3)
    big = np.array([1e3, 1e6])
    _, f, t = Saturating(-4.0)(big, np.ones(2))
    np.testing.assert_allclose(f, 0.5, rtol=1e-6)
    assert np.all(t > 0)
    out = Saturating(4.0)(np.array([0.6]), np.ones(1))
    assert all(np.isnan(v[0]) for v in out)
