"""Correlated Solutions VIC-2D / VIC-3D CSV exports (one file per frame).

A header of quoted, space-padded names (``"X",  "Y",  "Z",  "U"...``);
``X, Y, Z, U, V, W`` are millimetres in the calibrated system (y up),
``x, y, u, v`` pixels in the image (y down). A point VIC could not
correlate is written as a row of zeros with ``sigma = -1``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .dice import frame_from_name
from .errors import ImportFormatError
from .tracks import FrameData

LAYOUT = "VIC-2D/3D CSV"


def _header(lines: list[str]) -> list[str]:
    row = next(csv.reader([lines[0]], skipinitialspace=True)) if lines else []
    return [c.strip() for c in row]


def detect(lines: list[str]) -> str | None:
    """None if the text is a VIC CSV, else why not."""
    if not lines or '"' not in lines[0]:
        return "no quoted names row"
    h = set(_header(lines))
    if "sigma" not in h or not ({"X", "Y", "U", "V"} <= h or {"x", "y", "u", "v"} <= h):
        return "no sigma with X,Y,U,V or x,y,u,v columns"
    return None


def read(path: Path, lines: list[str]) -> FrameData:
    """Parse one VIC CSV (see :func:`detect`)."""
    head = _header(lines)
    rows = [ln for ln in lines[1:] if ln.strip()]
    try:
        a = np.array([[float(c) for c in ln.split(",")] for ln in rows], float)
    except ValueError as err:
        raise ImportFormatError(f"{path}: VIC rows are not numeric: {err}") from None
    if a.ndim != 2 or a.shape[1] != len(head):
        raise ImportFormatError(f"{path}: VIC rows do not match the {len(head)}-name header")
    col = {h: a[:, k] for k, h in enumerate(head)}
    mm = {"X", "Y", "U", "V"} <= set(head)
    x, y, u, v = ("X", "Y", "U", "V") if mm else ("x", "y", "u", "v")
    ref = np.column_stack([col[x], col[y]])
    cur = ref + np.column_stack([col[u], col[v]])
    lost = col["sigma"] < 0
    cur[lost] = np.nan
    ref[lost] = np.nan  # all-zero rows: the reference position is not known either
    ids = (
        list(zip(col["x"].astype(int), col["y"].astype(int)))
        if "x" in col
        else list(range(len(cur)))
    )
    notes = (f"{path.name}: {int(lost.sum())} invalid rows (sigma = -1)",) if lost.any() else ()
    layout = f"{LAYOUT} ({'mm' if mm else 'pixels'})"
    return FrameData(
        layout, "mm" if mm else "px", not mm, ids, ref, cur, frame_from_name(path), notes=notes
    )
