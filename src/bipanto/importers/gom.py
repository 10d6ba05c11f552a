"""GOM / ZEISS ARAMIS exports: stage tables and the point-component table.

An ARAMIS stage table ("nodemap") has ``#`` metadata (``key : value``,
signals as ``force : value_element : 14985.6``), then a commented header
``#  ID; x_undef [mm]; y_undef [mm]; ...; u [mm]; v [mm]; ...`` and
semicolon-separated rows, one file per stage, Latin-1 bytes. The point
table holds every stage of every point in one file: ``Stage; ID; X; Y;
dX; dY`` (``X, Y`` either the reference or the current position: the
content tells which). Millimetres, y up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .channels import fold
from .errors import ImportFormatError
from .text import cells, sniff, to_number
from .tracks import FrameData, Tracks
from .units import split_name_unit

STAGE_TABLE = "GOM/ZEISS ARAMIS stage table"
POINT_TABLE = "GOM point table"
_STAGE = ("stage", "stufe", "stage index", "stufe index")
_ID = ("id", "point", "punkt", "name", "point id")
_TIME = ("time", "zeit", "stage time", "t")


def _hash_header(lines: list[str]) -> tuple[int, list[str]] | None:
    for k, ln in enumerate(lines[:400]):
        if ln.startswith("#") and ";" in ln:
            names = [split_name_unit(c)[0] for c in cells(ln.lstrip("# "), ";")]
            if "ID" in names and "x_undef" in names:
                return k, names
    return None


def detect_stage(lines: list[str]) -> str | None:
    """None if the text is an ARAMIS stage table, else why not."""
    if not lines or not lines[0].startswith("#"):
        return "no '#' metadata"
    return None if _hash_header(lines) else "no '# ID; x_undef [mm]; ...' header"


def _metadata(lines: list[str]) -> dict[str, str]:
    meta = {}
    for ln in lines:
        if not ln.startswith("#"):
            break
        parts = [p.strip() for p in ln.lstrip("# ").split(":")]
        if len(parts) >= 2 and parts[0] and ";" not in ln:
            meta.setdefault(parts[0].lower(), parts[-1])
    return meta


def read_stage(path: Path, lines: list[str]) -> FrameData:
    """Parse one ARAMIS stage table (see :func:`detect_stage`)."""
    k, names = _hash_header(lines)
    col = {n: j for j, n in enumerate(names)}
    need = ["ID", "x_undef", "y_undef", "u", "v"]
    if any(n not in col for n in need):
        raise ImportFormatError(f"{path}: ARAMIS header lacks {', '.join(need)}")
    rows = []
    for ln in lines[k + 1 :]:
        if not ln.strip() or ln.startswith("#"):
            continue
        vals = [to_number(c, ".") for c in cells(ln, ";")]
        rows.append([np.nan if v is None else v for v in vals[: len(names)]])
    a = np.array(rows, float)
    if a.ndim != 2 or a.shape[0] == 0:
        raise ImportFormatError(f"{path}: ARAMIS stage table has no data rows")
    ref = a[:, [col["x_undef"], col["y_undef"]]]
    cur = ref + a[:, [col["u"], col["v"]]]
    meta = _metadata(lines)

    def num(key):
        try:
            return float(meta[key])
        except (KeyError, ValueError):
            return None

    stage = num("current_stage_index")
    time = num("time") if num("time") is not None else num("current_stage_relative_date")
    return FrameData(
        STAGE_TABLE, "mm", False, [int(i) for i in a[:, col["ID"]]], ref, cur,
        None if stage is None else int(stage), time, num("force"), num("displacement"),
    )  # fmt: skip


def _point_columns(names: list[str]) -> dict[str, int] | None:
    f = [fold(split_name_unit(n)[0]) for n in names]
    out = {}
    for role, words in (("stage", _STAGE), ("id", _ID)):
        hit = [j for j, n in enumerate(f) if n in words]
        if not hit:
            return None
        out[role] = hit[0]
    for role in ("x", "y", "dx", "dy"):
        if role not in f:
            return None
        out[role] = f.index(role)
    t = [j for j, n in enumerate(f) if n in _TIME]
    if t:
        out["time"] = t[0]
    return out


def detect_points(lines: list[str]) -> str | None:
    """None if the text is a GOM point table, else why not."""
    for ln in lines[:50]:
        if ln.strip() and not ln.startswith("#"):
            sep, _ = sniff(lines)
            if sep and _point_columns(cells(ln, sep)):
                return None
            return "no Stage; ID; X; Y; dX; dY header"
    return "empty"


def read_points(path: Path, lines: list[str]) -> Tracks:
    """Parse a GOM point table (see :func:`detect_points`) into tracks."""
    sep, dec = sniff(lines)
    body = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    c = _point_columns(cells(body[0], sep))
    rows = []
    for ln in body[1:]:
        vals = [to_number(x, dec) for x in cells(ln, sep)]
        rows.append([np.nan if v is None else v for v in vals])
    a = np.array(rows, float)
    stages = np.unique(a[:, c["stage"]]).astype(int)
    ids = list(dict.fromkeys(a[:, c["id"]].astype(int).tolist()))
    pos = {i: k for k, i in enumerate(ids)}
    X = np.full((stages.size, len(ids), 2), np.nan)
    D = np.full_like(X, np.nan)
    s_at = np.searchsorted(stages, a[:, c["stage"]].astype(int))
    p_at = np.array([pos[int(i)] for i in a[:, c["id"]]])
    X[s_at, p_at] = a[:, [c["x"], c["y"]]]
    D[s_at, p_at] = a[:, [c["dx"], c["dy"]]]
    # X is the reference when it stays put while dX grows, else the current position
    spread_x = np.nanmax(np.nanstd(X, axis=0))
    spread_ref = np.nanmax(np.nanstd(X - D, axis=0))
    current = spread_x > spread_ref
    ref_all = X - D if current else X
    ref = np.nanmedian(ref_all, axis=0)
    xy = X if current else X + D
    time = None
    if "time" in c:
        time = np.full(stages.size, np.nan)
        time[s_at] = a[:, c["time"]]
    note = f"X, Y are the {'current' if current else 'reference'} positions (from the content)"
    return Tracks(
        POINT_TABLE, "mm", False, tuple(ids), ref, stages, xy, time=time,
        files=(path,), notes=(note,),
    )  # fmt: skip
