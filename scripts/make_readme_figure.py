"""Regenerate the README figure: A1 deformed shapes and the five force curves.

Usage: ``python scripts/make_readme_figure.py [out.png]`` (default
``docs/readme_figure.png``). Model values only — no measured data.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

import bipanto  # noqa: E402
from bipanto.elements.kinematics import bar_length  # noqa: E402


def main(out: str = "docs/readme_figure.png") -> None:
    P = bipanto.PAPER_PARAMS
    u = np.linspace(2.5, 50.0, 20)
    fig, axes = plt.subplots(
        1, 3, figsize=(13, 4.2), dpi=110, gridspec_kw={"width_ratios": [1.25, 1.25, 1.3]}
    )
    a1 = bipanto.simulate("A1", P, u)
    net = bipanto.preset("A1").network
    for ax, k in zip(axes[:2], (9, 19)):
        x = a1.positions[k]
        stretch = bar_length(x[net.bars]) / net.l0
        ax.add_collection(LineCollection(net.X[net.bars], colors="0.85", lw=0.6))
        lc = LineCollection(x[net.bars], array=stretch, cmap="coolwarm", lw=0.9)
        lc.set_clim(0.98, 1.02)
        ax.add_collection(lc)
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set_title(f"A1 bias extension, u = {a1.displacement[k]:.0f} mm")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
    fig.colorbar(lc, ax=axes[1], label="bar stretch l/l0", shrink=0.8)
    for name in bipanto.experiments.PRESETS:
        r = a1 if name == "A1" else bipanto.simulate(name, P, u)
        axes[2].plot(r.displacement, r.force, "-o", ms=3, label=name)
    axes[2].set_xlabel("displacement u [mm]")
    axes[2].set_ylabel("force F [N]")
    axes[2].set_title("five tests, paper stiffnesses")
    axes[2].grid(alpha=0.3)
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
