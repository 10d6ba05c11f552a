"""Testing-machine exports -> force, crosshead displacement and time in N, mm, s.

:func:`read_machine` detects the layout from the content (never the file
name): encoding, separator and decimal mark (:mod:`.text`), then the table
of the curve and its layout (:mod:`.mts`, :mod:`.instron`, :mod:`.zwick`),
then the channels (:mod:`.channels`) and units (:mod:`.units`). A column
map (``time=Zeit,displacement=Weg:mm,force=3:kN``) reads any other
delimited file. Values are checked before anything is written: time never
goes backwards, magnitudes fit their units.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import instron, mts, zwick
from .channels import ROLES, pick, unit_of
from .errors import ImportFormatError
from .text import Table, decode, not_recognised, sniff, split_lines, tables
from .units import PLAUSIBLE, parse_unit, split_name_unit

#: layouts in the order they are tried: (name, detector)
LAYOUTS = (
    (instron.BLUEHILL, instron.detect),
    (zwick.TESTXPERT, zwick.detect),
    (mts.SERIES_793, mts.detect_793),
    (mts.TESTSUITE, mts.detect_testsuite),
)
GENERIC = "generic delimited (column map)"
_QUANTITY = {"time": "time", "displacement": "length", "force": "force"}
_CANONICAL = {"time": "s", "displacement": "mm", "force": "N"}


@dataclass(frozen=True, eq=False)
class MachineRecord:
    """A machine's force record in N, mm, s, with what was detected.

    Attributes
    ----------
    path
        The export read.
    layout
        Detected layout (e.g. ``"Instron Bluehill"``).
    encoding, separator, decimal
        Text encoding, cell separator and decimal mark found.
    displacement : (n,) mm
        Crosshead (machine) displacement, as recorded (not zeroed).
    force : (n,) N
    time : (n,) s or None
        Test time, non-decreasing; None when the export has no time channel.
    columns
        Role -> ``(column name, unit as written)``.
    lines : (n,) int
        1-based file line of each sample.
    preamble
        Metadata lines above the table.
    notes
        What was skipped or converted (one line each).
    sha256
        Checksum of the file's bytes.
    """

    path: Path
    layout: str
    encoding: str
    separator: str
    decimal: str
    displacement: np.ndarray
    force: np.ndarray
    time: np.ndarray | None
    columns: dict[str, tuple[str, str]]
    lines: np.ndarray
    preamble: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    sha256: str = ""

    def report(self) -> str:
        """What was detected, a few lines of text."""
        sep = {"\t": "tab", ";": "semicolon", ",": "comma"}.get(self.separator, self.separator)
        cols = ", ".join(f"{r} = {n!r} [{u}]" for r, (n, u) in self.columns.items())
        out = [
            f"machine: {self.path.name}: {self.layout}; {self.encoding}, {sep}-separated, "
            f"decimal {self.decimal!r}; {self.displacement.size} samples",
            f"  columns: {cols}",
        ]
        if self.time is not None:
            out.append(
                f"  time {self.time[0]:.4g} … {self.time[-1]:.4g} s, displacement "
                f"{self.displacement.min():.4g} … {self.displacement.max():.4g} mm, "
                f"|force| ≤ {np.abs(self.force).max():.4g} N"
            )
        out += [f"  note: {n}" for n in self.notes]
        return "\n".join(out)


def parse_columns(spec: str) -> dict[str, tuple[str, str | None]]:
    """``"time=Zeit,displacement=2:mm,force=Kraft:kN"`` -> role -> (column, unit or None)."""
    out: dict[str, tuple[str, str | None]] = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        role, eq, col = item.partition("=")
        role = role.strip().lower()
        if not eq or role not in ROLES or not col.strip():
            raise ImportFormatError(
                f"--columns: {item!r} must look like role=column[:unit] with role one of "
                f"{', '.join(ROLES)} (column: a name or a 1-based number)"
            )
        name, _, unit = col.partition(":")
        if unit and parse_unit(unit) is None:
            raise ImportFormatError(f"--columns: unknown unit {unit!r} in {item!r}")
        out[role] = (name.strip(), unit.strip() or None)
    for role in ("displacement", "force"):
        if role not in out:
            raise ImportFormatError(f"--columns: no {role}= given (need displacement and force)")
    return out


def read_machine(
    path: str | Path, columns: str | dict[str, tuple[str, str | None]] | None = None
) -> MachineRecord:
    """Read a testing machine's export.

    Parameters
    ----------
    path
        MTS, Instron or ZwickRoell export, or any delimited text with ``columns``.
    columns
        Column map (see :func:`parse_columns`); overrides detection.

    Raises
    ------
    ImportFormatError
        One line naming the file: unrecognised layout (first lines seen,
        layouts tried), missing channel or unit, time going backwards, a
        magnitude that contradicts its unit.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise ImportFormatError(f"{p}: cannot be read: {err.strerror or err}") from None
    text, encoding = decode(data, p)
    lines = split_lines(text)
    sep, decimal = sniff(lines)
    tried = [name for name, _ in LAYOUTS]
    if not sep:
        raise not_recognised(p, lines, [t + " (no delimited numeric rows)" for t in tried])
    found = [t for t in tables(lines, sep, decimal) if len(t.data) >= 2]
    cmap = parse_columns(columns) if isinstance(columns, str) else columns
    if cmap:
        table = max(found, key=lambda t: len(t.data), default=None)
        if table is None:
            raise not_recognised(p, lines, [GENERIC + " (no numeric rows)"])
        layout, idx, units = GENERIC, _mapped(p, table, cmap), {}
        units = {r: cmap[r][1] for r in cmap if cmap[r][1]}
    else:
        layout, table, why = _detect(found, lines)
        if table is None:
            raise not_recognised(p, lines, [f"{n} ({w})" for n, w in why])
        idx, units = pick(table.names, table.units), {}
        missing = [r for r in ("displacement", "force") if r not in idx]
        if missing:
            raise ImportFormatError(
                f"{p}: {layout} table at line {table.header_line} has no "
                f"{' or '.join(missing)} channel among {', '.join(map(repr, table.names))}; "
                "give --columns time=...,displacement=...,force=..."
            )
    return _record(p, data, layout, encoding, sep, decimal, table, idx, units)


def _detect(found: list[Table], lines: list[str]):
    """``(layout, table, reasons)``: the longest table a layout accepts."""
    why: list[tuple[str, str]] = []
    if not found:
        return None, None, [(n, "no table of at least two numeric rows") for n, _ in LAYOUTS]
    ranked = sorted(found, key=lambda t: -len(t.data))
    for name, detect in LAYOUTS:
        reasons = []
        for t in ranked:
            if "displacement" not in pick(t.names, t.units):
                reasons.append("no displacement channel")
                continue
            r = detect(lines, t)
            if r is None:
                return name, t, why
            reasons.append(r)
        why.append((name, reasons[0]))
    return None, None, why


def _mapped(p: Path, t: Table, cmap) -> dict[str, int]:
    idx = {}
    folded = [n.strip().lower() for n in t.names]
    for role, (col, _) in cmap.items():
        if col.isdigit() and 1 <= int(col) <= len(t.names):
            idx[role] = int(col) - 1
        elif col.strip().lower() in folded:
            idx[role] = folded.index(col.strip().lower())
        else:
            raise ImportFormatError(
                f"{p}: --columns {role}={col}: no such column (columns at line "
                f"{t.header_line}: {', '.join(map(repr, t.names))}; or give 1..{len(t.names)})"
            )
    return idx


def _record(p, data, layout, encoding, sep, decimal, t: Table, idx, units) -> MachineRecord:
    notes: list[str] = []
    vals, cols = {}, {}
    for role, j in idx.items():
        unit = units.get(role) or unit_of(t.names[j], t.units[j] if t.units else None)
        if unit is None:
            raise ImportFormatError(
                f"{p}: column {t.names[j]!r} ({role}) has no unit; give "
                f"--columns {role}={t.names[j].strip()}:{_CANONICAL[role]} (or its unit)"
            )
        q, factor = parse_unit(unit)
        if q != _QUANTITY[role]:
            raise ImportFormatError(
                f"{p}: column {t.names[j]!r} is in {unit}, not a {_QUANTITY[role]} unit "
                f"for {role}; give --columns {role}=COLUMN:UNIT"
            )
        vals[role] = t.data[:, j] * factor
        cols[role] = (split_name_unit(t.names[j])[0], unit.strip("()[] "))
        if factor != 1.0:
            notes.append(f"{role}: {unit.strip('()[] ')} -> {_CANONICAL[role]} (x {factor:g})")
    keep = np.isfinite(vals["displacement"]) & np.isfinite(vals["force"])
    if "time" in vals:
        keep &= np.isfinite(vals["time"])
    if not keep.all():
        notes.append(f"{int((~keep).sum())} rows with missing values skipped")
    if keep.sum() < 2:
        raise ImportFormatError(f"{p}: fewer than two complete samples in the table")
    lines = t.lines[keep]
    u, f = vals["displacement"][keep], vals["force"][keep]
    time = vals["time"][keep] if "time" in vals else None
    if t.repeats:
        notes.append(f"header repeated {t.repeats} times inside the data (skipped)")
    if time is None:
        notes.append("no time channel: DIC frames cannot be matched by time")
    else:
        _check_time(p, time, lines, cols["time"][0])
    _check_magnitudes(p, u, f, time, cols)
    _check_preamble(p, t.preamble, f, cols)
    return MachineRecord(
        path=p,
        layout=layout,
        encoding=encoding,
        separator=sep,
        decimal=decimal,
        displacement=u,
        force=f,
        time=time,
        columns=cols,
        lines=lines,
        preamble=tuple(t.preamble),
        notes=tuple(notes),
        sha256=hashlib.sha256(data).hexdigest(),
    )


def _check_time(p: Path, time: np.ndarray, lines: np.ndarray, name: str) -> None:
    back = np.flatnonzero(np.diff(time) < 0)
    if back.size:
        k = back[0]
        raise ImportFormatError(
            f"{p}, line {lines[k + 1]}: time goes backwards ({time[k + 1]:g} s after "
            f"{time[k]:g} s on line {lines[k]}) in column {name!r}; if that is not the "
            "test time, give --columns time=...,displacement=...,force=..."
        )


def _check_magnitudes(p: Path, u, f, time, cols) -> None:
    checks = [("displacement", np.abs(u - u[0]).max(), "length", "mm")]
    checks.append(("force", np.abs(f).max(), "force", "N"))
    if time is not None:
        checks.append(("time", float(time[-1] - time[0]), "time", "s"))
    for role, value, q, canon in checks:
        lo, hi = PLAUSIBLE[q]
        if value > hi:
            name, unit = cols[role]
            raise ImportFormatError(
                f"{p}: column {name!r} is labelled {unit} but reaches {value:.4g} {canon}, "
                f"implausible for a {role}: the units row contradicts the values; give "
                f"--columns {role}={name}:UNIT with the right unit"
            )
    if time is not None and time[-1] > time[0]:
        span = float(np.abs(u - u[0]).max())
        rate = span / float(time[-1] - time[0])
        if span > 0 and not 1e-6 <= rate <= 50.0:
            (tn, tu), (dn, du) = cols["time"], cols["displacement"]
            raise ImportFormatError(
                f"{p}: crosshead rate {rate:.3g} mm/s ({dn!r} in {du} over {tn!r} in {tu}) "
                "is implausible: a units row contradicts the values; give "
                "--columns time=NAME:UNIT,displacement=NAME:UNIT,force=NAME:UNIT"
            )


#: ``key,"value",unit`` / ``key: value unit`` of a preamble line: the value and its unit
_PRE_NUMBER = re.compile(
    r'[,;:\t]\s*"?([+-]?[\d.,]+(?:[eE][+-]?\d+)?)"?\s*[,;\t ]\s*\(?([^,;\t)]+)\)?\s*$'
)


def _check_preamble(p: Path, preamble: list[str], f: np.ndarray, cols) -> None:
    """A stated maximum force that disagrees with the curve by ~1000: a wrong force unit."""
    fmax = float(np.abs(f).max())
    for ln in preamble:
        key = ln.lower()
        if not (("max" in key) and any(w in key for w in ("load", "force", "kraft", "fmax"))):
            continue
        if " at " in key or "strain" in key or "stress" in key:
            continue
        m = _PRE_NUMBER.search(ln)
        if not m:
            continue
        unit = parse_unit(m.group(2))
        txt = m.group(1)
        txt = txt.replace(",", ".") if txt.count(",") == 1 and "." not in txt else txt
        try:
            stated = float(txt.replace(",", "")) * unit[1] if unit and unit[0] == "force" else None
        except ValueError:
            stated = None
        if stated and fmax > 0 and not 0.2 < fmax / stated < 5:
            ratio = fmax / stated
            if abs(math.log10(ratio) - round(math.log10(ratio))) < 0.2:
                name, u = cols["force"]
                raise ImportFormatError(
                    f"{p}: the preamble states {ln.strip()!r} but column {name!r} in {u} "
                    f"reaches {fmax:.4g} N ({ratio:.3g} times): the units row contradicts the "
                    f"values; give --columns force={name}:UNIT with the right unit"
                )
