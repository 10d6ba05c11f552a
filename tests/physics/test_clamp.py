"""Compliant clamp: machine displacement = specimen displacement + F / k_clamp.

Reference: springs in series. For a linear specimen of stiffness k_spec (small
u), the machine sees 1/k_total = 1/k_spec + 1/k_clamp, and
dF/dk_clamp = k_spec² u / (k_spec + k_clamp)². The clamp is eliminated
(``Translating``), so the reduced tangent is symmetric positive definite.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, NewtonOptions, preset
from bipanto.constraints import Fixed, Prescribed
from bipanto.experiments import Experiment
from bipanto.modelspec import BaseSpec
from bipanto.physics import ClampComplianceSpec, compliant_clamp
from bipanto.solver.newton import PathSolver

TIGHT = NewtonOptions(rtol=1e-10, atol=1e-11)  # saddle-point residual floor ≈ 1e-12 N


@pytest.mark.parametrize("name", ["B1", "A2", "A3"])
def test_series_spring_small_u(name):
    exp = preset(name)
    u = np.array([1e-3, 2e-3])
    base = BaseSpec().simulate(exp, PAPER_PARAMS, u, options=TIGHT)
    k_spec = base.force[0] / u[0]
    for k_clamp in (0.5 * k_spec, 3.0 * k_spec):
        res = ClampComplianceSpec().simulate(
            exp, {**PAPER_PARAMS, "k_clamp": k_clamp}, u, sensitivities=True, options=TIGHT
        )
        k_tot = 1.0 / (1.0 / k_spec + 1.0 / k_clamp)
        np.testing.assert_allclose(res.force, k_tot * u, rtol=1e-3)
        np.testing.assert_allclose(res.specimen_displacement, u - res.force / k_clamp, rtol=1e-9)
        np.testing.assert_allclose(
            res.force_sensitivity["k_clamp"], k_spec**2 * u / (k_spec + k_clamp) ** 2, rtol=2e-3
        )
        assert res.positions.shape[1] == exp.network.n_nodes


def test_stiff_clamp_tends_to_baseline():
    exp = preset("B1")
    u = np.array([10.0, 25.0, 40.0])
    base = BaseSpec().simulate(exp, PAPER_PARAMS, u)
    spec = ClampComplianceSpec()
    prev = None
    for k_clamp in (10.0, 1e3, 1e6):
        res = spec.simulate(exp, {**PAPER_PARAMS, "k_clamp": k_clamp}, u)
        err = np.abs(res.force / base.force - 1).max()
        assert np.all(res.force < base.force)  # compliance only ever softens
        assert prev is None or err < prev / 50
        prev = err
    assert prev < 1e-5
    rigid = spec.simulate(exp, {**PAPER_PARAMS, "k_clamp": float("inf")}, u)
    assert np.array_equal(rigid.force, base.force)


def test_specimen_lags_the_machine():
    exp = preset("A1")
    u = np.array([20.0, 40.0])
    res = ClampComplianceSpec().simulate(exp, {**PAPER_PARAMS, "k_clamp": 5.0}, u)
    v = res.specimen_displacement
    np.testing.assert_allclose(u - v, res.force / 5.0, rtol=1e-9)
    # the force is the baseline force at the specimen displacement
    base = BaseSpec().simulate(exp, PAPER_PARAMS, v)
    np.testing.assert_allclose(res.force, base.force, rtol=1e-6)


@pytest.mark.parametrize("name", ["A1", "A2", "A3"])
def test_clamp_is_eliminated_with_an_spd_tangent(name):
    """No multipliers; the reduced tangent at an equilibrium is symmetric positive definite."""
    spec = ClampComplianceSpec()
    params = {**PAPER_PARAMS, "k_clamp": 12.0}
    sim, model, setup = spec.prepare(preset(name), params)
    red = sim.reduction()
    assert red.n_multipliers == 0 and len(red.translating) == 1
    solver = PathSolver(model.with_params(params), red)
    ok, state, _, _, _ = solver.newton(red.z0(), np.zeros(0), 5.0)
    assert ok
    K = solver.reduced_tangent(state).toarray()
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
    np.linalg.cholesky(K)  # raises unless positive definite


def test_clamp_needs_one_drive():
    exp = preset("A1")
    net = exp.network
    mixed = Experiment(
        "mixed",
        net,
        (Fixed("left"), Prescribed("right", (1.0, 0.0)), Prescribed("centre_right", (0.0, 1.0))),
    )
    with pytest.raises(ValueError, match="2 different ways"):
        compliant_clamp(mixed)
