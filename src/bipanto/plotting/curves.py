"""Force–displacement figures (matplotlib, headless)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import numpy as np

from ..io.atomic import atomic_path
from .backend import pyplot


def plot_force_curves(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    path: str | os.PathLike,
    measured: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    title: str = "",
    formats: Sequence[str] = (),
) -> list[str]:
    """Simulated (lines) and optionally measured (dots) force–displacement curves.

    Parameters
    ----------
    curves
        Name -> ``(displacement mm, force N)`` of simulated curves.
    path
        Output image (PNG or SVG by suffix), written atomically.
    measured
        Name -> ``(displacement, force)`` of recordings, drawn as markers.
    title
        Figure title.
    formats
        Extra suffixes to write beside ``path`` (e.g. ``(".svg",)``).

    Returns
    -------
    list of str
        The files written.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, (u, f)) in enumerate(curves.items()):
        c = colors[k % len(colors)]
        if measured and name in measured:
            um, fm = measured[name]
            ax.plot(um, fm, ".", ms=3, color=c, alpha=0.5, label=f"{name} measured")
        ax.plot(u, f, "-o", ms=3, lw=1.5, color=c, label=f"{name} simulated")
    ax.set_xlabel("displacement u [mm]")
    ax.set_ylabel("force F [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    out = []
    for p in [str(path), *[os.path.splitext(str(path))[0] + s for s in formats]]:
        with atomic_path(p) as tmp:
            fig.savefig(tmp, format=os.path.splitext(p)[1].lstrip(".") or "png")
        out.append(p)
    plt.close(fig)
    return out
