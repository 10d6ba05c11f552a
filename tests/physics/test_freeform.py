"""The free-form law (bipanto.physics.freeform): kernel derivatives, monotonicity, sensitivities."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.elements.laws import Linear
from bipanto.physics.freeform import FreeFormLaw, FreeFormSpec

LAW = FreeFormLaw(0.8, (0.3, 1.2, 0.5, 0.1))
S = np.linspace(-1.2, 1.2, 49)  # beyond x_max on both sides: the flat extrapolation too
H = 1e-6


def test_energy_force_tangent_match_finite_differences():
    k = 2.5
    psi, psi_s, psi_ss = LAW(S, k)
    pp, sp_, _ = LAW(S + H, k)
    pm, sm, _ = LAW(S - H, k)
    # central differences: O(H²) truncation, O(eps/H) round-off ~ 1e-10
    np.testing.assert_allclose(psi_s, (pp - pm) / (2 * H), atol=1e-8)
    np.testing.assert_allclose(psi_ss, (sp_ - sm) / (2 * H), atol=1e-8)
    assert np.all(psi >= 0) and np.allclose(psi, LAW(-S, k)[0])  # even energy


@pytest.mark.parametrize("i", range(4))
def test_coefficient_derivative_matches_finite_differences(i):
    d = np.array(LAW.delta)
    up, dn = d.copy(), d.copy()
    up[i] += H
    dn[i] -= H
    a, b = FreeFormLaw(0.8, tuple(up))(S, 1.7), FreeFormLaw(0.8, tuple(dn))(S, 1.7)
    for x, y, z in zip(a, b, LAW.derivative(i)(S, 1.7)):
        np.testing.assert_allclose(z, (x - y) / (2 * H), atol=1e-8)


def test_zero_coefficients_are_hookean_and_positive_ones_stiffen_monotonically():
    hooke = FreeFormLaw(0.5, (0.0, 0.0, 0.0))
    for x, y in zip(hooke(S, 3.0), Linear()(S, 3.0)):
        np.testing.assert_allclose(x, y, atol=1e-14)
    phi = LAW.stiffness(np.linspace(0, 1.5, 301))
    assert phi[0] == pytest.approx(1.0) and np.all(np.diff(phi) >= -1e-14)
    assert phi[-1] == pytest.approx(1.0 + sum(LAW.delta))


def test_model_sensitivities_match_finite_differences():
    spec = FreeFormSpec(springs="pins", x_max=0.8, intervals=3)
    u = np.linspace(2.0, 16.0, 4)
    p = {**PAPER_PARAMS, **dict(zip(spec.coefficients, LAW.delta))}
    res = spec.simulate(preset("A1"), p, u, sensitivities=True)
    for n in ("k_r1", spec.coefficients[1], spec.coefficients[3]):
        h = 1e-4 * p[n]
        a = spec.simulate(preset("A1"), {**p, n: p[n] + h}, u)
        b = spec.simulate(preset("A1"), {**p, n: p[n] - h}, u)
        dF = (a.force - b.force) / (2 * h)
        np.testing.assert_allclose(
            res.force_sensitivity[n], dF, rtol=1e-5, atol=1e-4 * abs(dF).max()
        )


def test_parametric_stiffness_of_an_accepted_form():
    from bipanto.physics import NonlinearPinsSpec
    from bipanto.physics.freeform import parametric_stiffness

    s = np.linspace(-0.8, 0.8, 9)
    p = {**PAPER_PARAMS, "c_r1": 0.4}
    got = parametric_stiffness(NonlinearPinsSpec(), preset("A1"), p, "pin", s)
    # cubic form: psi_s = k s (1 + c (s/s0)²), s0 = 0.5 rad, so psi_ss = k (1 + 3 c (s/s0)²)
    np.testing.assert_allclose(got, PAPER_PARAMS["k_r1"] * (1 + 3 * 0.4 * (s / 0.5) ** 2))
    hooke = parametric_stiffness(NonlinearPinsSpec(), preset("A1"), p, "bar", s)
    np.testing.assert_allclose(hooke, PAPER_PARAMS["k_e"])
