"""Other networks: a plain pantographic sheet and a straight chain.

They show that :class:`SpringNetwork` is general, and give hand-checkable
cases for the tests.
"""

from __future__ import annotations

import numpy as np

from .network import NetworkError, SpringNetwork


def pantographic(rows: int, cols: int, spacing: float = 1.0) -> SpringNetwork:
    """A plain pantographic sheet: two orthogonal fibre families at ±45°.

    Nodes sit on the ``(rows+1) × (cols+1)`` grid of fibre crossings (pivots),
    rotated by 45°; bars join neighbours along each fibre (family ``"bar"``);
    ``"bend"`` hinges keep each fibre straight (rest 0); ``"pin"`` hinges at
    every interior pivot couple the two fibres (rest angle from the geometry).

    Parameters
    ----------
    rows, cols
        Number of fibre segments along each family, ≥ 1.
    spacing
        Distance between neighbouring pivots along a fibre, mm.
    """
    for name, v in (("rows", rows), ("cols", cols)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise NetworkError(f"{name} must be an integer >= 1, got {v!r}")
    if not spacing > 0:
        raise NetworkError(f"spacing must be > 0 mm, got {spacing!r}")
    a, b = np.meshgrid(np.arange(rows + 1), np.arange(cols + 1), indexing="ij")
    ids = np.arange((rows + 1) * (cols + 1)).reshape(rows + 1, cols + 1)
    s = spacing / np.sqrt(2.0)
    X = np.stack([(a + b).ravel() * s, (b - a).ravel() * s], axis=1)
    bars = np.concatenate(
        [
            np.stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()], 1),
            np.stack([ids[:-1, :].ravel(), ids[1:, :].ravel()], 1),
        ]
    )
    bends = np.concatenate(
        [
            np.stack([ids[:, :-2].ravel(), ids[:, 1:-1].ravel(), ids[:, 2:].ravel()], 1),
            np.stack([ids[:-2, :].ravel(), ids[1:-1, :].ravel(), ids[2:, :].ravel()], 1),
        ]
    )
    # pivot spring at every node with a neighbour along both fibres:
    # (previous node along fibre 2, node, next node along fibre 1), a right-angle turn
    ii, jj = np.meshgrid(np.arange(1, rows + 1), np.arange(0, cols), indexing="ij")
    pins = np.stack([ids[ii - 1, jj].ravel(), ids[ii, jj].ravel(), ids[ii, jj + 1].ravel()], 1)
    hinges = np.concatenate([bends, pins])
    fam = np.array(["bend"] * len(bends) + ["pin"] * len(pins))
    # fibre family per bar: 0 along (1, 1) (first block of bars), 1 along (1, -1)
    layer = np.r_[np.zeros((rows + 1) * cols, int), np.ones(rows * (cols + 1), int)]
    return SpringNetwork(
        X=X,
        bars=bars,
        hinges=hinges,
        bar_family=np.full(len(bars), "bar"),
        hinge_family=fam,
        vertex_ids=ids,
        bar_layer=layer,
        node_sets={"left": ids[:, 0], "right": ids[:, -1], "all": ids.ravel()},
        meta={"generator": "pantographic", "rows": rows, "cols": cols, "spacing": spacing},
    )


def chain(n: int, length: float = 1.0, angle: float = 0.0) -> SpringNetwork:
    """A straight chain of ``n`` bars with a bending hinge at every interior node.

    Node sets ``first`` and ``last`` hold the end nodes; ``"bar"`` and
    ``"bend"`` families.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise NetworkError(f"n must be an integer >= 1, got {n!r}")
    t = np.arange(n + 1) * length
    X = np.stack([t * np.cos(angle), t * np.sin(angle)], axis=1)
    bars = np.stack([np.arange(n), np.arange(1, n + 1)], 1)
    hinges = np.stack([np.arange(n - 1), np.arange(1, n), np.arange(2, n + 1)], 1)
    return SpringNetwork(
        X=X,
        bars=bars,
        hinges=hinges,
        bar_family=np.full(n, "bar"),
        hinge_family=np.full(len(hinges), "bend"),
        node_sets={"first": [0], "last": [n], "all": np.arange(n + 1)},
        meta={"generator": "chain", "n": n, "length": length},
    )
