"""Nonlinear spring laws and the nonlinear_extension / nonlinear_rotation specs.

References: the law definitions in ``bipanto.physics.laws`` (derivatives by
central differences); baseline equality against ``bipanto.modelspec.BaseSpec``
(the paper's Hookean model) must be exact at coefficient 0.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.modelspec import BaseSpec
from bipanto.physics import NonlinearExtensionSpec, NonlinearLaw, NonlinearRotationSpec
from bipanto.physics.laws import FORMS, LawError, NonlinearLawDerivative, ParametricLaw
from tests._helpers import assert_close

S = np.linspace(-0.6, 0.7, 27)
K = np.full(S.size, 3.0)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("c", [-0.08, 0.7, 3.0])
def test_law_derivatives(form, c):
    law = NonlinearLaw(form, c, 0.4)
    h = 1e-6
    psi, psi_s, psi_ss = law(S, K)
    p_plus, ps_plus, _ = law(S + h, K)
    p_minus, ps_minus, _ = law(S - h, K)
    assert_close(psi_s, (p_plus - p_minus) / (2 * h), rtol=1e-6, what="psi_s")
    assert_close(psi_ss, (ps_plus - ps_minus) / (2 * h), rtol=1e-6, what="psi_ss")
    # d/dc of (psi, psi_s, psi_ss)
    d = NonlinearLawDerivative(form, c, 0.4)(S, K)
    hc = 1e-6
    up, dn = NonlinearLaw(form, c + hc, 0.4)(S, K), NonlinearLaw(form, c - hc, 0.4)(S, K)
    for k in range(3):
        assert_close(d[k], (up[k] - dn[k]) / (2 * hc), rtol=1e-5, atol_frac=1e-6)


def test_secant_meaning_and_zero_coefficient():
    for form in ("cubic", "quadratic"):
        _, f, _ = NonlinearLaw(form, 0.5, 0.2)(np.array([0.2]), np.array([2.0]))
        np.testing.assert_allclose(f, 2.0 * 0.2 * 1.5)  # k s0 (1 + c)
    assert ParametricLaw("cubic", "c_e", 0.3).law(0.0) is None
    with pytest.raises(LawError):
        ParametricLaw("quartic", "c_e", 0.3)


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
