"""Tracked points: what every DIC reader produces.

A DIC export gives, per point, its reference position and its position in
each frame (pixels or mm, in the camera's orientation); a lost point is NaN.
The readers (:mod:`.dice`, :mod:`.vic`, :mod:`.gom`) return one
:class:`FrameData` per per-frame file or one :class:`PointData` per
per-point file; :func:`assemble` joins them into :class:`Tracks`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ImportFormatError


@dataclass(frozen=True, eq=False)
class FrameData:
    """One frame of all points (a DICe subset file, a VIC CSV, an ARAMIS table)."""

    layout: str
    unit: str
    y_down: bool
    ids: list
    reference: np.ndarray  # (p, 2)
    current: np.ndarray  # (p, 2), NaN: lost
    frame: int | None = None
    time: float | None = None
    force: float | None = None
    displacement: float | None = None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class PointData:
    """All frames of one point (a DICe point-tracking file)."""

    layout: str
    unit: str
    y_down: bool
    frames: np.ndarray  # (f,)
    reference: np.ndarray  # (2,)
    current: np.ndarray  # (f, 2)
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Tracks:
    """Tracked points of a DIC recording.

    Attributes
    ----------
    layout
        Detected layout (``"DICe"``, ``"VIC-3D CSV (mm)"``...).
    unit
        ``"px"`` or ``"mm"``.
    y_down
        The export's y axis points down (image convention).
    ids : (p,)
        Point identifiers as exported.
    reference : (p, 2)
        Reference (undeformed) positions, ``unit``.
    frames : (f,) int
        Frame (stage) numbers, increasing.
    xy : (f, p, 2)
        Positions per frame, ``unit``; NaN where the point was lost.
    time : (f,) s or None
        Frame times, when the export has them.
    force, displacement : (f,) or None
        Machine signals the DIC system recorded with each frame (ARAMIS).
    files
        The files read.
    sha256
        File -> checksum.
    notes
        What was skipped (lost points, unreadable files).
    """

    layout: str
    unit: str
    y_down: bool
    ids: tuple
    reference: np.ndarray
    frames: np.ndarray
    xy: np.ndarray
    time: np.ndarray | None = None
    force: np.ndarray | None = None
    displacement: np.ndarray | None = None
    files: tuple[Path, ...] = ()
    sha256: dict[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def n_points(self) -> int:
        """Number of tracked points p."""
        return len(self.ids)

    def lost(self) -> np.ndarray:
        """(f, p) bool: point lost in frame."""
        return ~np.isfinite(self.xy).all(axis=2)

    def report(self) -> str:
        """What was read, a few lines."""
        out = [
            f"dic: {self.layout}; {len(self.files)} file(s), {self.frames.size} frames, "
            f"{self.n_points} points, {self.unit}, y {'down' if self.y_down else 'up'}",
        ]
        n_lost = int(self.lost().sum())
        if n_lost:
            out.append(f"  {n_lost} lost point positions (SIGMA = -1 or empty)")
        out += [f"  note: {n}" for n in self.notes]
        return "\n".join(out)


def assemble(parts: list, files: list[Path], sha: dict[str, str], where: Path) -> Tracks:
    """Join per-frame or per-point file contents into :class:`Tracks`."""
    kinds = {type(p) for p in parts}
    layouts = {p.layout for p in parts}
    if len(kinds) > 1 or len({(p.unit, p.y_down) for p in parts}) > 1:
        raise ImportFormatError(
            f"{where}: the DIC files mix layouts ({', '.join(sorted(layouts))}); "
            "give a directory holding one export"
        )
    notes = tuple(n for p in parts for n in p.notes)
    first = parts[0]
    if isinstance(first, PointData):
        frames = np.unique(np.concatenate([p.frames for p in parts]))
        xy = np.full((frames.size, len(parts), 2), np.nan)
        for k, p in enumerate(parts):
            xy[np.searchsorted(frames, p.frames), k] = p.current
        ref = np.array([p.reference for p in parts])
        ids = tuple(range(1, len(parts) + 1))
        return Tracks(
            first.layout, first.unit, first.y_down, ids, ref, frames, xy,
            files=tuple(files), sha256=sha, notes=notes,
        )  # fmt: skip
    order = sorted(
        range(len(parts)), key=lambda k: (parts[k].frame is None, parts[k].frame or 0, k)
    )
    parts = [parts[k] for k in order]
    files = [files[k] for k in order]
    ids = list(dict.fromkeys(i for p in parts for i in p.ids))
    pos = {i: k for k, i in enumerate(ids)}
    ref = np.full((len(ids), 2), np.nan)
    xy = np.full((len(parts), len(ids), 2), np.nan)
    for f, p in enumerate(parts):
        at = np.array([pos[i] for i in p.ids], int)
        xy[f, at] = p.current
        fill = at[~np.isfinite(ref[at]).all(axis=1)]
        ref[fill] = p.reference[np.isin(at, fill)]
    frames = np.array([p.frame if p.frame is not None else k for k, p in enumerate(parts)])
    if np.any(np.diff(frames) <= 0):
        raise ImportFormatError(f"{where}: two DIC files carry the same frame number")

    def signal(name):
        v = [getattr(p, name) for p in parts]
        return None if any(x is None for x in v) else np.array(v, float)

    return Tracks(
        first.layout, first.unit, first.y_down, tuple(ids), ref, frames, xy,
        time=signal("time"), force=signal("force"), displacement=signal("displacement"),
        files=tuple(files), sha256=sha, notes=notes,
    )  # fmt: skip
