"""Validation of recording files: ``experiment.toml``, ``force.csv``, ``shapes.csv``.

Each reader appends every :class:`Problem` it finds (file, then line or key) to
a list and returns ``None`` when the file is unusable, so that
:func:`~bipanto.experiments.recordings.load_dataset` can report all problems of
all recordings at once in one :class:`RecordingError`. Nothing is built here:
absurd specimens (too many cells, ε in the wrong unit) are refused from the
numbers alone.
"""

from __future__ import annotations

import csv
import difflib
import io
import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .experiment import KINDS, PAPER_PIVOT

FORCE_COLUMNS = ("displacement_mm", "force_N")
SHAPE_COLUMNS = ("displacement_mm", "row", "col", "x_mm", "y_mm")
#: optional column of force.csv and shapes.csv: samples in time order (cycles allowed)
TIME_COLUMN = "time_s"
#: largest specimen a recording may describe (rows × columns), checked before anything
#: is built (the same limit as :data:`bipanto.lattice.bipantographic.MAX_CELLS`)
MAX_CELLS = 1_000_000
#: plausible half cell diagonal ε, mm: outside, the value is most likely in another unit
EPS_RANGE_MM = (0.1, 1000.0)


@dataclass(frozen=True)
class Problem:
    """One validation problem: ``file``, then ``line`` (1-based) or ``key``."""

    file: str
    message: str
    line: int | None = None
    key: str | None = None

    def __str__(self) -> str:
        where = f", line {self.line}" if self.line is not None else ""
        where += f", key {self.key!r}" if self.key is not None else ""
        return f"{self.file}{where}: {self.message}"


class RecordingError(ValueError):
    """Invalid recording(s). ``problems`` lists every problem found (≥ 1)."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        head = str(self.problems[0])
        more = len(self.problems) - 1
        text = (
            head
            if not more
            else head
            + f" (and {more} more problem(s))\n"
            + "\n".join(str(p) for p in self.problems[1:])
        )
        super().__init__(text)

    def one_line(self) -> str:
        """All problems joined on one line (for command-line messages)."""
        return "; ".join(str(p) for p in self.problems)


def _get(
    tbl: dict, key: str, kinds: tuple, P: list, fname: str, required: bool, default: Any = None
) -> Any:
    node: Any = tbl
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            if required:
                P.append(Problem(fname, "required key is missing", key=key))
            return default
        node = node[part]
    if not isinstance(node, kinds) or (isinstance(node, bool) and bool not in kinds):
        what = {
            int: "an integer",
            float: "a number",
            str: "a string",
            bool: "true or false",
            list: "an array",
            dict: "a table",
        }
        names = " or ".join(
            dict.fromkeys(what[k] for k in kinds if k is not int or float not in kinds)
        )
        P.append(Problem(fname, f"must be {names}, got {node!r}", key=key))
        return default
    return node


def read_toml(path: Path, P: list[Problem]) -> dict[str, Any] | None:
    """The fields of a :class:`Recording` from ``experiment.toml``, or None (problems added)."""
    fn = str(path)
    if not path.exists():
        P.append(Problem(fn, "file is missing (every recording needs experiment.toml)"))
        return None
    try:
        t = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        m = re.search(r"line (\d+)", str(err))
        P.append(Problem(fn, f"not valid TOML: {err}", line=int(m.group(1)) if m else None))
        return None
    except OSError as err:
        P.append(Problem(fn, f"cannot be read: {err.strerror or err}"))
        return None
    n0 = len(P)
    num = (int, float)
    out: dict[str, Any] = {
        "name": _get(t, "name", (str,), P, fn, True),
        "rows": _get(t, "specimen.rows", (int,), P, fn, True),
        "columns": _get(t, "specimen.columns", (int,), P, fn, True),
        "eps_mm": _get(t, "specimen.eps_mm", num, P, fn, True),
        "beta_deg": float(_get(t, "specimen.beta_deg", num, P, fn, False, 30.0)),
        "kind": _get(t, "test.kind", (str,), P, fn, True),
        "reinforced": _get(t, "test.reinforced", (bool,), P, fn, False, False),
        "provenance": _get(t, "provenance", (dict,), P, fn, False, {}),
    }
    checks = [
        ("name", "must not be empty", out["name"] is not None and not out["name"].strip()),
        ("specimen.rows", "must be >= 1", out["rows"] is not None and out["rows"] < 1),
        ("specimen.columns", "must be >= 1", out["columns"] is not None and out["columns"] < 1),
        (
            "specimen.eps_mm",
            "must be a positive finite length (mm)",
            out["eps_mm"] is not None and not (math.isfinite(out["eps_mm"]) and out["eps_mm"] > 0),
        ),
        (
            "specimen.beta_deg",
            "must lie strictly between 0 and 90 degrees",
            not 0.0 < out["beta_deg"] < 90.0,
        ),
    ]
    for key, msg, bad in checks:
        if bad:
            P.append(Problem(fn, msg, key=key))
    r, c, e = out["rows"], out["columns"], out["eps_mm"]
    if r is not None and c is not None and r >= 1 and c >= 1 and r * c > MAX_CELLS:
        key = "specimen.rows" if r >= c else "specimen.columns"
        P.append(
            Problem(
                fn,
                f"rows x columns = {r} x {c} = {r * c:.3g} cells exceeds the "
                f"limit of {MAX_CELLS:.0e} cells (a real specimen has far fewer)",
                key=key,
            )
        )
    lo, hi = EPS_RANGE_MM
    if e is not None and math.isfinite(e) and 0 < e < lo:
        P.append(
            Problem(
                fn,
                f"{e:g} mm is implausibly small for a half cell diagonal: it "
                f"looks like metres ({e:g} m = {e * 1000:g} mm); give ε in mm",
                key="specimen.eps_mm",
            )
        )
    elif e is not None and math.isfinite(e) and e > hi:
        P.append(
            Problem(
                fn,
                f"{e:g} mm is implausibly large for a half cell diagonal: it "
                f"looks like micrometres ({e:g} µm = {e / 1000:g} mm); give ε in mm",
                key="specimen.eps_mm",
            )
        )
    if out["kind"] is not None and out["kind"] not in KINDS:
        P.append(
            Problem(
                fn,
                f"unknown test kind {out['kind']!r}; expected one of {', '.join(KINDS)}",
                key="test.kind",
            )
        )
    piv = _get(t, "test.pivot_mm", (list,), P, fn, False, list(PAPER_PIVOT))
    if len(piv) != 2 or not all(
        isinstance(v, num) and not isinstance(v, bool) and math.isfinite(v) for v in piv
    ):
        P.append(Problem(fn, f"must be two finite numbers (mm), got {piv!r}", key="test.pivot_mm"))
        piv = list(PAPER_PIVOT)
    out["pivot_mm"] = (float(piv[0]), float(piv[1]))
    lv = _get(t, "test.load_vertex", (list,), P, fn, False, None)
    if lv is not None:
        if len(lv) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in lv):
            P.append(
                Problem(fn, f"must be two integers [row, col], got {lv!r}", key="test.load_vertex")
            )
            lv = None
        elif (
            out["rows"] is not None
            and out["columns"] is not None
            and not (0 <= lv[0] <= out["rows"] and 0 <= lv[1] <= out["columns"])
        ):
            P.append(
                Problem(
                    fn,
                    f"vertex {lv} is outside the {out['rows']}x{out['columns']}-cell specimen",
                    key="test.load_vertex",
                )
            )
        lv = tuple(lv) if lv is not None else None
    out["load_vertex"] = lv
    known = {
        "name": None,
        "specimen": {"rows", "columns", "eps_mm", "beta_deg"},
        "test": {"kind", "reinforced", "pivot_mm", "load_vertex"},
        "provenance": None,
    }
    extra = {k: v for k, v in t.items() if k not in known}
    for tbl in ("specimen", "test"):
        if isinstance(t.get(tbl), dict):
            rest = {k: v for k, v in t[tbl].items() if k not in known[tbl]}
            if rest:
                extra[tbl] = rest
    out["extra"] = extra
    _misspelled(t, known, P, n0)
    if out["eps_mm"] is not None:
        out["eps_mm"] = float(out["eps_mm"])
    return out if len(P) == n0 else None


def _misspelled(t: dict, known: dict, P: list[Problem], n0: int) -> None:
    """Point missing required keys to unknown keys of the same table that look alike."""
    for k in range(n0, len(P)):
        p = P[k]
        if p.key is None or p.message != "required key is missing":
            continue
        tbl, _, name = p.key.rpartition(".")
        node = t.get(tbl) if tbl else t
        if not isinstance(node, dict):
            continue
        allowed = known.get(tbl) if tbl else set(known)
        unknown = [u for u in node if u not in (allowed or ())]
        close = difflib.get_close_matches(name, unknown, n=1, cutoff=0.75)
        if close:
            P[k] = replace(
                p, message=f"required key is missing (found {close[0]!r}: misspelled {name!r}?)"
            )


def read_table(
    path: Path, columns: tuple[str, ...], P: list[Problem], optional: tuple[str, ...] = ()
):
    """Rows of a CSV with exactly ``columns`` (any order) as float arrays, or None.

    Columns named in ``optional`` may be in the header too; the array then has
    ``columns`` followed by the present optional ones (in ``optional`` order).
    """
    fn = str(path)
    if not path.exists():
        P.append(Problem(fn, "file is missing"))
        return None
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        P.append(Problem(fn, f"not UTF-8 text: {err}"))
        return None
    except OSError as err:
        P.append(Problem(fn, f"cannot be read: {err.strerror or err}"))
        return None
    lines = _csv_rows(text, fn, P)
    if lines is None:
        return None
    if not lines:
        P.append(Problem(fn, f"empty file (expected header {','.join(columns)})", line=1))
        return None
    hline, header = lines[0]
    header = [h.strip() for h in header]
    absent = [c for c in optional if c not in header]
    columns = (*columns, *(c for c in optional if c in header))
    missing = [c for c in columns if c not in header]
    extra = [h for h in header if h not in columns]
    dup = sorted({h for h in header if header.count(h) > 1})
    if missing or extra or dup:
        msg = "; ".join(
            m
            for m in (
                f"missing column(s) {', '.join(missing)}" if missing else "",
                f"extra column(s) {', '.join(extra)}" if extra else "",
                f"duplicate column(s) {', '.join(dup)}" if dup else "",
            )
            if m
        )
        P.append(
            Problem(
                fn,
                f"bad header ({msg}); expected {','.join(columns)}" + _header_hint(header, missing),
                line=hline,
            )
        )
        return None
    order = [header.index(c) for c in columns]
    data, n0 = [], len(P)
    for ln, row in lines[1:]:
        if len(row) != len(columns):
            present = [c for c in optional if c in columns]
            hint = ""
            if len(row) == len(columns) + 1 and absent:
                hint = (
                    f" (a {absent[0]} column on some rows only? name it in the header "
                    "and give it on every row)"
                )
            elif len(row) == len(columns) - 1 and present:
                hint = f" (the header names {present[0]}: every row needs a {present[0]} cell)"
            P.append(Problem(fn, f"expected {len(columns)} cells, got {len(row)}{hint}", line=ln))
            continue
        vals = []
        for c, k in zip(columns, order):
            cell = row[k].strip()
            if not cell and c in optional:
                P.append(
                    Problem(
                        fn,
                        f"column {c} is empty (a {c} column must give a value on every row)",
                        line=ln,
                    )
                )
                break
            try:
                v = float(cell)
            except ValueError:
                P.append(Problem(fn, f"column {c}: {cell!r} is not a number", line=ln))
                break
            if not math.isfinite(v):
                P.append(Problem(fn, f"column {c}: {cell!r} is not a finite number", line=ln))
                break
            vals.append(v)
        else:
            data.append((ln, vals))
        if len(P) - n0 >= 20:
            P.append(Problem(fn, "too many problems; stopped reading", line=ln))
            return None
    if len(P) > n0:
        return None
    if not data:
        P.append(Problem(fn, "no data rows after the header", line=hline))
        return None
    return np.array([ln for ln, _ in data]), np.array([v for _, v in data], float)


def _csv_rows(text: str, fn: str, P: list[Problem]) -> list[tuple[int, list[str]]] | None:
    """Non-blank CSV records with the (1-based) line each starts on, or None (problem added)."""
    reader = csv.reader(io.StringIO(text))
    out, start = [], 1
    try:
        for row in reader:
            if any(c.strip() for c in row):
                out.append((start, row))
            start = reader.line_num + 1
    except csv.Error as err:
        P.append(Problem(fn, f"not readable as CSV: {err}", line=start))
        return None
    return out


def _header_hint(header: list[str], missing: list[str]) -> str:
    """Why a header may be wrong: another unit, another separator."""
    if len(header) == 1 and re.search(r"[;\t|]", header[0]):
        return " (columns must be separated by commas)"
    hints = []
    for want in missing:
        stem, _, unit = want.rpartition("_")
        for h in header:
            hs, _, hu = h.rpartition("_")
            if hs.lower() == stem.lower() and hu != unit:
                hints.append(
                    f"{h} is in {hu or 'no unit'}, the format needs {want} "
                    f"(convert the values to {unit})"
                )
    return f" ({'; '.join(hints)})" if hints else ""


def read_force(path: Path, P: list[Problem]):
    """``(displacement, force, time)`` of a ``force.csv``, or three ``None`` (problems added).

    Without a ``time_s`` column ``time`` is ``None`` and displacements must
    increase strictly; with it the samples are in time order (time increasing
    strictly) and the displacement may repeat and reverse (:func:`check_cycles`).
    """
    got = read_table(path, FORCE_COLUMNS, P, optional=(TIME_COLUMN,))
    if got is None:
        return None, None, None
    lines, a = got
    fn, u = str(path), a[:, 0]
    t = a[:, 2].copy() if a.shape[1] > 2 else None
    n0 = len(P)
    if u[0] < 0:
        P.append(
            Problem(
                fn, f"displacement {u[0]:g} mm is negative (records start at 0)", line=int(lines[0])
            )
        )
    if t is None:
        for k in np.flatnonzero(np.diff(u) <= 0)[:10]:
            what = "duplicate displacement" if u[k + 1] == u[k] else "decreasing displacement"
            P.append(
                Problem(
                    fn,
                    f"{what} {u[k + 1]:g} mm after {u[k]:g} mm on line {lines[k]} "
                    "(displacements must increase strictly; a record with repeated values "
                    f"or unloading needs a {TIME_COLUMN} column)",
                    line=int(lines[k + 1]),
                )
            )
    else:
        for k in np.flatnonzero(np.diff(t) <= 0)[:10]:
            P.append(
                Problem(
                    fn,
                    f"column {TIME_COLUMN}: {t[k + 1]:g} s after {t[k]:g} s on line {lines[k]} "
                    "(time must increase strictly)",
                    line=int(lines[k + 1]),
                )
            )
    if len(P) == n0 and (u.size < 2 or u.max() <= 0):
        P.append(Problem(fn, "need at least two samples reaching a displacement > 0"))
    if len(P) == n0 and t is not None:
        check_cycles(fn, lines, u, P)
    if len(P) == n0 and not np.any(a[:, 1] != 0):
        P.append(
            Problem(fn, "column force_N is zero on every line (nothing to fit)", line=int(lines[0]))
        )
    return (u, a[:, 1], t) if len(P) == n0 else (None, None, None)


def check_cycles(fn: str, lines: np.ndarray, u: np.ndarray, P: list[Problem]) -> None:
    """Branch rules of a timed record: it starts by loading, no branch of one sample."""
    from .branches import split_branches

    br = split_branches(u)
    if br.direction[0] < 0:
        P.append(
            Problem(
                fn,
                f"column displacement_mm: the record starts by unloading (from {u[0]:g} mm "
                f"to {u[br.stop[0]]:g} mm); a test starts by loading",
                line=int(lines[0]),
            )
        )
    for b in np.flatnonzero(br.sizes() < 2)[:10]:
        k = int(br.stop[b])
        what = "loading" if br.direction[b] > 0 else "unloading"
        P.append(
            Problem(
                fn,
                f"column displacement_mm: a cycle with one sample ({what} to {u[k]:g} mm "
                f"and straight back, beyond the displacement noise {br.tol:.3g} mm); "
                "a branch needs at least two samples",
                line=int(lines[k]),
            )
        )


def read_shapes(
    path: Path, meta: dict | None, u_max: float, P: list[Problem], t_range: tuple | None = None
) -> tuple | None:
    """``(displacement, row, col, xy, time)`` of a ``shapes.csv``, or None (problems added).

    ``meta`` (the specimen of ``experiment.toml``) bounds row and column; ``None``
    checks only that they are non-negative.

    ``time`` is ``None`` without a ``time_s`` column; with one, frames are told
    apart by time (a displacement may repeat on different branches) and the
    force record must have a time column spanning ``t_range`` (s).
    """
    got = read_table(path, SHAPE_COLUMNS, P, optional=(TIME_COLUMN,))
    if got is None:
        return None
    lines, a = got
    fn, n0 = str(path), len(P)
    t = a[:, 5].copy() if a.shape[1] > 5 else None
    if t is not None and t_range is None:
        P.append(
            Problem(
                fn,
                f"column {TIME_COLUMN} is given but force.csv has none (frames are "
                "matched to the force record by time)",
            )
        )
        return None
    if t is not None:
        lo, hi = t_range
        for ln, tk in zip(lines, t):
            if not lo <= tk <= hi:
                P.append(
                    Problem(
                        fn,
                        f"column {TIME_COLUMN}: {tk:g} s is outside the force record "
                        f"[{lo:g}, {hi:g}] s",
                        line=int(ln),
                    )
                )
    seen: dict[tuple, int] = {}
    for ln, (u, i, j), tk in zip(lines, a[:, :3], t if t is not None else a[:, 0]):
        if not (float(i).is_integer() and float(j).is_integer()):
            P.append(Problem(fn, f"row/col must be integers, got {i:g}, {j:g}", line=int(ln)))
        elif i < 0 or j < 0:
            P.append(Problem(fn, f"row/col must be >= 0, got {i:g}, {j:g}", line=int(ln)))
        elif meta is not None and not (0 <= i <= meta["rows"] and 0 <= j <= meta["columns"]):
            P.append(
                Problem(
                    fn,
                    f"vertex ({i:g}, {j:g}) is outside the {meta['rows']}x"
                    f"{meta['columns']}-cell specimen",
                    line=int(ln),
                )
            )
        if not 0 <= u <= u_max * (1 + 1e-12):
            P.append(
                Problem(
                    fn,
                    f"displacement {u:g} mm is outside the force record [0, {u_max:g}] mm",
                    line=int(ln),
                )
            )
        frame = (tk, i, j)  # the time when given, else the displacement
        if frame in seen:
            at = f"{tk:g} s" if t is not None else f"{u:g} mm"
            P.append(
                Problem(
                    fn, f"vertex ({i:g}, {j:g}) at {at} repeats line {seen[frame]}", line=int(ln)
                )
            )
        seen.setdefault(frame, int(ln))
    if len(P) > n0:
        return None
    return a[:, 0].copy(), a[:, 1].astype(int), a[:, 2].astype(int), a[:, 3:5].copy(), t
