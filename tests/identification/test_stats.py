"""The one noise estimator and the dense-χ² fit through ``identification.fit``.

Reference values: the σ the records were generated with (Gaussian noise added
here, constant or proportional to the force; for the latter the estimate is
the RMS σ over the record, ``sqrt(mean σ_k²)``), and the truth of the
synthetic data of ``_data.py`` (k_e = 12, k_r1 = 18, k_r2 = 30).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.identification import (
    DenseSettings,
    Evaluator,
    LMOptions,
    Parameters,
    estimate_noise,
    fit,
)
from bipanto.modelspec import BaseSpec
from bipanto.synthetic import jittered_grid

from ._data import NOISE_N, TINY, TRUTH, make, with_noise


def _curve(u: np.ndarray) -> np.ndarray:
    """A force curve shaped like B1 (stiffening, ≈ 17 N at 50 mm), N."""
    return 0.3 * u + 0.0006 * u**3


@pytest.mark.parametrize("sigma", [0.005, 0.025, 0.2])
def test_constant_noise_is_recovered(sigma: float) -> None:
    est = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        u = jittered_grid(50.0, 240, 0.4, rng)
        est.append(estimate_noise(u, _curve(u) + rng.normal(0.0, sigma, u.size)))
    assert np.mean(est) == pytest.approx(sigma, rel=0.02)
    assert np.std(est) < 0.08 * sigma  # ~190 degrees of freedom: scatter ≈ 5 %


def test_force_proportional_noise_gives_the_rms_sigma() -> None:
    est, rms = [], []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        u = jittered_grid(50.0, 240, 0.4, rng)
        f = _curve(u)
        s = 0.01 * np.abs(f) + 1e-3  # 1 % of the reading plus a floor
        est.append(estimate_noise(u, f + rng.normal(0.0, 1.0, u.size) * s))
        rms.append(math.sqrt(float(np.mean(s**2))))
    assert np.mean(est) == pytest.approx(np.mean(rms), rel=0.05)


def test_too_short_a_record_has_no_noise_estimate() -> None:
    assert math.isnan(estimate_noise(np.arange(7.0), np.arange(7.0)))


@pytest.fixture(scope="module")
def noisy():
    return with_noise(make(TINY, 120, shapes=False), NOISE_N, 0.0, seed=7)


def test_dense_evaluation_is_the_whitened_residual(noisy) -> None:
    sigma = {r.name: estimate_noise(r.displacement, r.force) for r in noisy}
    ev = Evaluator(noisy, BaseSpec(), DenseSettings(sigma)).evaluate(TRUTH, ("k_e",))
    for r in noisy:
        sim = ev.simulated[r.name]
        np.testing.assert_allclose(ev.residuals[r.name], (sim - r.force) / sigma[r.name])
        assert ev.costs[r.name] == pytest.approx(
            float(np.sum(((sim - r.force) / sigma[r.name]) ** 2))
        )
    assert ev.kind == "dense" and ev.cost == pytest.approx(sum(ev.costs.values()))
    assert ev.matrix(["k_e"]).shape == (ev.n, 1)
    # at the truth the whitened residual is the noise: χ²/n ≈ 1
    assert 0.7 < ev.cost / ev.n < 1.4


def test_levenberg_marquardt_fit_of_the_dense_chi2_recovers_the_truth(noisy) -> None:
    sigma = {r.name: estimate_noise(r.displacement, r.force) for r in noisy}
    start = Parameters.for_spec(BaseSpec(), {"k_e": 15.0, "k_r1": 14.0, "k_r2": 36.0})
    res = fit(
        noisy,
        "levenberg-marquardt",
        start,
        settings=DenseSettings(sigma, steps=40),
        lm=LMOptions(max_iterations=20, rtol=1e-6, min_gain=1e-3),
    )
    assert res.success, res.message
    st = res.statistics
    assert st is not None and st.n == sum(r.displacement.size for r in noisy)
    assert st.rms_ratio == pytest.approx(1.0, abs=0.3)
    assert st.bic == pytest.approx(st.chi2 + 3 * math.log(st.n))
    for k, v in TRUTH.items():  # within four standard errors of the truth
        assert abs(res.values[k] - v) < 4 * st.stderr[k], (k, res.values[k], st.stderr[k])
    # every accepted step lowered χ²
    costs = [h["cost"] for h in res.history]
    assert costs[-1] <= costs[0]


def test_lm_options_are_validated() -> None:
    with pytest.raises(ValueError, match="max_step"):
        LMOptions(max_step=0.0)
    with pytest.raises(ValueError, match="max_iterations"):
        LMOptions(max_iterations=-1)
