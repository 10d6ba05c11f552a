"""Figures of the defect search and the free-form law.

* :func:`defect_map` — per specimen, the map of vertex position residuals of the
  fitted model (DIC against simulation, RMS over frames) with the located cells
  outlined and labelled by family and factor;
* :func:`freeform_plot` — a free-form stiffness curve with its uncertainty band,
  beside a parametric law when one is given.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .backend import pyplot
from .figures import save, style

#: outline colour of a located cell per defect family
FAMILY_COLORS = {"bar": "tab:blue", "pin": "tab:red", "bend": "tab:green"}


def defect_map(search, experiment: str, path: str | os.PathLike) -> Path:
    """Vertex residual map of ``experiment`` with its located cells marked (PNG).

    Parameters
    ----------
    search
        A :class:`~bipanto.diagnosis.defects.DefectSearch` with a
        ``residual_map`` for ``experiment``.
    experiment
        Specimen name.
    path
        Output file (``.png`` is written).
    """
    from matplotlib.patches import Rectangle

    if experiment not in search.residual_map:
        raise ValueError(f"{experiment}: no DIC residual map (the recording has no shapes.csv)")
    res = search.residual_map[experiment]
    plt = pyplot()
    with style():
        n1, m1 = res.shape
        fig, ax = plt.subplots(figsize=(1.0 + 0.45 * m1, 0.6 + 0.45 * n1), layout="constrained")
        cols, rows = np.meshgrid(np.arange(m1), np.arange(n1))
        sc = ax.scatter(cols.ravel(), rows.ravel(), c=res.ravel(), s=60, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="RMS vertex residual (mm)")
        shown = [d for d in (search.defects or search.flagged) if d.experiment == experiment]
        by_cell: dict[tuple[int, int], list] = {}
        for d in shown:
            by_cell.setdefault(tuple(d.cell), []).append(d)
        for (i, j), ds in by_cell.items():
            for k, d in enumerate(ds):  # one outline per family, nested
                g = 0.07 * k
                ax.add_patch(
                    Rectangle((j + g, i + g), 1 - 2 * g, 1 - 2 * g, fill=False, lw=2.5,
                              ec=FAMILY_COLORS[d.family])
                )  # fmt: skip
            text = "\n".join(f"{d.family} ×{d.factor:.3g}" for d in ds)
            ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(m1))
        ax.set_yticks(range(n1))
        ax.set_xlabel("vertex column (0 at the fixed clamp)")
        ax.set_ylabel("vertex row (0 at the bottom edge)")
        ax.set_aspect("equal")
        state = "accepted" if search.defects else "flagged, not accepted"
        ax.set_title(f"{experiment}: residuals of the fitted model, located cells ({state})")
        return save(fig, Path(path), ("png",))[0]


def freeform_plot(
    record: dict,
    path: str | os.PathLike,
    parametric: Callable[[np.ndarray], np.ndarray] | None = None,
    label: str = "parametric form",
    truth: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Path:
    """A free-form law ``{family, strain, stiffness, band}`` with its band (PNG).

    ``parametric`` and ``truth`` are optional tangent-stiffness curves of the
    strain drawn beside it (an accepted parametric law as a check; a generating
    law in a test).
    """
    plt = pyplot()
    s = np.asarray(record["strain"], float)
    k = np.asarray(record["stiffness"], float)
    b = np.asarray(record["band"], float)
    with style():
        fig, ax = plt.subplots(figsize=(4.5, 3.2), layout="constrained")
        ax.fill_between(s, k - b, k + b, alpha=0.3, label="free form, 95 % band")
        ax.plot(s, k, "-", label="free form")
        if parametric is not None:
            ax.plot(s, parametric(s), "--", label=label)
        if truth is not None:
            ax.plot(s, truth(s), ":", color="k", label="generating law")
        bars = record["family"] == "bars"
        ax.set_xlabel(f"{record['family']} {'elongation (mm)' if bars else 'rotation (rad)'}")
        ax.set_ylabel(f"tangent stiffness ({'N/mm' if bars else 'N·mm/rad'})")
        ax.legend()
        return save(fig, Path(path), ("png",))[0]
