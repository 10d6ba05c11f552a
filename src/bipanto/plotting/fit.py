"""Figures of identification: fitted curves (paper Fig. 11), loss surface (Fig. 9), history."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .backend import pyplot
from .figures import save


def save_with(fig, path: str | os.PathLike, extra: Sequence[str]) -> list[str]:
    """Save ``fig`` to ``path`` and beside it with the ``extra`` suffixes (``".svg"``)."""
    fmts = [os.path.splitext(str(path))[1].lstrip(".") or "png", *[s.lstrip(".") for s in extra]]
    return [str(p) for p in save(fig, path, fmts)]


def plot_fit_curves(
    measured: Mapping[str, tuple[np.ndarray, np.ndarray]],
    simulated: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    path: str | os.PathLike,
    title: str = "",
    costs: Mapping[str, float] | None = None,
    test: Sequence[str] = (),
    formats: Sequence[str] = (),
) -> list[str]:
    """Measured records (dots) and simulated equilibria (lines), one panel per experiment.

    Parameters
    ----------
    measured
        Name -> ``(displacement mm, force N)`` of the record.
    simulated
        Name -> ``(displacement, force)`` at the cost equilibria.
    path
        Output image (PNG/SVG by suffix), written atomically.
    title
        Figure title.
    costs
        Name -> ``K_i`` shown in the panel titles.
    test
        Names predicted rather than fitted (marked "test").
    formats
        Extra suffixes to write beside ``path`` (e.g. ``(".svg",)``).
    """
    plt = pyplot()
    names = list(simulated)
    ncol = min(3, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.0 * ncol, 3.2 * nrow), dpi=110, squeeze=False)
    for ax, name in zip(axes.ravel(), names):
        if name in measured:
            um, fm = measured[name]
            ax.plot(um, fm, ".", ms=2.5, color="0.45", label="measured")
        u, f = simulated[name]
        ax.plot(
            u,
            f,
            "-o",
            ms=3,
            lw=1.4,
            color="C3" if name in test else "C0",
            label="predicted" if name in test else "simulated",
        )
        head = name + (" (test)" if name in test else "")
        if costs and name in costs:
            head += f"   K = {costs[name]:.3g}"
        ax.set_title(head, fontsize=9)
        ax.set_xlabel("u [mm]")
        ax.set_ylabel("F [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_with(fig, path, formats)


def plot_loss_surface(surface, path: str | os.PathLike, formats: Sequence[str] = ()) -> list[str]:
    """Contours of K over the surface pair and K along the line parameter (paper Fig. 9).

    ``surface`` is a :class:`~bipanto.identification.sensitivity.LossSurface`.
    """
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    x, y = np.asarray(surface.x), np.asarray(surface.y)
    K = np.asarray(surface.cost, float).T  # rows: y
    Km = np.ma.masked_invalid(np.where(np.isfinite(K), K, np.nan))
    cs = a1.contourf(x, y, Km, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=a1, label="K")
    a1.contour(x, y, Km, levels=10, colors="k", linewidths=0.4)
    bad = ~np.isfinite(K)
    if bad.any():
        gx, gy = np.meshgrid(x, y)
        a1.plot(gx[bad], gy[bad], "rx", ms=5, label="solver failed")
        a1.legend(fontsize=7)
    i, j = np.unravel_index(np.nanargmin(np.where(np.isfinite(K), K, np.nan)), K.shape)
    a1.plot(x[j], y[i], "w*", ms=10)
    a1.set_xlabel(f"{surface.pair[0]}")
    a1.set_ylabel(f"{surface.pair[1]}")
    others = ", ".join(f"{k}={v:.4g}" for k, v in surface.center.items() if k not in surface.pair)
    a1.set_title(f"K({surface.pair[0]}, {surface.pair[1]}) at {others}", fontsize=9)
    a2.plot(surface.line_values, surface.line_cost, "-o", ms=3)
    a2.axvline(surface.center[surface.line], color="0.5", lw=0.8, ls="--")
    a2.set_xlabel(surface.line)
    a2.set_ylabel("K")
    a2.grid(True, alpha=0.3)
    a2.set_title(f"K({surface.line}), others at the centre", fontsize=9)
    fig.tight_layout()
    return save_with(fig, path, formats)


def plot_history(
    history: Sequence[Mapping],
    path: str | os.PathLike,
    title: str = "",
    formats: Sequence[str] = (),
) -> list[str]:
    """Cost per evaluation and best-so-far (log scale), and the parameters' paths."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    K = np.array(
        [h["cost"] if isinstance(h["cost"], (int, float)) else math.inf for h in history], float
    )
    n = np.arange(1, K.size + 1)
    ok = np.isfinite(K) & (K > 0)
    a1.semilogy(n[ok], K[ok], ".", ms=3, color="0.5", label="evaluation")
    best = np.minimum.accumulate(np.where(np.isfinite(K), K, np.inf))
    okb = np.isfinite(best) & (best > 0)
    a1.semilogy(n[okb], best[okb], "-", color="C0", label="best so far")
    a1.set_xlabel("evaluation")
    a1.set_ylabel("K")
    a1.grid(True, alpha=0.3, which="both")
    a1.legend(fontsize=7)
    if history:
        for name in history[0]["params"]:
            v = np.array([h["params"][name] for h in history], float)
            a2.plot(n, v / v[-1], "-", lw=1, label=name)
    a2.set_xlabel("evaluation")
    a2.set_ylabel("value / final value")
    a2.grid(True, alpha=0.3)
    a2.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_with(fig, path, formats)
