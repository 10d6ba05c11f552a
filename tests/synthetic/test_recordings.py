"""Synthetic records: jittered sampling, reproducibility and the noise estimate."""

from __future__ import annotations

import numpy as np

from bipanto.identification import estimate_noise
from bipanto.synthetic import jittered_grid, synthesize
from tests.identification._data import TRUTH


def test_jittered_grid() -> None:
    u = jittered_grid(50.0, 240, 0.4, np.random.default_rng(0))
    assert u[0] == 0.0 and u[-1] == 50.0 and u.size == 240
    d = np.diff(u)
    assert np.all(d > 0) and d.std() > 0.1 * d.mean()
    # the cost's 20 points are not sample points
    assert np.min(np.abs(u[:, None] - 2.5 * np.arange(1, 20)[None, :])) > 0


def test_synthesize_is_seeded_and_noise_is_estimated() -> None:
    a = synthesize("X", "extension", 2, 2, TRUTH, 10.0, n_samples=200, noise_N=0.05, seed=5)
    b = synthesize("X", "extension", 2, 2, TRUTH, 10.0, n_samples=200, noise_N=0.05, seed=5)
    np.testing.assert_array_equal(a.force, b.force)
    assert a.provenance["synthetic"] is True and "sigma=0.05 N" in a.provenance["source"]
    assert abs(estimate_noise(a.displacement, a.force) / 0.05 - 1) < 0.2
    clean = synthesize("X", "extension", 2, 2, TRUTH, 10.0, n_samples=200, seed=5)
    assert estimate_noise(clean.displacement, clean.force) < 1e-3  # curvature only
    assert np.std(a.force - clean.force) > 0.03
