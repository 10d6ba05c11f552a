"""The cost function is exactly eq. 19–20 of Harsch et al. (2022), section 3.1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.experiments.recordings import Recording, Shapes
from bipanto.identification.cost import (
    CostSettings,
    experiment_cost,
    experiment_residuals,
    make_target,
    residual_vector,
    total_cost,
)


def _linear(name: str, slope: float, u_max: float, n: int = 37) -> Recording:
    rng = np.random.default_rng(3)
    u = np.sort(np.r_[0.0, rng.uniform(0, u_max, n - 2), u_max])
    return Recording(name, "extension", 2, 2, 12.0, u, slope * u)


def test_cost_points_record_interpolation_and_fmax() -> None:
    rec = _linear("L", 3.0, 10.0)
    t = make_target(rec)
    np.testing.assert_allclose(t.u, 0.5 * np.arange(1, 21))  # u_max/20 ... u_max (paper)
    np.testing.assert_allclose(t.measured, 3.0 * t.u, rtol=1e-12)  # linear record: exact
    assert t.f_max == 30.0
    np.testing.assert_array_equal(t.path, t.u)  # no shapes, one step per equilibrium
    np.testing.assert_array_equal(t.force_index, np.arange(20))


def test_eq19_eq20_by_hand() -> None:
    a, b = make_target(_linear("A", 3.0, 10.0)), make_target(_linear("B", 1.0, 40.0))
    # simulated: A 10 % too stiff, B 0.5 N too high everywhere
    da = experiment_residuals(a, 3.3 * a.u, None)
    db = experiment_residuals(b, 1.0 * b.u + 0.5, None)
    np.testing.assert_allclose(da, 0.3 * a.u / 30.0)  # δ = (f − f̄)/f̄_max
    np.testing.assert_allclose(db, np.full(20, 0.5 / 40.0))
    s2 = np.sum((0.3 * a.u / 30.0) ** 2) + 20 * (0.5 / 40.0) ** 2
    K = 0.5 * math.sqrt(s2 / 2)  # K = ½ sqrt(Σ_i Σ_j δ_ij² / N), N = 2
    assert total_cost([da, db]) == pytest.approx(K, rel=1e-14)
    assert np.linalg.norm(residual_vector([da, db])) == pytest.approx(K, rel=1e-14)
    assert experiment_cost(db) == pytest.approx(0.5 * math.sqrt(20) * 0.5 / 40.0)
    assert total_cost([da, np.r_[db[:-1], np.nan]]) == math.inf  # failed path


def test_interpolation_variance_factor() -> None:
    rec = Recording(
        "V", "extension", 2, 2, 12.0, np.array([0.0, 10.0, 20.0]), np.array([0.0, 1.0, 2.0])
    )
    t = make_target(rec, CostSettings(n_points=4))  # u = 5, 10, 15, 20
    np.testing.assert_allclose(t.interp_var, [0.5, 1.0, 0.5, 1.0])


def test_substeps_and_shape_points_enter_the_path() -> None:
    rec = _linear("L", 3.0, 10.0)
    t = make_target(rec, CostSettings(substeps=2))
    np.testing.assert_allclose(t.path, 0.25 * np.arange(1, 41))
    np.testing.assert_allclose(t.path[t.force_index], t.u)
    sh = Shapes(
        np.array([0.0, 1.3, 10.0]),
        np.array([0, 1, 2]),
        np.array([0, 1, 2]),
        np.array([[0.0, 0.0], [17.0, 17.0], [44.0, 34.0]]),
    )
    rec2 = Recording("L", "extension", 2, 2, 12.0, rec.displacement, rec.force, shapes=sh)
    t2 = make_target(rec2, CostSettings(shape_weight=4.0))
    assert t2.path.size == 21  # 20 cost points + 1.3 mm (10 mm coincides, 0 mm dropped)
    np.testing.assert_allclose(t2.path[t2.force_index], t2.u)
    np.testing.assert_allclose(t2.path[t2.shape_index], [1.3, 10.0])
    assert t2.n_residuals == 20 + 4
    net = rec2.experiment().network
    assert t2.shape_nodes.tolist() == [net.vertex(1, 1), net.vertex(2, 2)]
    sim_xy = t2.shape_xy + t2.shape_origin + np.array([[0.1, 0.0], [0.0, -0.2]])
    d = experiment_residuals(t2, 3.0 * t2.path, sim_xy)
    np.testing.assert_allclose(d[:20], 0.0, atol=1e-15)
    # ρ = sqrt(w) (x − x̄) / u_max with w = 4, u_max = 10
    np.testing.assert_allclose(d[20:], 2.0 * np.array([0.1, 0.0, 0.0, -0.2]) / 10.0)


def test_settings_validation() -> None:
    for bad in (
        {"n_points": 0},
        {"substeps": 0},
        {"shape_weight": -1.0},
        {"fd_step": 0.5},
        {"fd_scheme": "backward"},
    ):
        with pytest.raises(ValueError):
            CostSettings(**bad)
    assert CostSettings(shape_weight={"A1": 2.0}).weight("A1") == 2.0
    assert CostSettings(shape_weight={"A1": 2.0}).weight("B1") == 0.0
