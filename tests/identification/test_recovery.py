"""Both optimisers recover the generating β from synthetic records.

Data: noise-free or 25 mN-noise records at β = (12, 18, 30) on a dense jittered
grid (``_data.py``); fits start from the paper's start (20, 10, 50).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bipanto import PAPER_PARAMS
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import Parameters, fit
from bipanto.modelspec import BaseSpec

from ._data import TRUTH, rel_err, with_noise

BUNDLED = Path(__file__).resolve().parents[2] / "data" / "paper-synthetic"


def test_least_squares_recovers_noise_free_beta_to_1e4(clean_small) -> None:
    r = fit(clean_small, "least-squares")
    err = rel_err(r.values)
    assert max(err.values()) < 1e-4, err
    assert r.success and r.cost < 1e-4
    assert r.evaluations < 20  # Gauss–Newton-like convergence with the exact Jacobian


def test_nelder_mead_recovers_noise_free_beta_to_1e4(tiny) -> None:
    r = fit(tiny, "nelder-mead", tolerances={"xatol": 1e-6})
    err = rel_err(r.values)
    assert max(err.values()) < 1e-4, err
    assert r.success


def test_least_squares_with_load_cell_noise_within_2_percent(noisy_small) -> None:
    r = fit(noisy_small, "least-squares")
    err = rel_err(r.values)
    assert max(err.values()) < 0.02, err
    # the error is consistent with the reported standard errors (noise-based)
    for k in TRUTH:
        assert abs(r.values[k] - TRUTH[k]) < 5 * r.stderr[k], (k, r.stderr)
    assert 0.5 < r.residual_ratio < 2.0  # the misfit is the noise
    assert all(abs(v / 0.025 - 1) < 0.3 for v in r.noise_N.values()), r.noise_N


def test_nelder_mead_with_load_cell_noise_within_2_percent(tiny) -> None:
    noisy = with_noise(tiny, 0.025, 0.0, seed=11)
    r = fit(noisy, "nelder-mead")
    assert max(rel_err(r.values).values()) < 0.02, r.values


def test_fixed_parameters_and_bounds(clean_small) -> None:
    r = fit(
        clean_small,
        "least-squares",
        Parameters.for_spec(BaseSpec(), {"k_r2": 30.0}, fixed=("k_r2",)),
    )
    assert r.values["k_r2"] == 30.0 and r.varied == ["k_e", "k_r1"]
    assert max(rel_err(r.values).values()) < 1e-4
    b = fit(
        clean_small,
        "least-squares",
        Parameters.for_spec(BaseSpec(), {"k_e": 10.0}, bounds={"k_e": (1.0, 11.0)}),
    )
    assert b.values["k_e"] == pytest.approx(11.0, rel=1e-9)  # truth 12 is outside


@pytest.mark.slow
def test_bundled_paper_synthetic_recovers_paper_values_within_2_percent() -> None:
    r = fit(load_dataset(BUNDLED), "least-squares")  # from the paper's start (20, 10, 50)
    err = rel_err(r.values, PAPER_PARAMS)
    assert max(err.values()) < 0.02, err
    assert sorted(r.per_experiment) == ["A1", "A2", "A3", "B1", "B2"]
