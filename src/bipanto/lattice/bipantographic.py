"""Generator of the bi-pantographic sheet (``docs/geometry.rst``).

Square cells of side ``a = √2 ε``; each cell holds four rhombi spanning the
half diagonals from its vertices to its centre. Local node numbering per cell:
vertices 0 (bottom-left), 1 (bottom-right), 2 (top-right), 3 (top-left),
centre 4, side nodes 5..12. Vertices are shared between neighbouring cells.
"""

from __future__ import annotations

import math

import numpy as np

from .network import NetworkError, SpringNetwork

#: extensional springs of one cell, local node pairs (16 per cell)
CELL_BARS = np.array(
    [[0, 5], [0, 6], [5, 4], [6, 4], [4, 7], [4, 8], [7, 1], [8, 1],
     [4, 9], [4, 10], [9, 2], [10, 2], [4, 11], [4, 12], [11, 3], [12, 3]]
)  # fmt: skip
#: pins (k_r1) of one cell, rest angle (-1)^l π/3 in this order
CELL_PINS = np.array(
    [[0, 6, 4], [0, 5, 4], [4, 7, 1], [4, 8, 1], [4, 9, 2], [4, 10, 2], [3, 12, 4], [3, 11, 4]]
)
#: fibre bending inside a cell (k_r2, rest angle 0)
CELL_BENDS = np.array([[5, 4, 9], [6, 4, 10], [12, 4, 8], [11, 4, 7]])

#: largest sheet built without an explicit override (memory guard: ~1.3 kB per cell
#: in the model and several times that in a factorisation)
MAX_CELLS = 1_000_000

# side nodes: (local id, rhombus start vertex, rhombus end vertex, +1 = left of start->end)
_SIDE_NODES = [
    (5, 0, 4, +1), (6, 0, 4, -1), (7, 4, 1, -1), (8, 4, 1, +1),
    (9, 4, 2, -1), (10, 4, 2, +1), (11, 3, 4, +1), (12, 3, 4, -1),
]  # fmt: skip


def bipantographic(
    rows: int, cols: int, eps: float = 17.0 / math.sqrt(2.0), beta: float = math.pi / 6.0
) -> SpringNetwork:
    """Build an ``rows × cols``-cell bi-pantographic sheet.

    Parameters
    ----------
    rows, cols
        Number of cells ``N`` (vertical) and ``M`` (horizontal), ≥ 1.
    eps
        Half cell diagonal ε, mm (cell side ``√2 ε``); default 17/√2.
    beta
        Angle of the rhombus bars to the half diagonal, rad, in (0, π/2);
        default π/6 (every bar then has rest length ε/√3).

    Returns
    -------
    SpringNetwork
        Bars labelled ``"bar"``; hinges ``"pin"`` (rest ±2β), ``"bend_cell"``
        and ``"bend_vertex"`` (rest 0). Node sets ``left``/``right`` (vertices of
        column 0 / M), ``bottom``/``top``, ``centre_left``/``centre_right`` (centre
        node of every cell in the first / last column), ``centres``; and
        ``vertex_ids[i, j]``. ``n_dof == 2[(N+1)(M+1) + 9NM]``.
    """
    for name, v in (("rows", rows), ("cols", cols)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise NetworkError(f"{name} must be an integer >= 1, got {v!r}")
    if rows * cols > MAX_CELLS:
        raise NetworkError(
            f"rows × cols = {rows * cols} cells exceeds MAX_CELLS = {MAX_CELLS} "
            f"(≈ {18 * MAX_CELLS / 1e6:.0f}M degrees of freedom); raise "
            "bipanto.lattice.bipantographic.MAX_CELLS if you really mean it"
        )
    if not (math.isfinite(eps) and eps > 0):
        raise NetworkError(f"eps must be a positive finite length in mm, got {eps!r}")
    if not (0.0 < beta < math.pi / 2):
        raise NetworkError(f"beta must lie in (0, π/2) rad, got {beta!r}")
    N, M = int(rows), int(cols)
    a = math.sqrt(2.0) * eps
    h = 0.5 * eps * math.tan(beta)
    nv = (N + 1) * (M + 1)
    vid = np.arange(nv).reshape(N + 1, M + 1)
    ii, jj = np.meshgrid(np.arange(N + 1), np.arange(M + 1), indexing="ij")
    Xv = np.stack([jj.ravel() * a, ii.ravel() * a], axis=1)

    # local -> global node map, (N*M, 13)
    ci, cj = np.meshgrid(np.arange(N), np.arange(M), indexing="ij")
    ci, cj = ci.ravel(), cj.ravel()
    nc = N * M
    local = np.empty((nc, 13), dtype=np.int64)
    local[:, 0] = vid[ci, cj]
    local[:, 1] = vid[ci, cj + 1]
    local[:, 2] = vid[ci + 1, cj + 1]
    local[:, 3] = vid[ci + 1, cj]
    local[:, 4:] = nv + 9 * np.arange(nc)[:, None] + np.arange(9)[None, :]

    Xc = np.empty((nc, 13, 2))
    Xc[:, :4] = Xv[local[:, :4]]
    Xc[:, 4] = Xc[:, 0] + 0.5 * a
    for s, p, q, side in _SIDE_NODES:
        d = Xc[:, q] - Xc[:, p]
        t = d / np.linalg.norm(d, axis=1)[:, None]
        n_left = np.stack([-t[:, 1], t[:, 0]], axis=1)
        Xc[:, s] = 0.5 * (Xc[:, p] + Xc[:, q]) + side * h * n_left
    X = np.empty((nv + 9 * nc, 2))
    X[:nv] = Xv
    X[nv:] = Xc[:, 4:].reshape(-1, 2)

    bars = local[:, CELL_BARS].reshape(-1, 2)
    # fibre direction class of each bar (0..3 by reference direction modulo π):
    # for β = π/6 the fibres run at 15°, 75°, 105° and 165°
    d = X[bars[:, 1]] - X[bars[:, 0]]
    ang = np.round(np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi), 9)
    _, layer = np.unique(ang, return_inverse=True)
    pins = local[:, CELL_PINS].reshape(-1, 3)
    bends = local[:, CELL_BENDS].reshape(-1, 3)
    vbends = _vertex_bends(X, bars, vid[1:N, 1:M].ravel())
    hinges = np.concatenate([pins, bends, vbends])
    hinge_family = np.array(
        ["pin"] * len(pins) + ["bend_cell"] * len(bends) + ["bend_vertex"] * len(vbends)
    )
    # rest angles: exact values where the geometry prescribes them
    phi0 = np.concatenate(
        [np.tile(2 * beta * (-1.0) ** np.arange(8), nc), np.zeros(len(bends) + len(vbends))]
    )
    centre = local[:, 4].reshape(N, M)
    sets = {
        "left": vid[:, 0],
        "right": vid[:, M],
        "bottom": vid[0, :],
        "top": vid[N, :],
        "centre_left": centre[:, 0],
        "centre_right": centre[:, M - 1],
        "centres": centre.ravel(),
        "vertices": vid.ravel(),
    }
    net = SpringNetwork(
        X=X,
        bars=bars,
        hinges=hinges,
        bar_family=np.full(len(bars), "bar"),
        hinge_family=hinge_family,
        node_sets=sets,
        vertex_ids=vid,
        phi0=phi0,
        bar_layer=layer,
        meta={"generator": "bipantographic", "rows": N, "cols": M, "eps": eps, "beta": beta},
    )
    return net


def _vertex_bends(X: np.ndarray, bars: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Fibre-bending triples across cells at the given vertices.

    Pairs every two bars incident to a vertex that are collinear (opposite
    directions) in the reference configuration; returns ``(side, vertex, side)``
    triples, four per interior vertex of the bi-pantographic sheet.
    """
    if len(vertices) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    # incident bars of each requested vertex, as (vertex, other node)
    is_v = np.zeros(X.shape[0], dtype=bool)
    is_v[vertices] = True
    ends = np.concatenate([bars, bars[:, ::-1]])
    ends = ends[is_v[ends[:, 0]]]
    order = np.lexsort((ends[:, 1], ends[:, 0]))
    ends = ends[order]
    d = X[ends[:, 1]] - X[ends[:, 0]]
    t = d / np.linalg.norm(d, axis=1)[:, None]
    # bars at one vertex are contiguous; all interior vertices have 8 of them
    starts = np.flatnonzero(np.r_[True, ends[1:, 0] != ends[:-1, 0]])
    counts = np.diff(np.r_[starts, len(ends)])
    out = []
    for c in np.unique(counts):
        # vectorised over all vertices with the same incidence count
        blk = starts[counts == c][:, None] + np.arange(c)[None, :]
        tb = t[blk]  # (nv, c, 2)
        dots = np.einsum("vai,vbi->vab", tb, tb)
        va, a, b = np.nonzero(np.triu(dots < -1.0 + 1e-9, 1))
        e = ends[blk[va, a]]
        f = ends[blk[va, b]]
        out.append(np.stack([e[:, 1], e[:, 0], f[:, 1]], axis=1))
    tri = np.concatenate(out)
    return tri[np.lexsort((tri[:, 0], tri[:, 1]))]
