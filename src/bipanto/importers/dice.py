"""DICe (Digital Image Correlation Engine) solution files.

Every file opens with a ``***`` preamble, then a comma-separated table.
Subset files hold one frame of every subset (``SUBSET_ID``,
``COORDINATE_X``, ``COORDINATE_Y``, ``DISPLACEMENT_X``...); point-tracking
files hold every frame of one point (``FRAME``, ``COORDINATE_X``...).
Coordinates are the reference positions in pixels with (0, 0) at the upper
left corner and y down; the position in a frame is coordinate plus
displacement; ``SIGMA = -1`` marks a point DICe lost.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import ImportFormatError
from .tracks import FrameData, PointData

LAYOUT = "DICe"
_FRAME_IN_NAME = re.compile(r"[_-](\d+)(?:[_-]\d+)?$")


def frame_from_name(path: Path) -> int | None:
    """Frame number in a per-frame file's name (``..._0012.txt``), or None."""
    m = _FRAME_IN_NAME.search(path.stem)
    return int(m.group(1)) if m else None


def detect(lines: list[str]) -> str | None:
    """None if the text is a DICe solution file, else why not."""
    if not lines or not lines[0].startswith("***"):
        return "no '***' preamble"
    if not any(ln.startswith("COORDINATE_X") or ",COORDINATE_X" in ln for ln in lines[:60]):
        return "no COORDINATE_X column"
    return None


def read(path: Path, lines: list[str]) -> FrameData | PointData:
    """Parse one DICe file (see :func:`detect`)."""
    body = [ln for ln in lines if ln.strip() and not ln.startswith("***")]
    head = [c.strip().upper() for c in body[0].split(",")]
    y_down = not any("positive up" in ln.lower() for ln in lines if ln.startswith("***"))
    try:
        a = np.array([[float(c) for c in ln.split(",")] for ln in body[1:]], float)
    except ValueError as err:
        raise ImportFormatError(f"{path}: DICe table is not numeric: {err}") from None
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] != len(head):
        raise ImportFormatError(f"{path}: DICe rows do not match the header {body[0]!r}")
    col = {h: a[:, k] for k, h in enumerate(head)}
    for need in ("COORDINATE_X", "COORDINATE_Y"):
        if need not in col:
            raise ImportFormatError(f"{path}: DICe file has no {need} column")
    ref = np.column_stack([col["COORDINATE_X"], col["COORDINATE_Y"]])
    disp = np.column_stack(
        [col.get("DISPLACEMENT_X", 0 * ref[:, 0]), col.get("DISPLACEMENT_Y", 0 * ref[:, 0])]
    )
    cur = ref + disp
    lost = col["SIGMA"] < 0 if "SIGMA" in col else np.zeros(len(cur), bool)
    cur[lost] = np.nan
    notes = (f"{path.name}: {int(lost.sum())} lost (SIGMA = -1)",) if lost.any() else ()
    if "FRAME" in col:
        frames = col["FRAME"].astype(int)
        return PointData(LAYOUT, "px", y_down, frames, ref[0], cur, notes)
    ids = [int(v) for v in col["SUBSET_ID"]] if "SUBSET_ID" in col else list(range(len(cur)))
    return FrameData(LAYOUT, "px", y_down, ids, ref, cur, frame_from_name(path), notes=notes)
