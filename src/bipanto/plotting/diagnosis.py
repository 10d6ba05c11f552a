"""Figures of a diagnosis: force curves and residuals before/after, the worst deformed shape.

* :func:`force_curves` — record, baseline and improved fit, one panel per experiment;
* :func:`residual_plot` — ``F_measured − F_simulated`` of both fits with the ±2σ
  noise band, the located onsets and the first bar crossing of the baseline;
* :func:`worst_shape` — the deformed sheet at the displacement where the baseline
  misses most, baseline and improved model side by side, crossing bars in red and
  bars within contact distance in orange (a ``LineCollection``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..experiments.recordings import DataSet
from ..modelspec import BaseSpec, ModelSpec
from ..physics.contact import ContactSettings, ContactTerm
from ..physics.crossings import crossings
from .backend import pyplot
from .figures import MEAS_COLOR, SIM_COLOR, grid_shape, save, style

BEFORE_COLOR = "tab:red"


def panel_axes(n: int):
    """A figure with ``n`` panels in a near-square grid: ``(figure, axes)``."""
    plt = pyplot()
    nrows, ncols = grid_shape(n, None)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(3.4 * ncols, 2.7 * nrows), squeeze=False, layout="constrained"
    )
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def force_curves(d, path: str | os.PathLike) -> Path:
    """Measured force and both fits per experiment (PNG); returns the file."""
    with style():
        fig, axes = panel_axes(len(d.curves))
        for ax, (name, c) in zip(axes, d.curves.items()):
            rb = d.baseline.stats.per_experiment[name]["rms_ratio"]
            ri = d.improved.stats.per_experiment[name]["rms_ratio"]
            ax.plot(c["u"], c["measured"], ".", color=MEAS_COLOR, ms=2, label="record")
            ax.plot(
                c["u"], c["baseline"], "--", color=BEFORE_COLOR, label=f"baseline (RMS {rb:.3g}σ)"
            )
            if d.verdict:
                ax.plot(
                    c["u"],
                    c["improved"],
                    "-",
                    color=SIM_COLOR,
                    label=f"{'+'.join(d.verdict)} ({ri:.3g}σ)",
                )
            ax.set_title(name)
            ax.set_xlabel("displacement u (mm)")
            ax.set_ylabel("force F (N)")
            ax.legend(loc="upper left")
        fig.suptitle("force before and after" if d.verdict else "force: baseline fit")
        return save(fig, Path(path), ("png",))[0]


def residual_plot(d, path: str | os.PathLike) -> Path:
    """Residuals of both fits with the ±2σ band, onsets and first crossings (PNG)."""
    with style():
        fig, axes = panel_axes(len(d.curves))
        for ax, (name, c) in zip(axes, d.curves.items()):
            u = np.asarray(c["u"])
            m = np.asarray(c["measured"])
            s = float(c["sigma"])
            ax.fill_between(u, -2 * s, 2 * s, color="0.85", label="±2σ noise")
            ax.plot(
                u, m - np.asarray(c["baseline"]), ".", color=BEFORE_COLOR, ms=2, label="baseline"
            )
            if d.verdict:
                ax.plot(
                    u,
                    m - np.asarray(c["improved"]),
                    ".",
                    color=SIM_COLOR,
                    ms=2,
                    label="+".join(d.verdict),
                )
            for mm in d.mismatches:
                if mm.experiment == name and mm.signal.startswith("onset"):
                    ax.axvline(mm.from_mm, color="k", lw=0.8, ls=":", label="onset")
            for st in d.states:
                if st.experiment == name and st.kind == "crossing":
                    ax.axvline(
                        st.from_mm,
                        color="tab:purple",
                        lw=0.8,
                        ls="-.",
                        label="bars cross (baseline)",
                    )
            ax.set_title(name)
            ax.set_xlabel("displacement u (mm)")
            ax.set_ylabel("F_meas − F_sim (N)")
            if ax is axes[0]:
                ax.legend(loc="best")
        fig.suptitle("residuals before and after")
        return save(fig, Path(path), ("png",))[0]


def worst_point(d) -> tuple[str, float]:
    """Experiment and displacement where the smoothed baseline residual is largest."""
    name = max(d.curves, key=lambda n: d.baseline.stats.per_experiment[n]["rms_ratio"])
    c = d.curves[name]
    e = np.asarray(c["measured"]) - np.asarray(c["baseline"])
    w = max(1, e.size // 25)
    sm = np.convolve(e, np.ones(w) / w, mode="same")
    return name, float(np.asarray(c["u"])[int(np.argmax(np.abs(sm)))])


def _state(spec: ModelSpec, exp, params: dict, u: float) -> np.ndarray | None:
    path = u * np.arange(1, 41) / 40
    try:
        res = spec.simulate(exp, params, path)
    except Exception:  # noqa: BLE001 - a figure is optional
        return None
    return res.positions[-1] if res.complete else None


def _draw(ax, net, x: np.ndarray, gap: float, title: str) -> None:
    from matplotlib.collections import LineCollection

    segs = x[net.bars]
    ax.add_collection(LineCollection(segs, colors="0.55", linewidths=0.6))
    rep = crossings(net, x)
    near = ContactTerm.build(net, ContactSettings(thickness=gap)).touching_pairs(x)
    if len(near):
        ax.add_collection(
            LineCollection(
                segs[np.unique(near)],
                colors="tab:orange",
                linewidths=1.6,
                label=f"gap < {gap:.2g} mm",
            )
        )
    if rep.n_crossing:
        ax.add_collection(
            LineCollection(
                segs[np.unique(rep.pairs)], colors="tab:red", linewidths=1.8, label="crossing"
            )
        )
    ax.set_title(f"{title}: {rep.n_crossing} crossing, {len(near)} near pairs")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if rep.n_crossing or len(near):
        ax.legend(loc="upper left")


def worst_shape(d, ds: DataSet, specs: Sequence[ModelSpec], path: str | os.PathLike) -> Path | None:
    """Deformed shape at the worst displacement, baseline vs improved (PNG), or ``None``."""
    name, u = worst_point(d)
    if not u > 0:
        return None
    exp = ds[name].experiment()
    panels = [("baseline", _state(BaseSpec(), exp, d.baseline.params, u))]
    gap = float(d.improved.params.get("t_c", d.settings.get("contact_gap_mm", 1.0)))
    if d.verdict:
        spec = specs[0] if specs else None  # the joint model of the verdict
        if spec is not None:
            panels.append(("+".join(d.verdict), _state(spec, exp, d.improved.params, u)))
    panels = [(t, x) for t, x in panels if x is not None]
    if not panels:
        return None
    plt = pyplot()
    with style():
        fig, axes = plt.subplots(
            1, len(panels), figsize=(5.2 * len(panels), 3.4), squeeze=False, layout="constrained"
        )
        for ax, (title, x) in zip(axes[0], panels):
            _draw(ax, exp.network, x, gap if math.isfinite(gap) else 1.0, title)
        fig.suptitle(f"{name} at u = {u:.3g} mm (largest baseline residual)")
        return save(fig, Path(path), ("png",))[0]
