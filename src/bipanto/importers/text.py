"""Text of exported files: encoding, separators, decimal marks, tables.

Instruments write their exports in the operating system's code page with
its decimal mark, so nothing is assumed: the encoding is found by trying
UTF-8 (with or without BOM), then Windows-1250 or Latin-1 chosen by the
letters they produce; the separator and decimal mark are found from the
data lines; a *table* is a names row, an optional units row and the block
of numeric rows below it. A header repeated inside the block (MTS 793
writes it again every 1024 rows) is skipped and counted.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ImportFormatError, head_lines

#: letters that Windows-1250 gives and Latin-1 does not (Polish, Czech...)
_CP1250_ONLY = set("ąćęłńśźżĄĆĘŁŃŚŹŻčďěňřšťůžČĎĚŇŘŠŤŮŽ")
#: cells meaning "no value" in machine exports
MISSING = {"", "-----", "----", "---", "--", "-", "nan", "NaN", "n/a", "N/A", "#N/A", "inf"}
_NUM_DOT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(\d+,?\d*|,\d+)([eE][+-]?\d+)?$")
_THOUSANDS_DOT = re.compile(r"^[+-]?\d{1,3}(,\d{3})+(\.\d*)?([eE][+-]?\d+)?$")
_THOUSANDS_COMMA = re.compile(r"^[+-]?\d{1,3}(\.\d{3})+(,\d*)?([eE][+-]?\d+)?$")


def decode(data: bytes, path: str | Path) -> tuple[str, str]:
    """``(text, encoding)`` of an export's bytes.

    UTF-16 when the bytes open with its BOM; UTF-8 (a BOM is dropped) when
    the bytes are valid UTF-8; otherwise
    Windows-1250 if it yields Central European letters that Latin-1 would
    show as symbols or control characters, else Latin-1 (which decodes any
    byte, so German umlauts and ``°``/``µ`` come out right).
    """
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):  # Windows "Unicode text"
        try:
            return data.decode("utf-16"), "utf-16"
        except UnicodeDecodeError:
            pass
    if b"\x00" in data[:4096]:
        raise ImportFormatError(
            f"{path}: binary file (NUL bytes; UTF-16 or a native format?) — "
            "export it as text/CSV from the machine software"
        )
    try:
        text = data.decode("utf-8-sig")
        return text, "utf-8-sig" if data.startswith(b"\xef\xbb\xbf") else "utf-8"
    except UnicodeDecodeError:
        pass
    cp = data.decode("cp1250", errors="replace")
    latin = data.decode("latin-1")
    polish = sum(ch in _CP1250_ONLY for ch in cp)
    controls = sum(0x80 <= ord(ch) <= 0x9F for ch in latin)
    if polish and polish >= controls / 2:
        return cp, "cp1250"
    return latin, "latin-1"


def split_lines(text: str) -> list[str]:
    """Lines without their ``\\r\\n`` / ``\\n`` / ``\\r`` ends."""
    return text.splitlines()


def cells(line: str, sep: str) -> list[str]:
    """The cells of one line (double quotes honoured), stripped."""
    try:
        row = next(csv.reader([line], delimiter=sep, quotechar='"', skipinitialspace=True))
    except (csv.Error, StopIteration):
        row = line.split(sep)
    return [c.strip() for c in row]


def to_number(cell: str, decimal: str) -> float | None:
    """The value of one cell, NaN for a "missing" marker, None if not a number.

    ``decimal`` is ``"."`` or ``","``; thousands separators of the other kind
    (``1,234.5`` / ``1.234,5``) are accepted, and so is a decimal comma inside
    e-notation (``1,5E-03``).
    """
    c = cell.strip().replace("\u00a0", "").replace(" ", "")
    if c in MISSING:
        return float("nan")
    if decimal == ".":
        if _NUM_DOT.match(c):
            return float(c)
        if _THOUSANDS_DOT.match(c):
            return float(c.replace(",", ""))
        return None
    if _NUM_COMMA.match(c):
        return float(c.replace(",", "."))
    if _THOUSANDS_COMMA.match(c):
        return float(c.replace(".", "").replace(",", "."))
    if _NUM_DOT.match(c):  # a dot in a decimal-comma file: a mixed export
        return float(c)
    return None


def numeric_row(row: list[str], decimal: str) -> list[float] | None:
    """Values of a data row (≥ 2 numbers, every other cell missing), else None."""
    vals = [to_number(c, decimal) for c in row]
    if any(v is None for v in vals):
        return None
    if sum(v == v for v in vals) < 2:  # v == v: not NaN
        return None
    return vals


def sniff(lines: list[str]) -> tuple[str, str]:
    """``(separator, decimal mark)`` that make the most lines numeric rows.

    Scores tab, semicolon and comma (with the decimal mark the cells suggest)
    on the last lines of the file, where data rows are.
    """
    sample = [ln for ln in lines if ln.strip()][-200:]
    best = ("", ".", -1)
    for sep in ("\t", ";", ",", "|"):
        if not any(sep in ln for ln in sample):
            continue
        rows = [cells(ln, sep) for ln in sample]
        flat = [c for r in rows for c in r]
        commas = sum(bool(re.fullmatch(r"[+-]?\d*,\d+([eE][+-]?\d+)?", c)) for c in flat)
        dots = sum(bool(re.fullmatch(r"[+-]?\d*\.\d+([eE][+-]?\d+)?", c)) for c in flat)
        dec = "," if sep != "," and commas > dots else "."
        good = [r for r in rows if len(r) >= 2 and numeric_row(r, dec) is not None]
        if not good:
            continue
        counts = np.bincount([len(r) for r in good])
        score = int(counts.max())
        if score > best[2]:
            best = (sep, dec, score)
    if best[2] <= 0:
        return "", "."
    return best[0], best[1]


@dataclass
class Table:
    """A block of numeric rows with the names (and units) row above it.

    Attributes
    ----------
    names : list[str]
        Column names (units in brackets still attached), one per column.
    units : list[str] | None
        The units row, if there is one.
    data : (n, c) float array
        Values; NaN where the export marks a value missing.
    lines : (n,) int array
        1-based line of each row.
    header_line : int
        1-based line of the names row (0: no names row).
    repeats : int
        How many times the header reappeared inside the block (skipped).
    preamble : list[str]
        Lines above the header (metadata).
    """

    names: list[str]
    units: list[str] | None
    data: np.ndarray
    lines: np.ndarray
    header_line: int
    repeats: int = 0
    preamble: list[str] = field(default_factory=list)


def tables(lines: list[str], sep: str, decimal: str) -> list[Table]:
    """Every table of a file, in file order (header repeats merged)."""
    parsed = [cells(ln, sep) if ln.strip() else [] for ln in lines]
    numeric = [numeric_row(r, decimal) if r else None for r in parsed]
    out: list[Table] = []
    k, n = 0, len(lines)
    while k < n:
        if numeric[k] is None:
            k += 1
            continue
        width = len(parsed[k])
        start = k
        rows, lns, repeats = [], [], 0
        header = _header_above(parsed, numeric, start, width)
        names, units, hline = header
        known = {tuple(names)} | ({tuple(units)} if units else set())
        while k < n:
            if numeric[k] is not None and len(parsed[k]) == width:
                rows.append(numeric[k])
                lns.append(k + 1)
                k += 1
            elif not parsed[k] or (names and tuple(parsed[k]) in known):
                repeats += bool(parsed[k]) and tuple(parsed[k]) == tuple(names)
                k += 1
            elif names and _repeat_preamble(parsed, numeric, k, width, known):
                k += 1
            else:
                break
        pre_end = (hline - 1) if hline else start
        out.append(
            Table(
                names=names or [f"column {j + 1}" for j in range(width)],
                units=units,
                data=np.array(rows, float),
                lines=np.array(lns),
                header_line=hline,
                repeats=repeats,
                preamble=[ln for ln in lines[:pre_end] if ln.strip()],
            )
        )
    return out


def _header_above(parsed, numeric, start: int, width: int):
    """``(names, units, names line)`` of the data block starting at ``start``."""
    k = start - 1
    while k >= 0 and not parsed[k]:
        k -= 1
    if k < 0 or numeric[k] is not None:
        return [], None, 0
    first = _pad(parsed[k], width)
    if first is not None and all(_looks_unit(c) for c in first if c) and any(first):
        j = k - 1
        while j >= 0 and not parsed[j]:
            j -= 1
        names = _pad(parsed[j], width) if j >= 0 and numeric[j] is None else None
        if names is not None and not all(_looks_unit(c) for c in names if c):
            return names, first, j + 1
        return first, None, k + 1
    if first is None:
        return [], None, 0
    return first, None, k + 1


def _repeat_preamble(parsed, numeric, k: int, width: int, known: set) -> bool:
    """A non-data line followed (soon) by a repeat of the known header."""
    for j in range(k + 1, min(k + 6, len(parsed))):
        if parsed[j] and tuple(parsed[j]) in known:
            return True
        if numeric[j] is not None:
            return False
    return False


def _pad(row: list[str], width: int) -> list[str] | None:
    """``row`` as exactly ``width`` cells (trailing empties dropped or added), or None."""
    r = list(row)
    while len(r) > width and not r[-1]:
        r.pop()
    if len(r) > width:
        return None
    return r + [""] * (width - len(r))


def _looks_unit(cell: str) -> bool:
    from .units import parse_unit

    return parse_unit(cell) is not None


def not_recognised(path: str | Path, lines: list[str], tried: list[str]) -> ImportFormatError:
    """The one-line error for a file no layout reads."""
    return ImportFormatError(
        f"{path}: not a recognised export (first lines: {head_lines(lines)}); "
        f"layouts tried: {'; '.join(tried)} — give --columns time=...,displacement=...,force=... "
        "for another delimited layout"
    )
