"""Figures of the sweeps: multi-start start→end scatter, bootstrap pair plot."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from itertools import combinations

import numpy as np

from .backend import pyplot
from .fit import save_with


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def plot_multistart(result, path: str | os.PathLike, formats: Sequence[str] = ()) -> list[str]:
    """Start → end of every fit in each pair of varied parameters, and the costs reached.

    ``result`` is a :class:`~bipanto.identification.sweep_results.MultiStartResult`.
    Starts are open circles, end points are coloured by ``log10 K``, the best
    fit is a star; fits that could not start are crosses. Written atomically.
    """
    plt = pyplot()
    names = list(result.varied)
    pairs = list(combinations(names, 2)) or [(names[0], names[0])]
    fig, axes = plt.subplots(
        1, len(pairs) + 1, figsize=(3.9 * (len(pairs) + 1), 3.6), dpi=110, squeeze=False
    )
    ends = [f.values if f is not None else None for f in result.fits]
    cost = np.array([_num(f.cost) if f is not None else math.nan for f in result.fits])
    ok = np.isfinite(cost) & (cost > 0)
    logk = np.log10(np.where(ok, cost, np.nan))
    lo, hi = (np.nanmin(logk), np.nanmax(logk)) if ok.any() else (0.0, 1.0)
    if hi - lo < 0.05:  # the same cost within 12 %: one colour
        hi = lo
    cmap = plt.get_cmap("viridis")
    for ax, (a, b) in zip(axes[0], pairs):
        for k, (s, e) in enumerate(zip(result.starts, ends)):
            if e is None:
                ax.plot(s[a], s[b], "x", color="C3", ms=6)
                continue
            c = cmap((logk[k] - lo) / (hi - lo) if ok[k] and hi > lo else 0.5)
            ax.annotate(
                "",
                (e[a], e[b]),
                (s[a], s[b]),
                arrowprops={"arrowstyle": "->", "color": "0.6", "lw": 0.8},
            )
            ax.plot(s[a], s[b], "o", mfc="none", mec="0.4", ms=5)
            ax.plot(e[a], e[b], "o", color=c, ms=6)
        if result.best is not None:
            bp = ends[result.best]
            ax.plot(bp[a], bp[b], "*", color="C1", ms=13, mec="k", label="best")
            ax.legend(fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.yaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.grid(True, alpha=0.3, which="both")
    ax = axes[0, -1]
    idx = np.arange(len(cost))
    ax.bar(
        idx[ok], cost[ok], color=[cmap((v - lo) / (hi - lo) if hi > lo else 0.5) for v in logk[ok]]
    )
    ax.plot(
        idx[~ok],
        np.full((~ok).sum(), np.nanmin(cost[ok]) if ok.any() else 1.0),
        "x",
        color="C3",
        label="could not start / failed",
    )
    if ok.any() and np.nanmax(cost[ok]) > 10 * np.nanmin(cost[ok]):
        ax.set_yscale("log")  # costs far apart; equal ones are clearer on a linear axis
    ax.set_xlabel("start")
    ax.set_ylabel("K reached")
    ax.grid(True, alpha=0.3, which="both")
    if (~ok).any():
        ax.legend(fontsize=7)
    fig.suptitle(
        f"multi-start ({result.method}): {result.n_starts} starts, seed {result.seed}, "
        f"{len(result.minima)} distinct minima",
        fontsize=10,
    )
    fig.tight_layout()
    return save_with(fig, path, formats)


def plot_bootstrap(result, path: str | os.PathLike, formats: Sequence[str] = ()) -> list[str]:
    """Pair plot of the bootstrap refits: histograms on the diagonal, scatter below.

    ``result`` is a :class:`~bipanto.identification.sweep_results.BootstrapResult`.
    Values are relative deviations from the resampled parameters, in %. Each
    histogram carries the normal density of the Jacobian standard error
    around the resampled parameters; the panels above the diagonal give the
    bootstrap correlation. Written atomically.
    """
    plt = pyplot()
    names = list(result.varied)
    p = len(names)
    fig, axes = plt.subplots(p, p, figsize=(2.8 * p + 0.6, 2.6 * p + 0.4), dpi=110, squeeze=False)
    used = [result.samples[b] for b in result.used]
    ref = {n: float(result.params[n]) for n in names}
    data = {n: 100 * (np.array([s[n] for s in used], float) / ref[n] - 1) for n in names}
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            ax = axes[i, j]
            if i == j:
                x = data[a]
                if x.size:
                    ax.hist(
                        x,
                        bins=max(5, min(30, x.size // 3)),
                        density=True,
                        color="C0",
                        alpha=0.6,
                        label="bootstrap",
                    )
                se, c = 100 * _num(result.stderr.get(a)) / ref[a], 0.0
                if math.isfinite(se) and se > 0:
                    g = np.linspace(c - 4 * se, c + 4 * se, 200)
                    ax.plot(
                        g,
                        np.exp(-0.5 * ((g - c) / se) ** 2) / (se * math.sqrt(2 * math.pi)),
                        "C3-",
                        lw=1.2,
                        label="Jacobian",
                    )
                ax.axvline(c, color="k", lw=0.8, ls="--")
                ax.set_yticks([])
                if i == 0:
                    ax.legend(fontsize=6)
            elif i > j:
                ax.plot(data[b], data[a], ".", ms=4, color="C0")
                ax.plot(0.0, 0.0, "k+", ms=10)
            else:
                r = (
                    np.corrcoef(data[b], data[a])[0, 1]
                    if data[a].size > 2 and np.std(data[a]) > 0 and np.std(data[b]) > 0
                    else math.nan
                )
                ax.text(
                    0.5,
                    0.5,
                    f"r = {r:+.2f}",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    fontsize=11,
                )
                ax.set_xticks([])
                ax.set_yticks([])
            if i == p - 1:
                ax.set_xlabel(f"{b} / {ref[b]:.5g} − 1 [%]")
            if j == 0 and i != j:
                ax.set_ylabel(f"{a} / {ref[a]:.5g} − 1 [%]")
            elif j == 0:
                ax.set_ylabel(f"{a}\n(density)")
    fig.suptitle(
        f"bootstrap ({result.method}): {len(used)} of {result.n} refits, noise "
        f"{result.noise}, seed {result.seed}",
        fontsize=10,
    )
    fig.tight_layout()
    return save_with(fig, path, formats)
