"""Render job run in a subprocess by test_render.py (a GL crash kills only this process).

Usage: ``python render_job.py OUTDIR``. Builds a small synthetic recording
(shapes.csv + a photograph with an extent sidecar), renders an overlay and a
Fig. 10 grid, and prints a JSON summary with the pixel positions the test
checks.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np


def world_to_pixel(xy, center, half_h, size):
    """Pixel (col, row) of world points for the parallel camera of render._fit_camera."""
    w, h = size
    scale = h / (2.0 * half_h)  # pixels per mm
    col = (np.asarray(xy)[:, 0] - center[0]) * scale + w / 2
    row = h / 2 - (np.asarray(xy)[:, 1] - center[1]) * scale
    return np.column_stack([col, row])


def main(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    import bipanto
    from bipanto.experiments import build
    from bipanto.experiments.recordings import read_shapes
    from bipanto.plotting import render

    exp = build("S23", "extension", 2, 3)
    net = exp.network
    res = bipanto.simulate(exp, bipanto.PAPER_PARAMS, [2.0, 4.0, 6.0, 8.0])
    x = res.positions[-1]
    rec = out / "data" / "S23"
    rec.mkdir(parents=True)
    rows = [
        f"{u:g},{i},{j},{p[0]:.6f},{p[1]:.6f}"
        for k, u in enumerate(res.displacement)
        for i in range(3)
        for j in range(4)
        for p in [res.positions[k][net.vertex(i, j)] + [0.2, -0.1]]
    ]
    (rec / "shapes.csv").write_text("displacement_mm,row,col,x_mm,y_mm\n" + "\n".join(rows) + "\n")
    # a photograph spanning a known extent, with a green block near the sheet's upper-left
    # corner (inside the rendered frame; a flipped texture would put it lower-left)
    ext = (-10.0, 70.0, -10.0, 44.0)
    fig = plt.figure(figsize=(4.0, 2.7), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.axis("off")
    ax.add_collection(LineCollection(x[net.bars], colors="k", lw=1))
    ax.add_patch(plt.Rectangle((0.0, 24.0), 10.0, 10.0, color=(0.0, 0.8, 0.0), zorder=0))
    fig.savefig(rec / "image_8.png")
    plt.close(fig)
    (rec / "image_8.json").write_text(json.dumps({"extent_mm": list(ext)}))
    (rec / "image_4.png").write_bytes((rec / "image_8.png").read_bytes())  # no sidecar

    size = (640, 480)
    tracked = read_shapes(rec / "shapes.csv").at(8.0)
    t0 = time.perf_counter()
    info = render.render_overlay(
        net,
        x,
        out / "overlay.png",
        field="stretch",
        image=rec / "image_8.png",
        tracked=tracked,
        size=size,
        point_size=12.0,
        padding=0.0,
    )
    t_overlay = time.perf_counter() - t0
    # the camera framing render_panels used (see render._fit_camera, padding 0)
    b = render.Panel(net, x, dic=tracked.xy).bounds()
    w, h = b[1] - b[0], b[3] - b[2]
    strip = render.BAR_STRIP
    half_h = 0.5 * max(h, w / (size[0] * (1 - strip) / size[1]))
    panel_w = 2 * half_h * size[0] / size[1]
    center = (0.5 * (b[0] + b[1]) + 0.5 * strip * panel_w, 0.5 * (b[2] + b[3]))
    mid = 0.5 * (x[net.bars[:, 0]] + x[net.bars[:, 1]])
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        grid = render.deformed_shapes(
            [exp],
            [4.0, 8.0],
            out / "fig10.png",
            data=out / "data",
            results={exp.name: res},
            panel_size=(320, 240),
        )
    t_grid = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "overlay": str(info.path),
                "size": info.size,
                "seconds": t_overlay,
                "rms_mm": info.panels[0]["rms_mm"],
                "bar_pixels": world_to_pixel(mid, center, half_h, size).tolist(),
                "dic_pixels": world_to_pixel(tracked.xy, center, half_h, size).tolist(),
                "green_pixel": world_to_pixel([[5.0, 29.0]], center, half_h, size).tolist()[0],
                "mirror_pixel": world_to_pixel([[5.0, 5.0]], center, half_h, size).tolist()[0],
                "grid": str(grid.path),
                "grid_size": grid.size,
                "grid_seconds": t_grid,
                "grid_panels": grid.panels,
                "warnings": [str(w.message) for w in caught],
            }
        )
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
