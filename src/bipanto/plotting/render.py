"""Off-screen pyvista renders: simulated deformed shapes over the experiment.

A *panel* draws the bars of one simulated state as lines coloured by a field
(:mod:`bipanto.io.fields`: ``stretch``, ``strain``, ``energy``, ``layer`` ...),
the measured (DIC) vertex positions of ``shapes.csv`` as markers and, when
there is one, the photograph ``image_<u>.png`` as a textured quad behind them,
placed by its pixel → mm map (:mod:`bipanto.io.shapes` documents the sidecar
convention). :func:`render_panels` puts panels on a grid in one image;
:func:`deformed_shapes` is the paper's Fig. 10 — deformed shapes of experiments
at chosen displacements against the experiment — in one call.

Headless use: VTK needs an off-screen OpenGL. On Debian, ``apt-get install
libosmesa6`` and ``VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow``; when no
``DISPLAY`` is set, the variable is not set yet and libOSMesa is found, this
module sets it before the first render. Without a working GL, VTK may kill
the interpreter (a segfault, not a Python error): run renders of untrusted
set-ups in a subprocess.

Coordinates: the view looks down the z axis at the specimen plane, x to the
right and y up, with a parallel projection, so millimetres are to scale.
"""

from __future__ import annotations

import ctypes.util
import math
import os
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.fields import FIELD_UNITS, bar_field
from ..lattice.network import SpringNetwork

#: fraction of a panel's width kept for the colour bar
BAR_STRIP = 0.14


class RenderError(ValueError):
    """A render cannot be produced (missing pyvista, bad panel data)."""


def configure_offscreen() -> None:
    """Select VTK's OSMesa window when there is no display (see module docstring)."""
    if (
        sys.platform.startswith("linux")
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ
        and ctypes.util.find_library("OSMesa")
    ):
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkOSOpenGLRenderWindow"


def _pyvista():
    configure_offscreen()
    try:
        import pyvista
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("rendering needs pyvista: pip install 'bipanto[render]'") from err
    return pyvista


@dataclass
class Panel:
    """One picture: a simulated state, optionally over measured points and a photograph.

    Attributes
    ----------
    network
        The spring network.
    positions
        Simulated node positions ``(n_nodes, 2)``, mm.
    values
        Colour value per bar ``(m,)`` (``None``: one plain colour).
    dic
        Measured points ``(k, 2)``, mm, drawn as markers.
    image
        Photograph (PNG) drawn behind the lines.
    image_affine
        Its pixel → mm map ``(2, 3)`` (:func:`bipanto.io.shapes.image_affine`).
    title
        Text in the panel's upper-left corner.
    """

    network: SpringNetwork
    positions: np.ndarray
    values: np.ndarray | None = None
    dic: np.ndarray | None = None
    image: Path | None = None
    image_affine: np.ndarray | None = None
    title: str = ""
    info: dict = field(default_factory=dict)

    def bounds(self) -> np.ndarray:
        """``[xmin, xmax, ymin, ymax]`` of what the panel draws, mm (photo excluded)."""
        pts = [self.positions]
        if self.dic is not None and len(self.dic):
            pts.append(self.dic)
        p = np.concatenate(pts)
        return np.array([p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()])


@dataclass(frozen=True)
class RenderInfo:
    """What a render produced.

    Attributes
    ----------
    path : Path
        The PNG written.
    size : (width, height)
        Image size, pixels.
    seconds : float
        Wall time of building and rendering the scene.
    panels : list of dict
        Per panel: title, bars, tracked points, RMS distance (mm) between the
        tracked points and the simulated vertices, photograph used.
    """

    path: Path
    size: tuple[int, int]
    seconds: float
    panels: list[dict]


def _lines(pv, network: SpringNetwork, positions: np.ndarray, z: float = 0.0):
    pts = np.column_stack([positions, np.full(len(positions), z)])
    bars = network.bars
    cells = np.column_stack([np.full(len(bars), 2), bars]).ravel()
    return pv.PolyData(pts, lines=cells)


def _picture(pv, image: Path, affine: np.ndarray, z: float):
    from ..io.shapes import image_corners, image_size

    w, h = image_size(image)
    c = image_corners(affine, w, h)  # top-left, top-right, bottom-right, bottom-left
    quad = pv.PolyData(np.column_stack([c, np.full(4, z)]), faces=[4, 0, 1, 2, 3])
    # VTK's PNG reader puts the image's top row at t = 1
    quad.active_texture_coordinates = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    return quad, pv.read_texture(str(image))


def _grid(panels) -> list[list[Panel | None]]:
    if not panels:
        raise RenderError("nothing to render: no panels")
    if isinstance(panels[0], Panel):
        return [list(panels)]
    width = max(len(r) for r in panels)
    return [list(r) + [None] * (width - len(r)) for r in panels]


def render_panels(
    panels: Sequence[Panel] | Sequence[Sequence[Panel | None]],
    path: str | os.PathLike,
    *,
    panel_size: tuple[int, int] = (800, 600),
    label: str = "",
    clim: tuple[float, float] | None = None,
    cmap: str = "viridis",
    line_width: float = 3.0,
    point_size: float = 9.0,
    padding: float = 0.06,
    background: str = "white",
    same_scale: bool = True,
) -> RenderInfo:
    """Render panels on a grid (rows × columns) into one PNG, off-screen.

    Parameters
    ----------
    panels
        A flat list (one row) or a list of rows; ``None`` leaves a cell empty.
    path
        Output PNG, written atomically.
    panel_size
        ``(width, height)`` of one panel in pixels; the image is
        ``(columns · width, rows · height)``.
    label
        Colour-bar title (field name and unit).
    clim
        Colour limits shared by all panels; default the range of all values.
    cmap
        Matplotlib colour map name.
    line_width, point_size
        Bar width and marker size, pixels.
    padding
        Margin around the drawn shape, as a fraction of its size.
    background
        Background colour.
    same_scale
        Draw every panel at the same millimetres per pixel (the scale that fits
        the largest panel), so that shapes compare by size; else each panel is
        framed on its own.

    Returns
    -------
    RenderInfo
    """
    pv = _pyvista()
    grid = _grid(list(panels))
    nr, nc = len(grid), len(grid[0])
    size = (int(panel_size[0]) * nc, int(panel_size[1]) * nr)
    vals = [p.values for row in grid for p in row if p is not None and p.values is not None]
    if clim is None and vals:
        allv = np.concatenate([np.asarray(v, float) for v in vals])
        allv = allv[np.isfinite(allv)]
        if allv.size:
            lo, hi = float(allv.min()), float(allv.max())
            clim = (
                (lo, hi)
                if hi > lo
                else (lo - 0.5 * max(abs(lo), 1e-6), hi + 0.5 * max(abs(hi), 1e-6))
            )
    t0 = time.perf_counter()
    plotter = pv.Plotter(shape=(nr, nc), off_screen=True, window_size=list(size), border=False)
    info = []
    # the colour bar goes to the top-right panel (else the first with values); every
    # panel keeps its right strip free so that all panels frame the sheet alike
    coloured = [
        (i, j)
        for i, row in enumerate(grid)
        for j, p in enumerate(row)
        if p is not None and p.values is not None
    ]
    bar_at = (0, nc - 1) if (0, nc - 1) in coloured else (coloured[0] if coloured else None)
    strip = BAR_STRIP if coloured else 0.0
    scale = None
    if same_scale:
        scale = max(
            _half_height(p.bounds(), panel_size, padding, strip)
            for row in grid
            for p in row
            if p is not None
        )
    try:
        for i, row in enumerate(grid):
            for j, panel in enumerate(row):
                plotter.subplot(i, j)
                plotter.set_background(background)
                if panel is None:
                    continue
                info.append(
                    _draw_panel(
                        pv,
                        plotter,
                        panel,
                        clim,
                        cmap,
                        label,
                        line_width,
                        point_size,
                        show_bar=(i, j) == bar_at,
                    )
                )
                plotter.enable_parallel_projection()
                plotter.view_xy()
                _fit_camera(plotter, panel.bounds(), panel_size, padding, strip, scale)
        parent = Path(path)
        with atomic_path(parent) as tmp:
            plotter.screenshot(str(tmp), window_size=list(size))
    finally:
        plotter.close()
    return RenderInfo(Path(path), size, time.perf_counter() - t0, info)


def _draw_panel(
    pv, plotter, panel: Panel, clim, cmap, label, line_width, point_size, show_bar: bool
) -> dict:
    net = panel.network
    x = np.asarray(panel.positions, dtype=float)
    if x.shape != (net.n_nodes, 2):
        raise RenderError(f"panel positions must be ({net.n_nodes}, 2), got {x.shape}")
    lines = _lines(pv, net, x, z=0.0)
    if panel.values is not None:
        v = np.asarray(panel.values, dtype=float).reshape(-1)
        if v.shape != (len(net.bars),):
            raise RenderError(f"panel values need one per bar ({len(net.bars)}), got {v.shape}")
        lines.cell_data["field"] = v
        plotter.add_mesh(
            lines,
            scalars="field",
            cmap=cmap,
            clim=clim,
            line_width=line_width,
            nan_color="lightgrey",
            show_scalar_bar=show_bar,
            scalar_bar_args={
                "title": label or "field",
                "vertical": True,
                "position_x": 1.0 - 0.8 * BAR_STRIP,
                "position_y": 0.12,
                "width": 0.35 * BAR_STRIP,
                "height": 0.76,
                "color": "black",
                "fmt": "%.4g",
                "title_font_size": 14,
                "label_font_size": 12,
            },
            lighting=False,
        )
    else:
        plotter.add_mesh(lines, color="navy", line_width=line_width, lighting=False)
    out = {
        "title": panel.title,
        "bars": int(len(net.bars)),
        "points": 0,
        "rms_mm": None,
        "image": str(panel.image) if panel.image else None,
        **panel.info,
    }
    if panel.image is not None:
        if panel.image_affine is None:
            raise RenderError(f"{panel.image}: a photograph needs its pixel->mm map")
        quad, tex = _picture(pv, Path(panel.image), np.asarray(panel.image_affine), z=-1.0)
        plotter.add_mesh(quad, texture=tex, lighting=False)
    if panel.dic is not None and len(panel.dic):
        d = np.asarray(panel.dic, dtype=float).reshape(-1, 2)
        plotter.add_points(
            np.column_stack([d, np.full(len(d), 0.5)]),
            color="crimson",
            point_size=point_size,
            render_points_as_spheres=True,
            lighting=False,
        )
        out["points"] = int(len(d))
    if panel.title:
        plotter.add_text(panel.title, position="upper_left", font_size=10, color="black")
    return out


def _half_height(bounds: np.ndarray, panel_size, padding: float, strip: float) -> float:
    """Half the world height (mm) a parallel camera needs to frame ``bounds``."""
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    w = max(xmax - xmin, 1e-9)
    h = max(ymax - ymin, 1e-9)
    aspect = panel_size[0] * (1.0 - strip) / panel_size[1]
    return 0.5 * max(h, w / aspect) * (1.0 + 2.0 * padding)


def _fit_camera(
    plotter,
    bounds: np.ndarray,
    panel_size,
    padding: float,
    strip: float = 0.0,
    half_h: float | None = None,
) -> None:
    """Parallel camera on the xy plane framing ``bounds`` in the panel, left of ``strip``.

    ``strip`` is the fraction of the panel width kept free on the right (colour
    bar); ``half_h`` (mm) imposes the scale, else the tightest one is used.
    """
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    w, h = max(xmax - xmin, 1e-9), max(ymax - ymin, 1e-9)
    if half_h is None:
        half_h = _half_height(bounds, panel_size, padding, strip)
    # world width of the whole panel; shift the centre so the drawing sits left of the strip
    panel_w = 2.0 * half_h * panel_size[0] / panel_size[1]
    cam = plotter.camera
    cx, cy = 0.5 * (xmin + xmax) + 0.5 * strip * panel_w, 0.5 * (ymin + ymax)
    cam.focal_point = (cx, cy, 0.0)
    cam.position = (cx, cy, 10.0 * max(w, h) + 10.0)
    cam.up = (0.0, 1.0, 0.0)
    cam.parallel_scale = half_h
    plotter.renderer.ResetCameraClippingRange()


def render_overlay(
    network: SpringNetwork,
    positions: np.ndarray,
    path: str | os.PathLike,
    *,
    field: str | None = "stretch",
    values: np.ndarray | None = None,
    params: Mapping[str, float] | None = None,
    dic: np.ndarray | None = None,
    image: str | os.PathLike | None = None,
    image_extent: tuple[float, float, float, float] | None = None,
    tracked=None,
    size: tuple[int, int] = (1600, 1200),
    title: str = "",
    **kwargs,
) -> RenderInfo:
    """Render one simulated state, coloured by a field, over measured data.

    Parameters
    ----------
    network
        The spring network.
    positions
        Simulated node positions ``(n_nodes, 2)``, mm.
    path
        Output PNG.
    field
        Bar field to colour by (``stretch``, ``strain``, ``energy`` (needs
        ``params``), ``layer``, ``family``); ``None`` for one plain colour.
    values
        Explicit colour values per bar (overrides ``field``).
    params
        Stiffnesses, for ``field="energy"``.
    dic
        Measured points ``(k, 2)`` mm; or give ``tracked``
        (:class:`~bipanto.experiments.recordings.Shapes` at one displacement), whose
        positions are used.
    image
        Photograph; its pixel → mm map is ``image_extent`` or its JSON sidecar.
    size
        Image size ``(width, height)``, pixels.
    title
        Panel title.
    **kwargs
        Passed to :func:`render_panels` (``clim``, ``cmap``, ``line_width`` ...).
    """
    from ..io.shapes import image_affine

    if values is None and field is not None:
        values = bar_field(network, positions, field, params=params)
    if dic is None and tracked is not None:
        dic = tracked.xy
    aff = None
    if image is not None:
        aff = image_affine(image, tracked, image_extent)
    panel = Panel(
        network,
        np.asarray(positions, float),
        values,
        dic,
        None if image is None else Path(image),
        aff,
        title,
    )
    if tracked is not None:
        panel.info["rms_mm"] = _rms(network, positions, tracked)
    label = kwargs.pop("label", _label(field) if values is not None else "")
    return render_panels([panel], path, panel_size=size, label=label, **kwargs)


def _label(field: str | None) -> str:
    if not field:
        return "value"
    unit = FIELD_UNITS.get(field, "")
    return f"{field} [{unit}]" if unit else field


def _rms(network: SpringNetwork, positions: np.ndarray, tracked) -> float:
    """RMS distance (mm) between tracked points and the simulated vertices."""
    ids = tracked.nodes(network)
    d = np.asarray(positions)[ids] - tracked.xy
    return float(math.sqrt(np.mean(np.sum(d * d, axis=1)))) if len(ids) else float("nan")


def deformed_shapes(
    experiments: Sequence[str],
    displacements: Sequence[float],
    path: str | os.PathLike,
    *,
    params: Mapping[str, float] | None = None,
    data: str | os.PathLike | None = None,
    results: Mapping[str, object] | None = None,
    field: str = "stretch",
    steps: int = 20,
    panel_size: tuple[int, int] = (800, 600),
    tol: float = 1e-6,
    **kwargs,
) -> RenderInfo:
    """The paper's Fig. 10: simulated deformed shapes against the experiment.

    One row per experiment, one column per displacement. Each panel shows the
    simulated sheet at that displacement coloured by ``field`` and, when the
    recording ``data/<experiment>/`` has them, the measured vertex positions
    (``shapes.csv``) and the photograph (``image_<u>.png``) of that
    displacement. A photograph whose pixel → mm map is missing (no sidecar, see
    :mod:`bipanto.io.shapes`) is left out with a warning.

    Parameters
    ----------
    experiments
        Preset names (``"A1"`` ...).
    displacements
        Displacements to show, mm (> 0).
    path
        Output PNG.
    params
        Stiffnesses (default: the paper's identified values).
    data
        A data set directory holding one recording directory per experiment.
    results
        Already simulated paths by experiment name
        (:class:`~bipanto.solver.result.PathResult`); their states must include
        the requested displacements. Missing ones are simulated.
    field
        Bar field to colour by.
    steps
        Equilibria on the simulated path up to the largest displacement (the
        requested displacements are added to it).
    panel_size
        Pixels per panel.
    tol
        Tolerance (mm) for matching displacements of states, shapes and images.
    **kwargs
        Passed to :func:`render_panels`.
    """
    from ..experiments import PAPER_PARAMS
    from ..experiments.recordings import read_shapes
    from ..io.shapes import ShapesError, image_affine, image_at
    from ..simulate import as_experiment, simulate

    us = np.asarray(sorted(float(u) for u in displacements))
    if us.size == 0 or np.any(us <= 0) or not np.all(np.isfinite(us)):
        raise RenderError("displacements must be positive finite numbers (mm)")
    params = dict(params or PAPER_PARAMS)
    rows = []
    for name in experiments:
        exp = as_experiment(name)
        res = (results or {}).get(exp.name)
        if res is None:
            path_u = np.union1d(us[-1] * np.arange(1, steps + 1) / steps, us)
            res = simulate(exp, params, path_u)
        rec = Path(data) / exp.name if data is not None else None
        shapes = None
        if rec is not None and (rec / "shapes.csv").is_file():
            shapes = read_shapes(rec / "shapes.csv")
        row = []
        for u in us:
            k = np.flatnonzero(np.isclose(res.displacement, u, rtol=0.0, atol=tol))
            if not k.size:
                raise RenderError(
                    f"{exp.name}: no simulated state at u = {u:g} mm "
                    f"(the path ends at {res.displacement[-1]:g} mm)"
                )
            x = res.positions[k[0]]
            tracked = shapes.at(u, tol) if shapes is not None else None
            img = image_at(rec, u, tol) if rec is not None else None
            aff = None
            if img is not None:
                try:
                    aff = image_affine(img, tracked)
                except ShapesError as err:  # a photo without a usable mapping: leave it out
                    warnings.warn(f"{err}; drawing without the photograph", stacklevel=2)
                    img = None
            panel = Panel(
                exp.network,
                x,
                bar_field(exp.network, x, field, params=res.params or params),
                None if tracked is None else tracked.xy,
                img,
                aff,
                f"{exp.name}  u = {u:g} mm",
            )
            panel.info.update(
                {
                    "experiment": exp.name,
                    "displacement_mm": float(u),
                    "force_N": float(res.force[k[0]]),
                }
            )
            if tracked is not None:
                panel.info["rms_mm"] = _rms(exp.network, x, tracked)
            row.append(panel)
        rows.append(row)
    kwargs.setdefault("label", _label(field))
    return render_panels(rows, path, panel_size=panel_size, **kwargs)
