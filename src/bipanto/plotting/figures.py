"""Publication figures (matplotlib, headless Agg): curves, residuals, spring maps.

One style for all (:func:`style`), units on every axis, each figure saved as
PNG and SVG (:func:`save`, atomic writes). Curves are given either as
:class:`~bipanto.solver.result.PathResult` objects or as ``(displacement mm,
force N)`` pairs, keyed by experiment name.

* :func:`force_displacement` — simulated vs measured force, one panel per
  experiment;
* :func:`residuals` — the paper's normalised residuals
  ``δ_ij = (f_ij − f̄_ij) / f̄_i,max`` at the simulated equilibria, with the cost
  ``K = ½ sqrt(Σ δ² / N)`` (``N`` = number of experiments) in the title;
* :func:`spring_map` / :func:`spring_maps` — the deformed sheet with every bar
  coloured by ``stretch``, ``strain``, ``energy`` ... (a ``LineCollection``).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.fields import FIELD_UNITS, bar_field
from .backend import pyplot

Curve = tuple[np.ndarray, np.ndarray]

#: rcParams of every bipanto figure
STYLE: dict[str, object] = {
    "figure.dpi": 120, "savefig.dpi": 150, "font.size": 9, "axes.titlesize": 10,
    "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
    "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.5, "lines.markersize": 3.5,
    "axes.spines.top": False, "axes.spines.right": False, "svg.fonttype": "none",
    "savefig.bbox": "tight",
}  # fmt: skip
SIM_COLOR = "tab:blue"
MEAS_COLOR = "0.35"


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Context in which figures get the bipanto style (:data:`STYLE`)."""
    plt = pyplot()
    with plt.rc_context(STYLE):
        yield


def save(fig, path: str | os.PathLike, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` once per format beside ``path`` (its suffix is replaced), atomically.

    Parameters
    ----------
    fig
        A matplotlib figure (closed afterwards).
    path
        Target; ``out/force`` and ``out/force.png`` both give ``out/force.png``
        and ``out/force.svg`` with the default formats.
    formats
        File formats (matplotlib names: ``png``, ``svg``, ``pdf`` ...).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    plt = pyplot()
    base = Path(path)
    if base.suffix.lower().lstrip(".") in {f.lower() for f in formats} | {"png", "svg", "pdf"}:
        base = base.with_suffix("")
    out = []
    try:
        for fmt in formats:
            target = base.with_name(f"{base.name}.{fmt.lower()}")
            with atomic_path(target) as tmp:
                fig.savefig(tmp, format=fmt.lower())
            out.append(target)
    finally:
        plt.close(fig)
    return out


def as_curve(curve) -> Curve:
    """``(displacement, force)`` arrays of a PathResult or a pair."""
    if hasattr(curve, "displacement") and hasattr(curve, "force"):
        return np.asarray(curve.displacement, float), np.asarray(curve.force, float)
    u, f = curve
    u, f = np.asarray(u, float).reshape(-1), np.asarray(f, float).reshape(-1)
    if u.shape != f.shape:
        raise ValueError(f"displacement and force differ in length ({u.size} vs {f.size})")
    return u, f


def normalised_residuals(simulated, measured) -> tuple[np.ndarray, np.ndarray]:
    """``δ_j = (f_j − f̄(u_j)) / max|f̄|`` at the simulated displacements ``u_j``.

    The record is interpolated linearly at ``u_j`` (no extrapolation: states
    beyond the record are dropped).

    Returns
    -------
    u : (n,) mm
    delta : (n,) dimensionless
    """
    us, fs = as_curve(simulated)
    um, fm = as_curve(measured)
    order = np.argsort(um)
    um, fm = um[order], fm[order]
    fmax = float(np.max(np.abs(fm))) if fm.size else 0.0
    if fmax <= 0:
        raise ValueError("the measured force is zero everywhere; residuals are undefined")
    keep = (us >= um[0]) & (us <= um[-1])
    return us[keep], (fs[keep] - np.interp(us[keep], um, fm)) / fmax


def paper_cost(deltas: Mapping[str, np.ndarray]) -> float:
    """``K = ½ sqrt(Σ_i Σ_j δ_ij² / N)`` (eq. 20, by :func:`bipanto.identification.total_cost`)."""
    from ..identification.cost import total_cost

    return total_cost([np.asarray(d) for d in deltas.values()]) if deltas else float("nan")


def grid_shape(n: int, ncols: int | None) -> tuple[int, int]:
    """``(rows, columns)`` of a grid of ``n`` panels (at most 3 columns by default)."""
    ncols = ncols or min(n, 3)
    return math.ceil(n / ncols), ncols


def force_displacement(
    simulated: Mapping[str, object],
    path: str | os.PathLike,
    measured: Mapping[str, object] | None = None,
    *,
    title: str = "",
    ncols: int | None = None,
    formats: Sequence[str] = ("png", "svg"),
) -> list[Path]:
    """Force–displacement curves, simulated (line, dots at equilibria) vs measured.

    Parameters
    ----------
    simulated
        Experiment name -> PathResult or ``(u mm, F N)``.
    path
        Output base name (see :func:`save`).
    measured
        Experiment name -> recorded ``(u, F)`` (or anything :func:`as_curve` takes).
    title
        Figure title.
    ncols
        Panels per row (default up to 3).
    formats
        Output formats.
    """
    plt = pyplot()
    names = list(simulated)
    if not names:
        raise ValueError("no simulated curve to plot")
    nr, nc = grid_shape(len(names), ncols)
    with style():
        fig, axes = plt.subplots(nr, nc, figsize=(3.3 * nc, 2.7 * nr), squeeze=False)
        for ax in axes.flat[len(names) :]:
            ax.set_visible(False)
        for ax, name in zip(axes.flat, names):
            if measured and name in measured:
                um, fm = as_curve(measured[name])
                ax.plot(um, fm, "-", color=MEAS_COLOR, lw=1.0, label="measured")
            u, f = as_curve(simulated[name])
            ax.plot(
                np.r_[0.0, u],
                np.r_[0.0, f],
                "-o",
                color=SIM_COLOR,
                markevery=slice(1, None),
                label="simulated",
            )
            ax.set_title(name)
            ax.set_xlabel("displacement u [mm]")
            ax.set_ylabel("force F [N]")
            ax.legend(loc="upper left")
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        return save(fig, path, formats)


def residuals(
    simulated: Mapping[str, object],
    measured: Mapping[str, object],
    path: str | os.PathLike,
    *,
    title: str = "",
    formats: Sequence[str] = ("png", "svg"),
) -> tuple[list[Path], dict[str, np.ndarray], float]:
    """Normalised force residuals per experiment along the displacement.

    Parameters
    ----------
    simulated, measured
        Experiment name -> curve; only names present in both are plotted.
    path
        Output base name.
    title
        Prefix of the title (the paper cost ``K`` is appended).
    formats
        Output formats.

    Returns
    -------
    files : list of Path
    deltas : dict name -> (n,) δ values
    K : float
        The paper's cost over these experiments.
    """
    plt = pyplot()
    names = [n for n in simulated if n in measured]
    if not names:
        raise ValueError("no experiment has both a simulated and a measured curve")
    deltas, us = {}, {}
    for n in names:
        us[n], deltas[n] = normalised_residuals(simulated[n], measured[n])
    K = paper_cost(deltas)
    with style():
        fig, (ax1, ax2) = plt.subplots(
            1, 2, figsize=(7.6, 3.0), gridspec_kw={"width_ratios": [3, 1]}
        )
        for n in names:
            ax1.plot(us[n], deltas[n], "-o", label=n)
        ax1.axhline(0.0, color="k", lw=0.8)
        ax1.set_xlabel("displacement u [mm]")
        ax1.set_ylabel("δ = (F_sim − F_meas) / F_meas,max [-]")
        ax1.legend(ncol=min(len(names), 5))
        rms = [math.sqrt(float(np.mean(deltas[n] ** 2))) if deltas[n].size else 0.0 for n in names]
        ax2.bar(names, rms, color=SIM_COLOR)
        ax2.set_ylabel("RMS δ [-]")
        ax2.set_xlabel("experiment")
        fig.suptitle(f"{title + ': ' if title else ''}K = {K:.4f}")
        fig.tight_layout()
        files = save(fig, path, formats)
    return files, deltas, K


def draw_springs(
    ax,
    network,
    positions: np.ndarray,
    values: np.ndarray | None = None,
    *,
    cmap: str = "viridis",
    clim: tuple[float, float] | None = None,
    reference: bool = True,
    linewidth: float = 1.2,
):
    """Draw the bars of a state on ``ax`` as a LineCollection coloured by ``values``.

    Returns
    -------
    matplotlib.collections.LineCollection
        The coloured bars (for a colour bar).
    """
    from matplotlib.collections import LineCollection

    x = np.asarray(positions, dtype=float)
    if reference:
        ax.add_collection(
            LineCollection(network.X[network.bars], colors="0.85", linewidths=0.6, zorder=1)
        )
    lc = LineCollection(x[network.bars], linewidths=linewidth, cmap=cmap, zorder=2)
    if values is not None:
        v = np.ma.masked_invalid(np.asarray(values, dtype=float))
        lc.set_array(v)
        if clim is not None:
            lc.set_clim(*clim)
    else:
        lc.set_color(SIM_COLOR)
    ax.add_collection(lc)
    pts = np.concatenate([x, network.X]) if reference else x
    pad = 0.03 * float(np.ptp(pts, axis=0).max() or 1.0)
    ax.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
    ax.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(False)
    return lc


def _field_label(field: str) -> str:
    unit = FIELD_UNITS.get(field, "")
    return f"{field} [{unit}]" if unit else field


def spring_maps(
    states: Sequence[tuple[object, np.ndarray, str]],
    path: str | os.PathLike,
    *,
    field: str = "stretch",
    params: Mapping[str, float] | None = None,
    model=None,
    ncols: int | None = None,
    cmap: str = "viridis",
    clim: tuple[float, float] | None = None,
    reference: bool = True,
    formats: Sequence[str] = ("png", "svg"),
) -> list[Path]:
    """Deformed sheets coloured by a bar field, one panel per state, one colour scale.

    Parameters
    ----------
    states
        ``(network, positions (n_nodes, 2) mm, title)`` per panel.
    path
        Output base name.
    field
        ``stretch``, ``strain``, ``energy`` (needs ``params``), ``layer``, ``gap``...
    params
        Stiffnesses for ``energy``.
    model
        A prepared :class:`~bipanto.model.SpringModel` (for ``energy`` of networks
        with their own families or laws); all states must share its network.
    ncols, cmap, clim, reference
        Layout, colour map, shared limits (default: range of all values) and
        whether to draw the reference configuration in light grey.
    formats
        Output formats.
    """
    plt = pyplot()
    if not states:
        raise ValueError("no state to draw")
    vals = [bar_field(net, x, field, params=params, model=model) for net, x, _ in states]
    if clim is None:
        allv = np.concatenate(vals)
        allv = allv[np.isfinite(allv)]
        clim = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
        if clim[1] <= clim[0]:
            clim = (clim[0] - 0.5, clim[1] + 0.5)
    nr, nc = grid_shape(len(states), ncols)
    with style():
        fig, axes = plt.subplots(nr, nc, figsize=(3.6 * nc + 0.8, 3.2 * nr), squeeze=False)
        for ax in axes.flat[len(states) :]:
            ax.set_visible(False)
        lc = None
        for ax, (net, x, ttl), v in zip(axes.flat, states, vals):
            lc = draw_springs(ax, net, x, v, cmap=cmap, clim=clim, reference=reference)
            ax.set_title(ttl)
        fig.tight_layout()
        fig.colorbar(lc, ax=axes.ravel().tolist(), label=_field_label(field), shrink=0.9)
        return save(fig, path, formats)


def spring_map(
    network,
    positions: np.ndarray,
    path: str | os.PathLike,
    *,
    field: str = "stretch",
    params: Mapping[str, float] | None = None,
    title: str = "",
    **kwargs,
) -> list[Path]:
    """One deformed sheet coloured by a bar field (see :func:`spring_maps`)."""
    return spring_maps([(network, positions, title)], path, field=field, params=params, **kwargs)
