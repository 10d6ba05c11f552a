"""Residual tests: white noise passes, hidden ramps and steps are found with their onset.

References: Wald & Wolfowitz (1940) runs test, mean 2 n1 n2 / n + 1; lag-1
autocorrelation of white noise ≈ N(-1/n, 1/n); block means of white noise are
independent with variance σ²/w (so Σ w m² / σ² is χ² with one dof per block).
The noise level is estimated from a synthetic dense "recording" (smooth curve
plus noise) exactly as it would be from a real one.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.diagnosis import block_chi2, lag1_test, locate, onset, runs_test
from bipanto.identification.stats import estimate_noise

U = np.linspace(0.1, 50.0, 400)  # mm, a dense recording
SIGMA = 0.025  # N, the load cell's ±25 mN (model.md, Table 1 notes)


def _recording(rng, sigma=SIGMA):
    """A curve shaped like A1 (≈ 58 N at 50 mm) plus white noise, and its noise estimate."""
    clean = 0.0234 * U**2
    return clean, clean + rng.normal(0.0, sigma, U.size)


def test_noise_sigma_from_recording():
    est = [estimate_noise(U, _recording(np.random.default_rng(s))[1]) for s in range(20)]
    np.testing.assert_allclose(np.mean(est), SIGMA, rtol=0.05)
    # on a coarse record (every 8th sample) the curve's changing slope does not bias it
    coarse = [
        estimate_noise(U[::8], _recording(np.random.default_rng(s))[1][::8]) for s in range(20)
    ]
    np.testing.assert_allclose(np.mean(coarse), SIGMA, rtol=0.1)


def test_runs_and_lag1_known_cases():
    alt = np.tile([1.0, -1.0], 20)
    z, p = runs_test(alt)
    assert z > 5 and p > 0.99  # too many runs is not a mismatch
    z, p = runs_test(np.r_[np.ones(20), -np.ones(20)])  # 2 runs
    assert z < -5 and p < 1e-6
    assert runs_test(np.ones(30))[1] < 1e-8
    r1, p = lag1_test(np.sin(np.linspace(0, 3, 100)))
    assert r1 > 0.9 and p < 1e-10
    chi, dof, p = block_chi2(np.zeros(50), 1.0, 10)
    assert chi == 0.0 and dof == 10 and p == 1.0


def test_white_noise_false_alarm_rate():
    alarms = onsets = 0
    n = 300
    for seed in range(n):
        rng = np.random.default_rng(seed)
        clean, rec = _recording(rng)
        sigma = estimate_noise(U, rec)
        alarms += bool(locate("A1", U, rec - clean, sigma, alpha=0.01))
        onsets += onset(U, rec - clean, sigma) is not None
    # family-wise level 1 %: allow sampling scatter and the ±5 % error of sigma
    assert alarms / n < 0.04
    assert onsets / n < 0.02


@pytest.mark.parametrize("u0", [15.0, 30.0])
def test_hidden_ramp_found_with_onset(u0):
    hits = []
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        clean, rec = _recording(rng)
        # the model misses a force growing by 3 σ per 10 mm beyond u0 (contact-like)
        measured = rec + np.where(U > u0, 0.3 * SIGMA * (U - u0), 0.0)
        found = locate("A1", U, measured - clean, estimate_noise(U, measured))
        on = [m for m in found if m.signal.startswith("onset")]
        assert on, f"seed {seed}: no onset found"
        hits.append(on[0].from_mm)
        assert "ramp" in on[0].signal
    assert abs(np.median(hits) - u0) < 2.0 and max(abs(np.array(hits) - u0)) < 5.0


def test_hidden_step_found_with_onset():
    found = []
    for seed in range(10):
        rng = np.random.default_rng(200 + seed)
        clean, rec = _recording(rng)
        measured = rec + np.where(U >= 20.0, 0.8 * SIGMA, 0.0)  # below the noise per sample
        res = onset(U, measured - clean, SIGMA)
        assert res is not None
        u_on, kind, dchi = res
        assert kind == "step" and dchi > 50
        found.append(u_on)
    # change-point scatter for a 0.8 σ step: a few samples (0.125 mm each), heavy-tailed
    assert abs(np.median(found) - 20.0) < 0.5 and max(abs(np.array(found) - 20.0)) < 3.5


def test_locate_windows_point_at_the_mismatch():
    rng = np.random.default_rng(7)
    clean, rec = _recording(rng)
    measured = rec + np.where(U > 38.0, 0.5 * SIGMA * (U - 38.0), 0.0)
    found = locate("B1", U, measured - clean, SIGMA)
    windows = [m for m in found if m.signal.startswith("window")]
    assert windows and all(m.to_mm > 38.0 for m in windows)
    assert all(m.experiment == "B1" and m.p_value < 0.01 for m in found)
