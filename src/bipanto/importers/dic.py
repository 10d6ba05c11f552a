"""DIC exports -> :class:`~.tracks.Tracks` (a file or a directory of files).

The layout of each file is detected from its content (DICe, VIC-2D/3D CSV,
ARAMIS stage table, GOM point table); in a directory, files no layout
reads (images, the analysis input) are skipped and counted. Frames are
ordered by the frame number the content (ARAMIS stage index, DICe ``FRAME``)
or the file name's trailing number gives.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np

from . import dice, gom, vic
from .errors import ImportFormatError, head_lines
from .text import decode, split_lines
from .tracks import Tracks, assemble

#: (name, detector, reader) in the order tried
LAYOUTS = (
    (dice.LAYOUT, dice.detect, dice.read),
    (vic.LAYOUT, vic.detect, vic.read),
    (gom.STAGE_TABLE, gom.detect_stage, gom.read_stage),
    (gom.POINT_TABLE, gom.detect_points, gom.read_points),
)
_BINARY = {".tif", ".tiff", ".png", ".jpg", ".jpeg", ".bmp", ".cine", ".avi", ".xml", ".h5"}


def _natural(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def _read_one(p: Path):
    """``(content, sha256)`` of a file, or ``(reasons, None)`` if no layout reads it."""
    data = p.read_bytes()
    text, _ = decode(data, p)
    lines = split_lines(text)
    why = []
    for name, detect, read in LAYOUTS:
        r = detect(lines)
        if r is None:
            return read(p, lines), hashlib.sha256(data).hexdigest()
        why.append(f"{name} ({r})")
    return (lines, why), None


def read_dic(path: str | Path) -> Tracks:
    """Read a DIC export: one file, or a directory of per-frame or per-point files.

    Raises
    ------
    ImportFormatError
        One line naming the file or directory, the first lines seen and the
        layouts tried, when nothing is recognised.
    """
    p = Path(path)
    if not p.exists():
        raise ImportFormatError(f"{p}: no such file or directory")
    files = (
        sorted((f for f in p.iterdir() if f.is_file() and not f.name.startswith(".")), key=_natural)
        if p.is_dir()
        else [p]
    )
    parts, used, sha, skipped, last = [], [], {}, 0, None
    for f in files:
        if f.suffix.lower() in _BINARY and p.is_dir():
            skipped += 1
            continue
        try:
            content, digest = _read_one(f)
        except ImportFormatError:
            if not p.is_dir():
                raise
            skipped += 1
            continue
        if digest is None:
            last = (f, *content)
            skipped += 1
            continue
        if isinstance(content, Tracks):  # a point table holds the whole recording
            return _with(content, [f], {str(f): digest}, skipped)
        parts.append(content)
        used.append(f)
        sha[str(f)] = digest
    if not parts:
        if last is None:
            raise ImportFormatError(f"{p}: no DIC export files in the directory")
        f, lines, why = last
        raise ImportFormatError(
            f"{f}: not a recognised DIC export (first lines: {head_lines(lines)}); "
            f"layouts tried: {'; '.join(why)}"
        )
    tracks = assemble(parts, used, sha, p)
    return _with(tracks, used, sha, skipped)


def _with(t: Tracks, files, sha, skipped: int) -> Tracks:
    notes = t.notes + ((f"{skipped} other files skipped",) if skipped else ())
    if np.all(~np.isfinite(t.reference).all(axis=1)):
        raise ImportFormatError(f"{files[0]}: every tracked point is invalid")
    return Tracks(
        t.layout, t.unit, t.y_down, t.ids, t.reference, t.frames, t.xy, t.time, t.force,
        t.displacement, tuple(files), dict(sha), notes,
    )  # fmt: skip
