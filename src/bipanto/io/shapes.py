"""Photographs (``image_<u>.png``) of a recording and their pixel → mm mapping.

(``shapes.csv``, the tracked vertex positions, is read by
:func:`bipanto.experiments.recordings.read_shapes`.)

Photographs and their pixel → mm mapping
----------------------------------------
``image_<u>.png`` shows the specimen at displacement ``u`` (mm; ``image_25.png``,
``image_25.0.png`` and ``image_25.000.png`` all mean 25 mm). To place it under
a drawing, an optional JSON sidecar ``image_<u>.json`` beside it says how its
pixels map to specimen millimetres. Pixel coordinates ``(px, py)`` are
continuous: ``(0, 0)`` is the top-left *corner* of the image, ``px`` grows to
the right and ``py`` downwards, ``(width, height)`` is the bottom-right corner.
One of these keys is used (first found):

``"extent_mm": [xmin, xmax, ymin, ymax]``
    The image spans this axis-aligned rectangle (its top edge at ``ymax``).
``"control_points": [[px, py, x_mm, y_mm], ...]``
    At least 3 non-collinear correspondences; an affine map is fitted by least
    squares (handles rotation, shear and unequal scales).
``"vertices": [[row, col, px, py], ...]``
    At least 3 cell vertices picked in the photograph; their millimetre
    positions are the *measured* ones of ``shapes.csv`` at the same
    displacement (never the simulated ones, which would align the picture to
    the model by construction).

Without a sidecar, an explicit extent must be given by the caller.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np


class ShapesError(ValueError):
    """An image or its sidecar file is malformed."""


_IMAGE = re.compile(r"^image_([-+0-9.eE]+)\.png$")


def find_images(directory: str | os.PathLike) -> dict[float, Path]:
    """All ``image_<u>.png`` of a recording directory by displacement ``u`` (mm)."""
    out = {}
    d = Path(directory)
    if not d.is_dir():
        return out
    for f in sorted(d.iterdir()):
        m = _IMAGE.match(f.name)
        if m:
            try:
                out[float(m.group(1))] = f
            except ValueError:
                continue
    return out


def image_at(directory: str | os.PathLike, u: float, tol: float = 1e-6) -> Path | None:
    """The photograph of displacement ``u`` (± ``tol`` mm) in ``directory``, or ``None``."""
    for key, f in find_images(directory).items():
        if math.isclose(key, u, rel_tol=0.0, abs_tol=tol):
            return f
    return None


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """``(width, height)`` in pixels of a PNG, read from its header."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ShapesError(f"{path}: not a PNG file")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def affine_from_extent(extent: tuple[float, float, float, float], width: int, height: int):
    """Pixel → mm affine map ``A (2, 3)`` of an image spanning ``(xmin, xmax, ymin, ymax)``."""
    xmin, xmax, ymin, ymax = (float(v) for v in extent)
    if not (xmax > xmin and ymax > ymin):
        raise ShapesError(f"extent must have xmax > xmin and ymax > ymin, got {extent}")
    return np.array([[(xmax - xmin) / width, 0.0, xmin], [0.0, -(ymax - ymin) / height, ymax]])


def affine_from_points(pixels: np.ndarray, mm: np.ndarray) -> np.ndarray:
    """Least-squares affine map ``A (2, 3)`` with ``mm ≈ A @ [px, py, 1]``."""
    pix = np.asarray(pixels, dtype=float).reshape(-1, 2)
    x = np.asarray(mm, dtype=float).reshape(-1, 2)
    if len(pix) < 3 or len(pix) != len(x):
        raise ShapesError("an affine image alignment needs at least 3 point pairs")
    G = np.column_stack([pix, np.ones(len(pix))])
    if np.linalg.matrix_rank(G) < 3:
        raise ShapesError("image alignment points are collinear")
    A, *_ = np.linalg.lstsq(G, x, rcond=None)
    return A.T


def image_affine(
    image: str | os.PathLike,
    tracked=None,
    extent: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """Pixel → mm map of a photograph: explicit ``extent``, else its JSON sidecar.

    Parameters
    ----------
    image
        ``image_<u>.png``.
    tracked
        Measured points at the image's displacement, anything with
        ``position(row, col)`` (a :class:`~bipanto.experiments.recordings.Shapes`),
        for a ``"vertices"`` sidecar.
    extent
        ``(xmin, xmax, ymin, ymax)`` mm; overrides the sidecar.

    Returns
    -------
    numpy.ndarray
        ``A (2, 3)``: ``[x, y] = A @ [px, py, 1]`` (mm).
    """
    w, h = image_size(image)
    if extent is not None:
        return affine_from_extent(extent, w, h)
    side = Path(image).with_suffix(".json")
    if not side.is_file():
        raise ShapesError(
            f"{image}: no pixel->mm mapping; add {side.name} with 'extent_mm', "
            "'control_points' or 'vertices', or pass an extent"
        )
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ShapesError(f"{side}: {err}") from None
    if "extent_mm" in meta:
        return affine_from_extent(tuple(meta["extent_mm"]), w, h)
    if "control_points" in meta:
        cp = np.asarray(meta["control_points"], dtype=float).reshape(-1, 4)
        return affine_from_points(cp[:, :2], cp[:, 2:])
    if "vertices" in meta:
        if tracked is None:
            raise ShapesError(f"{side}: 'vertices' alignment needs shapes.csv at this displacement")
        v = np.asarray(meta["vertices"], dtype=float).reshape(-1, 4)
        mm = np.array([tracked.position(int(i), int(j)) for i, j in v[:, :2]])
        return affine_from_points(v[:, 2:], mm)
    raise ShapesError(f"{side}: needs one of 'extent_mm', 'control_points', 'vertices'")


def image_corners(affine: np.ndarray, width: int, height: int) -> np.ndarray:
    """Millimetre positions of the image corners: top-left, top-right, bottom-right, bottom-left."""
    pix = np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]])
    return pix @ affine[:, :2].T + affine[:, 2]
