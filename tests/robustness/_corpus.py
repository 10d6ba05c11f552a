"""The hand-written bad-input corpus: one corruption of the valid data set per case.

Each case is ``(recording, file, edit, expected file, expected where, expected text)``:
``edit`` turns the file's valid text into the bad one (``None``: delete the file;
bytes: write them); the first problem reported must name ``expected file`` of
that recording, ``expected where`` (``"key 'specimen.rows'"`` or ``"line 5"``) and
contain ``expected text``. Data-set-level cases (no such directory ...) are in
``SET_CASES``.
"""

from __future__ import annotations

import re

TOML = "experiment.toml"
FORCE = "force.csv"


def sub(old: str, new: str, count: int = 1):
    """An edit replacing ``old`` (which must occur) by ``new``."""

    def edit(text: str) -> str:
        assert old in text, f"{old!r} not in the valid file"
        return text.replace(old, new, count)

    return edit


def line(k: int, new: str | None):
    """An edit replacing (``None``: deleting) line ``k`` (1-based)."""

    def edit(text: str) -> str:
        lines = text.splitlines()
        if new is None:
            del lines[k - 1]
        else:
            lines[k - 1] = new
        return "\n".join(lines) + "\n"

    return edit


def swap(k: int):
    """An edit swapping lines ``k`` and ``k + 1``."""

    def edit(text: str) -> str:
        lines = text.splitlines()
        lines[k - 1], lines[k] = lines[k], lines[k - 1]
        return "\n".join(lines) + "\n"

    return edit


def duplicate(k: int):
    """An edit repeating line ``k`` right after itself."""

    def edit(text: str) -> str:
        lines = text.splitlines()
        lines.insert(k, lines[k - 1])
        return "\n".join(lines) + "\n"

    return edit


def const(text: str | bytes):
    return lambda _old: text


def drop_table(name: str):
    def edit(text: str) -> str:
        return re.sub(rf"\[{name}\]\n(?:[^\[].*\n)*", "", text)

    return edit


CASES: dict[str, tuple] = {
    # -- experiment.toml: syntax
    "toml unclosed string": (
        "X",
        TOML,
        sub('name = "X"', 'name = "X'),
        TOML,
        "line 1",
        "not valid TOML",
    ),
    "toml double equals": (
        "X",
        TOML,
        sub("rows = 2", "rows = = 2"),
        TOML,
        "line 4",
        "not valid TOML",
    ),
    "toml duplicate key": (
        "X",
        TOML,
        sub("rows = 2", "rows = 2\nrows = 3"),
        TOML,
        "line 5",
        "not valid TOML",
    ),
    "toml empty file": ("X", TOML, const(""), TOML, "key 'name'", "required key is missing"),
    "toml not utf-8": ("X", TOML, const(b'name = "X\xff"\n'), TOML, "", "not valid TOML"),
    "toml missing file": ("X", TOML, None, TOML, "", "file is missing"),
    # -- experiment.toml: missing, misspelled, mistyped keys
    "missing table specimen": (
        "X",
        TOML,
        drop_table("specimen"),
        TOML,
        "key 'specimen.rows'",
        "required key is missing",
    ),
    "missing eps_mm": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307\n", ""),
        TOML,
        "key 'specimen.eps_mm'",
        "required key is missing",
    ),
    "missing kind": (
        "X",
        TOML,
        sub('kind = "extension"\n', ""),
        TOML,
        "key 'test.kind'",
        "required key is missing",
    ),
    "misspelled columns": (
        "X",
        TOML,
        sub("columns = 2", "colums = 2"),
        TOML,
        "key 'specimen.columns'",
        "found 'colums': misspelled",
    ),
    "misspelled name": (
        "X",
        TOML,
        sub('name = "X"', 'nmae = "X"'),
        TOML,
        "key 'name'",
        "misspelled 'name'",
    ),
    "misspelled kind value": (
        "X",
        TOML,
        sub('"extension"', '"extention"'),
        TOML,
        "key 'test.kind'",
        "unknown test kind 'extention'",
    ),
    "rows as string": (
        "X",
        TOML,
        sub("rows = 2", 'rows = "2"'),
        TOML,
        "key 'specimen.rows'",
        "must be an integer",
    ),
    "rows fractional": (
        "X",
        TOML,
        sub("rows = 2", "rows = 2.5"),
        TOML,
        "key 'specimen.rows'",
        "must be an integer",
    ),
    "eps as string": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", 'eps_mm = "12"'),
        TOML,
        "key 'specimen.eps_mm'",
        "must be a number",
    ),
    "reinforced as string": (
        "X",
        TOML,
        sub("reinforced = false", 'reinforced = "no"'),
        TOML,
        "key 'test.reinforced'",
        "true or false",
    ),
    "empty name": (
        "X",
        TOML,
        sub('name = "X"', 'name = " "'),
        TOML,
        "key 'name'",
        "must not be empty",
    ),
    "duplicate names": (
        "X",
        TOML,
        sub('name = "X"', 'name = "S"'),
        TOML,
        "key 'name'",
        "also used",
    ),
    "bad pivot": (
        "X",
        TOML,
        sub('kind = "extension"', 'kind = "point"\npivot_mm = ["a", 1]'),
        TOML,
        "key 'test.pivot_mm'",
        "two finite numbers",
    ),
    # -- experiment.toml: absurd geometry
    "zero rows": ("X", TOML, sub("rows = 2", "rows = 0"), TOML, "key 'specimen.rows'", ">= 1"),
    "negative columns": (
        "X",
        TOML,
        sub("columns = 2", "columns = -3"),
        TOML,
        "key 'specimen.columns'",
        ">= 1",
    ),
    "1e6 x 1e6 cells": (
        "X",
        TOML,
        sub("rows = 2\ncolumns = 2", "rows = 1000000\ncolumns = 1000000"),
        TOML,
        "key 'specimen.rows'",
        "exceeds the limit",
    ),
    "2e6 columns": (
        "X",
        TOML,
        sub("columns = 2", "columns = 2000000"),
        TOML,
        "key 'specimen.columns'",
        "exceeds the limit",
    ),
    "2^62 rows": (
        "X",
        TOML,
        sub("rows = 2", f"rows = {2**62}"),
        TOML,
        "key 'specimen.rows'",
        "exceeds the limit",
    ),
    "zero eps": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", "eps_mm = 0.0"),
        TOML,
        "key 'specimen.eps_mm'",
        "positive finite length",
    ),
    "negative eps": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", "eps_mm = -12.0"),
        TOML,
        "key 'specimen.eps_mm'",
        "positive finite length",
    ),
    "nan eps": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", "eps_mm = nan"),
        TOML,
        "key 'specimen.eps_mm'",
        "positive finite length",
    ),
    "eps in metres": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", "eps_mm = 0.012"),
        TOML,
        "key 'specimen.eps_mm'",
        "looks like metres",
    ),
    "eps in micrometres": (
        "X",
        TOML,
        sub("eps_mm = 12.020815280171307", "eps_mm = 12020.8"),
        TOML,
        "key 'specimen.eps_mm'",
        "looks like micrometres",
    ),
    "beta zero": (
        "X",
        TOML,
        sub("beta_deg = 30.0", "beta_deg = 0.0"),
        TOML,
        "key 'specimen.beta_deg'",
        "between 0 and 90",
    ),
    "beta 90": (
        "X",
        TOML,
        sub("beta_deg = 30.0", "beta_deg = 90"),
        TOML,
        "key 'specimen.beta_deg'",
        "between 0 and 90",
    ),
    "beta negative": (
        "X",
        TOML,
        sub("beta_deg = 30.0", "beta_deg = -30.0"),
        TOML,
        "key 'specimen.beta_deg'",
        "between 0 and 90",
    ),
    "beta 120": (
        "X",
        TOML,
        sub("beta_deg = 30.0", "beta_deg = 120.0"),
        TOML,
        "key 'specimen.beta_deg'",
        "between 0 and 90",
    ),
    "beta inf": (
        "X",
        TOML,
        sub("beta_deg = 30.0", "beta_deg = inf"),
        TOML,
        "key 'specimen.beta_deg'",
        "between 0 and 90",
    ),
    # -- force.csv: header
    "header in m and kN": (
        "X",
        FORCE,
        line(1, "displacement_m,force_kN"),
        FORCE,
        "line 1",
        "expected displacement_mm,force_N",
    ),
    "header renamed": (
        "X",
        FORCE,
        line(1, "u,F"),
        FORCE,
        "line 1",
        "expected displacement_mm,force_N",
    ),
    "header semicolons": (
        "X",
        FORCE,
        line(1, "displacement_mm;force_N"),
        FORCE,
        "line 1",
        "separated by commas",
    ),
    "header wrong case": (
        "X",
        FORCE,
        line(1, "Displacement_mm,Force_N"),
        FORCE,
        "line 1",
        "missing column(s) displacement_mm, force_N",
    ),
    "header duplicate column": (
        "X",
        FORCE,
        line(1, "displacement_mm,displacement_mm"),
        FORCE,
        "line 1",
        "duplicate column(s) displacement_mm",
    ),
    "header missing": ("X", FORCE, line(1, None), FORCE, "line 1", "bad header"),
    "header extra column": (
        "X",
        FORCE,
        line(1, "displacement_mm,force_N,temperature_C"),
        FORCE,
        "line 1",
        "extra column(s) temperature_C",
    ),
    "time_s in the header only": (  # time_s is a valid column since cyclic records
        "X",
        FORCE,
        line(1, "displacement_mm,force_N,time_s"),
        FORCE,
        "line 2",
        "every row needs a time_s cell",
    ),
    # -- force.csv: cells
    "non-numeric cell": ("X", FORCE, line(5, "1.2,abc"), FORCE, "line 5", "'abc' is not a number"),
    "empty cell": ("X", FORCE, line(6, "1.5,"), FORCE, "line 6", "'' is not a number"),
    "nan force": ("X", FORCE, line(4, "0.9,nan"), FORCE, "line 4", "not a finite number"),
    "inf displacement": ("X", FORCE, line(7, "inf,1.0"), FORCE, "line 7", "not a finite number"),
    "-inf force": ("X", FORCE, line(8, "2.4,-inf"), FORCE, "line 8", "not a finite number"),
    "decimal comma": ("X", FORCE, line(9, "2,7;0,5"), FORCE, "line 9", "expected 2 cells"),
    "ragged row": ("X", FORCE, line(10, "3.0,1.0,7"), FORCE, "line 10", "expected 2 cells"),
    "huge cell": (
        "X",
        FORCE,
        line(3, "1" * 200_000 + ",1"),
        FORCE,
        "line 3",
        "not readable as CSV",
    ),
    # -- force.csv: rows
    "empty file": ("X", FORCE, const(""), FORCE, "line 1", "empty file"),
    "blank lines only": ("X", FORCE, const("\n\n  \n"), FORCE, "line 1", "empty file"),
    "header only": (
        "X",
        FORCE,
        const("displacement_mm,force_N\n"),
        FORCE,
        "line 1",
        "no data rows",
    ),
    "single sample": (
        "X",
        FORCE,
        const("displacement_mm,force_N\n0,0\n"),
        FORCE,
        "",
        "at least two samples",
    ),
    "duplicated row": ("X", FORCE, duplicate(12), FORCE, "line 13", "duplicate displacement"),
    "swapped rows": ("X", FORCE, swap(12), FORCE, "line 13", "decreasing displacement"),
    "negative start": ("X", FORCE, line(2, "-0.5,0.0"), FORCE, "line 2", "is negative"),
    # -- force.csv with a time_s column (cyclic records, docs/cycles.rst)
    "time not increasing": (
        "X",
        FORCE,
        const(
            "time_s,displacement_mm,force_N\n"
            + "".join(f"{k},{0.1 * k:.1f},{0.1 * k:.2f}\n" for k in range(10))
            + "8.5,1.0,1.0\n"
        ),
        FORCE,
        "line 12",
        "time must increase strictly",
    ),
    "cycle with one sample": (
        "X",
        FORCE,
        const(
            "time_s,displacement_mm,force_N\n"
            + "".join(f"{k},{0.1 * k:.1f},{0.1 * k:.2f}\n" for k in range(21))
            + "21,1.0,0.5\n"
            + "".join(f"{k},{0.1 * (k - 1):.1f},{0.1 * k:.2f}\n" for k in range(22, 32))
        ),
        FORCE,
        "line 23",
        "a cycle with one sample",
    ),
    "time on some rows only": (
        "X",
        FORCE,
        const("time_s,displacement_mm,force_N\n0,0,0\n1,1,1\n,2,2\n3,3,3\n"),
        FORCE,
        "line 4",
        "column time_s is empty",
    ),
    "all zero force": (
        "X",
        FORCE,
        const("displacement_mm,force_N\n0,0\n1,0\n2,0\n"),
        FORCE,
        "line 2",
        "zero on every line",
    ),
    "force not utf-8": (
        "X",
        FORCE,
        const(b"displacement_mm,force_N\n0,0\n1,\xff\n"),
        FORCE,
        "",
        "not UTF-8",
    ),
    "force missing": ("S", FORCE, None, FORCE, "", "file is missing"),
    "force is a directory": ("S", FORCE, "mkdir", FORCE, "", "cannot be read"),
    # -- shapes.csv
    "shapes wrong header": (
        "S",
        "shapes.csv",
        const("displacement_mm,row,col,x,y\n1,0,0,0,0\n"),
        "shapes.csv",
        "line 1",
        "expected displacement_mm,row,col,x_mm,y_mm",
    ),
    "shapes vertex outside": (
        "S",
        "shapes.csv",
        const("displacement_mm,row,col,x_mm,y_mm\n1,0,0,0,0\n1,7,0,0,0\n"),
        "shapes.csv",
        "line 3",
        "outside the 2x2-cell specimen",
    ),
}

#: data-set-level cases: (how to make the path from the valid set's copy, expected text)
SET_CASES = {
    "no such directory": (lambda d: d.parent / "nowhere", "does not exist"),
    "a file, not a directory": (lambda d: d / "X" / FORCE, "is not a directory"),
    "no recordings": (lambda d: _emptied(d), "no recordings"),
}


def _emptied(d):
    import shutil

    for sub_ in d.iterdir():
        shutil.rmtree(sub_)
    return d


def apply(case: str, root) -> tuple:
    """Corrupt the data set copy at ``root`` as ``case`` says; returns the expectations."""
    rec, fname, edit, exp_file, where, text = CASES[case]
    path = root / rec / fname
    if edit is None:
        path.unlink()
    elif edit == "mkdir":
        path.unlink()
        path.mkdir()
    else:
        new = edit(path.read_text(encoding="utf-8") if path.exists() else "")
        if isinstance(new, bytes):
            path.write_bytes(new)
        else:
            path.write_text(new, encoding="utf-8")
    return root / rec / exp_file, where, text
