"""Segment geometry behind contact: point–edge distances, intersections, broad phase.

Reference: the closed forms in ``bipanto.physics.geometry`` (envelope theorem
for the squared point–segment distance) are checked against central finite
differences (``tests/_helpers.py``: h = 1e-6, round-off ~1e-9 relative).
"""

from __future__ import annotations

import numpy as np

from bipanto.physics.geometry import (
    candidate_pairs,
    moved_apart_bound,
    point_edge_sq_distance,
    segment_distance,
    segments_intersect,
)
from tests._helpers import assert_close, fd_jacobian


def _split(x):
    return x[:2][None], x[2:4][None], x[4:6][None]


def test_point_edge_distance_values():
    p = np.array([[0.5, 2.0], [-3.0, 4.0], [2.0, -1.0]])
    a = np.zeros((3, 2))
    b = np.array([[1.0, 0.0]] * 3)
    D, _, _ = point_edge_sq_distance(p, a, b, 0)
    # inside: height²; beyond a: |p - a|²; beyond b: |p - b|²
    np.testing.assert_allclose(D, [4.0, 25.0, 2.0])


def test_point_edge_gradient_and_hessian_fd():
    rng = np.random.default_rng(3)
    # interior projections and both clamped regions
    for t_target in (0.3, -0.5, 1.7):
        for _ in range(5):
            a, b = rng.normal(size=(2, 2))
            n = np.array([-(b - a)[1], (b - a)[0]])
            p = a + t_target * (b - a) + rng.uniform(0.2, 1.0) * n
            x = np.concatenate([p, a, b])
            D, D_x, D_xx = point_edge_sq_distance(*_split(x))
            g = fd_jacobian(lambda y: point_edge_sq_distance(*_split(y), 0)[0], x)[0]
            H = fd_jacobian(lambda y: point_edge_sq_distance(*_split(y), 1)[1][0], x)
            assert_close(D_x[0], g, rtol=1e-6, what="D_x")
            assert_close(D_xx[0], H, rtol=1e-6, what="D_xx")
            np.testing.assert_allclose(D_xx[0], D_xx[0].T, atol=1e-12)


def test_segments_intersect_cases():
    a = np.array([[0.0, 0.0]] * 4)
    b = np.array([[2.0, 2.0]] * 4)
    c = np.array([[0.0, 2.0], [3.0, 0.0], [2.0, 2.0], [1.0, 1.0]])
    d = np.array([[2.0, 0.0], [3.0, 5.0], [4.0, 0.0], [3.0, 3.0]])
    # X crossing; disjoint; touching at an end point; collinear overlap
    np.testing.assert_array_equal(segments_intersect(a, b, c, d), [True, False, False, False])


def test_segment_distance_and_broad_phase_superset():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 30, size=(120, 2))
    bars = rng.integers(0, 120, size=(90, 2))
    bars = bars[bars[:, 0] != bars[:, 1]]
    bars[:, 1] = np.where(np.hypot(*(x[bars[:, 1]] - x[bars[:, 0]]).T) > 6, bars[:, 0], bars[:, 1])
    bars = bars[bars[:, 0] != bars[:, 1]]
    i, j = np.triu_indices(len(bars), 1)
    d = segment_distance(x, bars, i, j)
    reach = 1.5
    close = {(a, b) for a, b, v in zip(i, j, d) if v < reach}
    found = {tuple(p) for p in candidate_pairs(x, bars, reach).tolist()}
    assert close and close <= found  # every close pair is a candidate


def test_moved_apart_bound_bounds_every_distance_change():
    """Distances between bars change by at most the bound; a translation gives 0."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 30, size=(60, 2))
    bars = np.stack([np.arange(0, 60, 2), np.arange(1, 60, 2)], axis=1)
    i, j = np.triu_indices(len(bars), 1)
    assert moved_apart_bound(x + [4.0, -2.5], x) < 1e-12
    for scale in (0.01, 0.3, 3.0):
        y = x + [7.0, 1.0] + rng.normal(0, scale, x.shape)
        change = np.abs(segment_distance(y, bars, i, j) - segment_distance(x, bars, i, j))
        bound = moved_apart_bound(y, x)
        assert change.max() <= bound + 1e-12
        assert change.max() > 0.2 * bound  # and it is not vacuous
