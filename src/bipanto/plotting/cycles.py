"""Figures of loading–unloading records: hysteresis loops and residual displacements.

* :func:`hysteresis_loops` — record, elastic baseline and the improved model along
  the record's history, one panel per experiment;
* :func:`residual_displacements` — displacement left at zero force after each
  unloading against the peak displacement of its cycle, record and fitted models
  (the models under the laboratory protocol).

Both take a :class:`~bipanto.diagnosis.cyclic.CyclicDiagnosis` and write one PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

from .diagnosis import BEFORE_COLOR, panel_axes
from .figures import MEAS_COLOR, SIM_COLOR, save, style


def hysteresis_loops(d, path: str | os.PathLike) -> Path:
    """Measured vs simulated force–displacement loops per experiment (PNG); returns the file."""
    with style():
        fig, axes = panel_axes(len(d.curves))
        for ax, (name, c) in zip(axes, d.curves.items()):
            ax.plot(c["u"], c["measured"], ".", color=MEAS_COLOR, ms=1.5, label="record")
            rb = d.baseline.stats.per_experiment[name]["rms_ratio"]
            ax.plot(
                c["u"], c["baseline"], "--", color=BEFORE_COLOR, lw=1, label=f"elastic ({rb:.3g}σ)"
            )
            if d.improved.physics != "baseline":
                ri = d.improved.stats.per_experiment[name]["rms_ratio"]
                ax.plot(
                    c["u"],
                    c["improved"],
                    "-",
                    color=SIM_COLOR,
                    lw=1,
                    label=f"{d.improved.physics} ({ri:.3g}σ)",
                )
            ax.set(title=name, xlabel="displacement (mm)", ylabel="force (N)")
            ax.legend(fontsize="small")
        return save(fig, path, ("png",))[0]


def residual_displacements(d, path: str | os.PathLike) -> Path:
    """Residual displacement vs peak displacement per cycle, record and models (PNG)."""
    marks = {"measured": ("o", MEAS_COLOR), "baseline": ("s", BEFORE_COLOR)}
    with style():
        fig, axes = panel_axes(len(d.experiments))
        for ax, name in zip(axes, d.experiments):
            for k, (m, per) in enumerate(d.signatures.items()):
                s = per.get(name, [])
                mk, col = marks.get(m, ("^v<>"[k % 4], f"C{k}"))
                ax.plot(
                    [c.peak_mm for c in s],
                    [c.residual_mm for c in s],
                    mk + "-",
                    color=col,
                    ms=4,
                    label=m,
                )
            ax.set(title=name, xlabel="peak displacement (mm)", ylabel="residual displacement (mm)")
            ax.legend(fontsize="small")
        return save(fig, path, ("png",))[0]
