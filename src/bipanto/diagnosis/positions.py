"""Node-wise position residuals (DIC): where in the specimen shapes disagree."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..lattice.network import SpringNetwork
from .result import Mismatch


@dataclass(frozen=True)
class PositionMismatch:
    """Node-wise position residuals and where in the specimen they concentrate.

    Attributes
    ----------
    node_error : (n_nodes,) mm
        RMS over states of ``|x_measured − x_simulated|`` (NaN where never measured).
    row_error : (N,) mm, col_error : (M,) mm
        RMS of ``node_error`` over the nodes of each cell row / column.
    worst_rows, worst_cols, worst_nodes : int arrays
        Indices by decreasing error.
    record : Mismatch
        The finding as a record (p-value of ``χ² = Σ|Δx|²/σ²`` if ``sigma`` given).
    """

    node_error: np.ndarray
    row_error: np.ndarray
    col_error: np.ndarray
    worst_rows: np.ndarray
    worst_cols: np.ndarray
    worst_nodes: np.ndarray
    record: Mismatch


def cell_index(network: SpringNetwork) -> tuple[np.ndarray, np.ndarray]:
    """Cell row and column ``(n_nodes,)`` of every node from its reference position."""
    if network.vertex_ids is None:
        raise ValueError("cell_index needs a network with a vertex map")
    n1, m1 = network.vertex_ids.shape
    V = network.X[network.vertex_ids.ravel()]
    lo, hi = V.min(axis=0), V.max(axis=0)
    size = (hi - lo) / np.array([m1 - 1, n1 - 1])
    rel = (network.X - lo) / size
    col = np.clip(np.floor(rel[:, 0] + 1e-9), 0, m1 - 2).astype(np.int64)
    row = np.clip(np.floor(rel[:, 1] + 1e-9), 0, n1 - 2).astype(np.int64)
    return row, col


def position_residuals(
    network: SpringNetwork,
    measured: np.ndarray,
    simulated: np.ndarray,
    displacement: np.ndarray | None = None,
    experiment: str = "",
    sigma: float | None = None,
    top: int = 3,
) -> PositionMismatch:
    """Where in the specimen measured and simulated node positions disagree.

    Parameters
    ----------
    network
        The specimen (with a vertex map, for rows and columns).
    measured, simulated
        Positions ``(n_states, n_nodes, 2)`` or ``(n_nodes, 2)``, mm; NaN in
        ``measured`` marks nodes not measured (e.g. lost by DIC).
    displacement
        Machine displacement of each state ``(n_states,)``, mm (for the record).
    sigma
        Measurement noise of a position component, mm (for the p-value).
    top
        How many worst rows / columns / nodes to name.
    """
    xm = np.asarray(measured, dtype=float)
    xs = np.asarray(simulated, dtype=float)
    xm, xs = (xm[None] if xm.ndim == 2 else xm), (xs[None] if xs.ndim == 2 else xs)
    n = network.n_nodes
    if xm.shape[0] != xs.shape[0] or xm.shape[1] < n or xs.shape[1] < n:
        raise ValueError(f"positions must be (n_states, {n}, 2); got {xm.shape} and {xs.shape}")
    d = xm[:, :n] - xs[:, :n]
    sq = np.einsum("snc,snc->sn", d, d)
    valid = np.isfinite(sq)
    cnt = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        node = np.sqrt(np.where(valid, sq, 0.0).sum(axis=0) / cnt)
    row, col = cell_index(network)
    nr, nc = int(row.max()) + 1, int(col.max()) + 1

    def group(idx: np.ndarray, k: int) -> np.ndarray:
        ok = np.isfinite(node)
        s = np.bincount(idx[ok], weights=node[ok] ** 2, minlength=k)
        c = np.bincount(idx[ok], minlength=k)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sqrt(s / c)

    rows, cols = group(row, nr), group(col, nc)
    rank = lambda v: np.argsort(np.where(np.isfinite(v), -v, np.inf), kind="stable")[:top]  # noqa: E731
    wr, wc, wn = rank(rows), rank(cols), rank(node)
    stat, p = float("nan"), float("nan")
    if sigma is not None and valid.any():
        stat = float(sq[valid].sum() / sigma**2)
        p = float(stats.chi2.sf(stat, 2 * int(valid.sum())))
    u = np.asarray(displacement, dtype=float) if displacement is not None else np.zeros(0)
    lo, hi = (float(np.nanmin(u)), float(np.nanmax(u))) if u.size else (np.nan, np.nan)
    signal = (
        f"positions: largest RMS error {np.nanmax(node):.3g} mm at node {wn[0]}; "
        f"rows {wr.tolist()} ({', '.join(f'{v:.3g}' for v in rows[wr])} mm), "
        f"cols {wc.tolist()} ({', '.join(f'{v:.3g}' for v in cols[wc])} mm)"
    )
    rec = Mismatch(experiment, lo, hi, signal, stat, p)
    return PositionMismatch(node, rows, cols, wr, wc, wn, rec)
