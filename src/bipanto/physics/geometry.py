"""Segment geometry for contact: point–edge distances with exact derivatives, broad phase.

Kinematics only (no energy): the squared distance ``D`` between a point ``p``
and a segment ``[a, b]``, its gradient and Hessian with respect to the six
coordinates ``(p, a, b)``, proper segment intersection tests and a spatial
broad phase. Everything is vectorised over pairs on the first axis; local
coordinates are ordered ``(p_x, p_y, a_x, a_y, b_x, b_y)``.

With ``e = b - a``, ``L² = e·e`` and the closest-point parameter
``t = clamp((p - a)·e / L², 0, 1)``, the residual vector is
``r = p - a - t e = Σ_j w_j x_j`` with node weights ``w = (1, t - 1, -t)``.
Then ``D = r·r`` and (envelope theorem, ``r·e = 0`` inside the segment)::

    D_x = 2 w ⊗ r
    D_xx = 2 (w wᵀ) ⊗ I  -  2 L² T Tᵀ       (0 < t < 1)
    D_xx = 2 (w wᵀ) ⊗ I                      (t clamped: point–point)

with ``T_j = ∂t/∂x_j = (w_j e + c_j r) / L²`` and ``c = (0, -1, 1)``. ``D`` is
C¹ across the segment ends; its Hessian jumps there (as in IPC).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def point_edge_sq_distance(
    p: np.ndarray, a: np.ndarray, b: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Squared point–segment distance with gradient and Hessian.

    Parameters
    ----------
    p, a, b
        Point and segment end positions, each ``(k, 2)``, mm.
    order
        0: distance only; 1: with gradient; 2: with Hessian.

    Returns
    -------
    D : (k,) mm²
    D_x : (k, 6) mm, or None for ``order < 1``
    D_xx : (k, 6, 6) dimensionless, or None for ``order < 2``
    """
    e = b - a
    L2 = np.einsum("ij,ij->i", e, e)
    t_raw = np.einsum("ij,ij->i", p - a, e) / L2
    t = np.clip(t_raw, 0.0, 1.0)
    r = p - a - t[:, None] * e
    D = np.einsum("ij,ij->i", r, r)
    if order < 1:
        return D, None, None
    w = np.stack([np.ones_like(t), t - 1.0, -t], axis=1)  # (k, 3)
    D_x = 2.0 * (w[:, :, None] * r[:, None, :]).reshape(-1, 6)
    if order < 2:
        return D, D_x, None
    k = p.shape[0]
    ww = w[:, :, None] * w[:, None, :]  # (k, 3, 3)
    H = 2.0 * np.einsum("kij,ab->kiajb", ww, np.eye(2)).reshape(k, 6, 6)
    inside = (t_raw > 0.0) & (t_raw < 1.0)
    if inside.any():
        c = np.array([0.0, -1.0, 1.0])
        wi, ei, ri, L2i = w[inside], e[inside], r[inside], L2[inside]
        T = (wi[:, :, None] * ei[:, None, :] + c[None, :, None] * ri[:, None, :]) / L2i[
            :, None, None
        ]
        T = T.reshape(-1, 6)
        H[inside] -= 2.0 * L2i[:, None, None] * T[:, :, None] * T[:, None, :]
    return D, D_x, H


def segment_distance(x: np.ndarray, bars: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Minimum distance between bars ``i`` and ``j`` (0 where they intersect).

    Parameters
    ----------
    x
        Node positions ``(n_nodes, 2)``, mm.
    bars
        Bar node ids ``(m, 2)``.
    i, j
        Bar indices of the pairs, ``(k,)`` each.

    Returns
    -------
    numpy.ndarray
        Distances ``(k,)``, mm.
    """
    a, b = x[bars[i, 0]], x[bars[i, 1]]
    c, d = x[bars[j, 0]], x[bars[j, 1]]
    D = np.minimum.reduce(
        [
            point_edge_sq_distance(a, c, d, 0)[0],
            point_edge_sq_distance(b, c, d, 0)[0],
            point_edge_sq_distance(c, a, b, 0)[0],
            point_edge_sq_distance(d, a, b, 0)[0],
        ]
    )
    dist = np.sqrt(D)
    dist[segments_intersect(a, b, c, d)] = 0.0
    return dist


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of triangles ``(a, b, c)``, ``(k,)`` mm²."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def segments_intersect(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Proper intersection of segments ``[a, b]`` and ``[c, d]`` (crossing interiors).

    Touching at an end point or collinear overlap is not a crossing.

    Parameters
    ----------
    a, b, c, d
        End positions, each ``(k, 2)``, mm.

    Returns
    -------
    numpy.ndarray
        Boolean ``(k,)``.
    """
    o1, o2 = _orient(a, b, c), _orient(a, b, d)
    o3, o4 = _orient(c, d, a), _orient(c, d, b)
    return (o1 * o2 < 0.0) & (o3 * o4 < 0.0)


def candidate_pairs(x: np.ndarray, bars: np.ndarray, reach: float) -> np.ndarray:
    """Bar pairs that may be closer than ``reach`` (broad phase).

    Two bars with midpoints ``m_i, m_j`` and half lengths ``h_i, h_j`` are at
    least ``|m_i - m_j| - h_i - h_j`` apart, so every pair closer than
    ``reach`` has midpoints within ``2 max(h) + reach`` (k-d tree query); the
    candidates are then pruned to those whose bounding boxes, grown by
    ``reach``, overlap.

    Parameters
    ----------
    x
        Node positions ``(n_nodes, 2)``, mm.
    bars
        Bar node ids ``(m, 2)``.
    reach
        Distance of interest, mm (≥ 0).

    Returns
    -------
    numpy.ndarray
        Pairs ``(k, 2)`` of bar indices with ``i < j``; superset of the pairs
        closer than ``reach``.
    """
    xa, xb = x[bars[:, 0]], x[bars[:, 1]]
    mid = 0.5 * (xa + xb)
    half = 0.5 * np.hypot(*(xb - xa).T)
    if len(bars) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    tree = cKDTree(mid)
    pairs = tree.query_pairs(2.0 * half.max() + reach, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(pairs.astype(np.int64), axis=1)
    # exact prune of the k-d tree's superset: the boxes grown by reach overlap
    return pairs[box_gaps(x, bars, pairs) <= reach]


def box_gaps(x: np.ndarray, bars: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Gaps ``(k,)``, mm, between the bars' axis-aligned bounding boxes (≤ 0: they overlap).

    The larger per-axis separation of the two boxes; a lower bound of the bars'
    distance, so bars closer than ``reach`` have ``gap < reach``.

    Parameters
    ----------
    x
        Node positions ``(n_nodes, 2)``, mm.
    bars
        Bar node ids ``(m, 2)``.
    pairs
        Bar index pairs ``(k, 2)``.
    """
    xa, xb = x[bars[:, 0]], x[bars[:, 1]]
    lo, hi = np.minimum(xa, xb), np.maximum(xa, xb)
    i, j = pairs[:, 0], pairs[:, 1]
    return np.maximum(lo[i] - hi[j], lo[j] - hi[i]).max(axis=1, initial=-np.inf)


def moved_apart_bound(x: np.ndarray, x_ref: np.ndarray) -> float:
    """Bound, mm, on how much any distance between two bars changed from ``x_ref`` to ``x``.

    Every point of a bar moves by a convex combination of its end nodes'
    displacements ``u_i``, and distances do not change under a common
    translation ``c``; so each distance changed by at most ``2 max_i |u_i - c|``
    (here ``c`` is the mean displacement). So did each :func:`box_gaps` entry:
    a box edge moves by at most ``max_i |u_i - c|``.

    Parameters
    ----------
    x, x_ref
        Node positions ``(n_nodes, 2)``, mm.
    """
    u = x - x_ref
    u -= u.mean(axis=0)
    return 2.0 * float(np.sqrt(np.max(np.einsum("ij,ij->i", u, u))))
