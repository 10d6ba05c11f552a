"""
Export to ParaView and render an overlay
========================================

A load path goes out as an XDMF time series (``.xdmf`` + ``.h5`` beside it)
that ParaView opens directly: apply *Warp By Vector* on ``displacement`` and
colour by ``stretch``, ``energy`` … . Then we draw the simulated sheet over an
experiment — tracked vertex positions (``shapes.csv``) and a photograph
(``image_<u>.png``) — with pyvista off-screen, and build the paper's Fig. 10.

There is no real recording in this repository, so the tutorial fabricates a
small one from the simulation itself (shifted points and a line drawing as the
"photograph"). With real data, point ``data=`` at the data set directory.
"""

# %%
# Settings
# --------
# Files go to ``OUT`` (``_settings.py``); the tests use a shorter path. The
# renders need an off-screen OpenGL (on Debian the ``libosmesa6`` package).
import json

import matplotlib.pyplot as plt
import numpy as np
from _settings import FAST, OUT, show
from matplotlib.collections import LineCollection

import bipanto
from bipanto.experiments.recordings import read_shapes
from bipanto.io.mesh import write_path, write_state
from bipanto.io.xdmf import read_xdmf_series
from bipanto.plotting.render import deformed_shapes, render_overlay

STEPS = 4 if FAST else 20


# %%
# Simulate and export
# -------------------
exp = bipanto.preset("A1")
net = exp.network
u = 50.0 * np.arange(1, STEPS + 1) / STEPS
res = bipanto.simulate(exp, bipanto.PAPER_PARAMS, u)
files = write_path(OUT / "A1.xdmf", net, res)  # + the reference state at u = 0
files += write_state(OUT / "A1_reference.vtu", net)
for f in files:
    print(f"{f.name:22s} {f.stat().st_size / 1024:8.1f} KiB")

# %%
# The bars are in ``A1.xdmf`` (``line`` cells), the hinges in
# ``A1_hinges.xdmf`` (``vertex`` cells at the hinge node); the time value of
# each step is the imposed displacement in mm. Reading it back with meshio:
times, points, cells, steps = read_xdmf_series(OUT / "A1.xdmf")
print("time steps (mm):", times)
disp = steps[-1][0]["displacement"]  # (n_nodes, 3): padded for ParaView
right = net.node_sets["right"]
print(f"right clamp moved by {disp[right, 0].mean():.3f} mm at the last step")

# %%
# In ParaView: *File → Open* ``A1.xdmf`` (reader "Xdmf3ReaderS" or
# "XDMF Reader"), *Filters → Warp By Vector* (vectors: ``displacement``), colour
# by ``stretch``; the play button steps through ``u``. Or script it with
# ``pvpython``.
#
# A synthetic recording
# ---------------------
# Tracked points: the simulated vertices shifted by 0.3 mm. The
# "photograph": a line drawing of the deformed sheet over a known extent,
# with the sidecar ``image_50.json`` that says where the image lies in mm
# (see :mod:`bipanto.io.shapes` for the other ways to align a picture).
rec = OUT / "data" / "A1"
rec.mkdir(parents=True, exist_ok=True)
rows = ["displacement_mm,row,col,x_mm,y_mm"]
for k, uk in enumerate(res.displacement):
    for i in range(net.vertex_ids.shape[0]):
        for j in range(net.vertex_ids.shape[1]):
            p = res.positions[k][net.vertex(i, j)] + [0.3, 0.0]
            rows.append(f"{uk:g},{i},{j},{p[0]:.4f},{p[1]:.4f}")
(rec / "shapes.csv").write_text("\n".join(rows) + "\n")
extent = [-15.0, 215.0, -15.0, 168.0]
fig = plt.figure(figsize=(4.6, 3.66), dpi=100)
ax = fig.add_axes([0, 0, 1, 1])
ax.set_xlim(extent[0], extent[1])
ax.set_ylim(extent[2], extent[3])
ax.axis("off")
fig.patch.set_facecolor("#e8e2d0")
ax.add_collection(LineCollection(res.positions[-1][net.bars], colors="0.2", lw=2.5))
fig.savefig(rec / "image_50.png")
plt.close(fig)
(rec / "image_50.json").write_text(json.dumps({"extent_mm": extent}))

# %%
# Overlay of one state
# --------------------
# Bars coloured by stored energy (N·mm), tracked points as red markers, the
# photograph behind them.
tracked = read_shapes(rec / "shapes.csv").at(50.0)
info = render_overlay(
    net,
    res.positions[-1],
    OUT / "overlay_50.png",
    field="energy",
    params=res.params,
    image=rec / "image_50.png",
    tracked=tracked,
    size=(1200, 900),
)
print(
    f"rendered {info.path.name} in {info.seconds:.2f} s; RMS distance of the tracked "
    f"points to the simulated vertices {info.panels[0]['rms_mm']:.3f} mm"
)
show(info.path)

# %%
# Fig. 10: deformed shapes against the experiment
# -----------------------------------------------
# One row per experiment, one column per displacement; the recording of each
# experiment is looked up as ``data/<name>/``. B1 has no recording here, so
# its panels show the simulation only.
grid = deformed_shapes(
    ["A1", "B1"],
    [25.0, 50.0],
    OUT / "fig10.png",
    data=OUT / "data",
    results={"A1": res},
    panel_size=(560, 420),
)
for p in grid.panels:
    print(f"{p['title']}: F = {p['force_N']:.2f} N, {p['points']} tracked points")
show(grid.path)
