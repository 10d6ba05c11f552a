"""Spring-law families (``physics.laws``) and the nonlinear_extension / rotation specs.

References: each form's closed force in the ``bipanto.physics.laws`` docstring
(the element law it maps to must reproduce it, and the coefficient derivative
must match central differences in ``c``); baseline equality against
``bipanto.modelspec.BaseSpec`` (the paper's Hookean model) must be exact at
coefficient 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.modelspec import BaseSpec
from bipanto.physics import NonlinearExtensionSpec, NonlinearRotationSpec
from bipanto.physics.laws import FORMS, LawError, ParametricLaw
from tests._helpers import assert_close

S = np.linspace(-0.6, 0.7, 27)
K = np.full(S.size, 3.0)
S0 = 0.4


def _law(form, c):
    return ParametricLaw(form, "c", S0).law(c)


def _closed_force(form, c, s):
    """The force of each form as written in the module docstring (not via the element laws)."""
    z = s / S0
    if form == "cubic":
        return 3.0 * s * (1 + c * z * z)
    if form == "quadratic":
        return 3.0 * s * (1 + c * z)
    if form == "exponential":
        a = c / S0
        return 3.0 * np.sinh(a * s) / a
    return 3.0 * s / np.sqrt(1 - c * z * z)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("c", [-0.08, 0.3, 3.0, -2.0])
def test_law_derivatives(form, c):
    s = S
    if form == "saturating" and c > 0:
        s = S * min(1.0, 0.9 * S0 / np.sqrt(c) / np.abs(S).max())  # within its locking strain
    law = _law(form, c)
    h = 1e-6
    psi, psi_s, psi_ss = law(s, K)
    assert_close(psi_s, _closed_force(form, c, s), rtol=1e-12, what="closed force")
    p_plus, ps_plus, _ = law(s + h, K)
    p_minus, ps_minus, _ = law(s - h, K)
    assert_close(psi_s, (p_plus - p_minus) / (2 * h), rtol=1e-6, what="psi_s")
    assert_close(psi_ss, (ps_plus - ps_minus) / (2 * h), rtol=1e-6, what="psi_ss")
    # d/dc of (psi, psi_s, psi_ss), across the c -> -c switch of the exponential's s_c
    d = ParametricLaw(form, "c", S0).derivative(c)(s, K)
    hc = 1e-6
    up, dn = _law(form, c + hc)(s, K), _law(form, c - hc)(s, K)
    for k in range(3):
        assert_close(d[k], (up[k] - dn[k]) / (2 * hc), rtol=1e-5, atol_frac=1e-6)


@pytest.mark.parametrize("form", FORMS)
def test_derivative_at_zero_coefficient(form):
    """At c = 0 (the Hookean law, where the screening differentiates) vs central differences."""
    d = ParametricLaw(form, "c", S0).derivative(0.0)(S, K)
    hc = 1e-5
    up, dn = _law(form, hc)(S, K), _law(form, -hc)(S, K)
    for k in range(3):
        assert_close(d[k], (up[k] - dn[k]) / (2 * hc), rtol=1e-5, atol_frac=1e-8)


def test_secant_meaning_and_zero_coefficient():
    for form in ("cubic", "quadratic"):
        _, f, _ = ParametricLaw(form, "c", 0.2).law(0.5)(np.array([0.2]), np.array([2.0]))
        np.testing.assert_allclose(f, 2.0 * 0.2 * 1.5)  # k s0 (1 + c)
    assert ParametricLaw("cubic", "c_e", 0.3).law(0.0) is None
    with pytest.raises(LawError):
        ParametricLaw("quartic", "c_e", 0.3)
    with pytest.raises(LawError, match="finite"):
        ParametricLaw("cubic", "c_e", 0.3).law(float("nan"))


U = np.array([10.0, 30.0, 50.0])


@pytest.fixture(scope="module")
def a1_base():
    return BaseSpec().simulate(preset("A1"), PAPER_PARAMS, U)


@pytest.mark.parametrize(
    "spec",
    [
        NonlinearExtensionSpec(),
        NonlinearRotationSpec(),
        NonlinearRotationSpec(hinges="pin", form="quadratic"),
    ],
)
def test_zero_coefficient_is_exactly_baseline(spec, a1_base):
    res = spec.simulate(preset("A1"), PAPER_PARAMS, U)  # extras default to 0
    assert np.array_equal(res.force, a1_base.force)
    assert np.array_equal(res.positions, a1_base.positions)


@pytest.mark.parametrize(
    "spec, name", [(NonlinearExtensionSpec(), "c_e"), (NonlinearRotationSpec(), "c_r")]
)
def test_stiffening_raises_and_softening_lowers_force(spec, name, a1_base):
    exp = preset("A1")
    stiff = spec.simulate(exp, {**PAPER_PARAMS, name: 2.0}, U, sensitivities=True)
    soft = spec.simulate(exp, {**PAPER_PARAMS, name: -0.02}, U)
    assert np.all(stiff.force > a1_base.force) and np.all(soft.force < a1_base.force)
    # the effect grows with stretch: relative change largest at the end
    rel = stiff.force / a1_base.force - 1
    assert rel[-1] > rel[0] > 0
    # analytic dF/dc against a forward difference
    h = 1e-4
    plus = spec.simulate(exp, {**PAPER_PARAMS, name: 2.0 + h}, U)
    np.testing.assert_allclose(
        stiff.force_sensitivity[name], (plus.force - stiff.force) / h, rtol=2e-3
    )
