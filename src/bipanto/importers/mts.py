"""MTS exports: TestSuite / TestWorks text and CSV, and MTS 793 ``.dat``.

TestSuite writes a ``Key: value`` preamble (``File Path:``, ``Test:``,
``Test Run:``, ``Date:``), a names row whose cells end in spaces, then a
units row of bare units (``mm``, ``N``, ``sec``); tab or comma separated,
UTF-8 with a BOM, decimal commas in localised Windows. MTS 793 (MPT /
Basic TestWare) ``.dat`` files repeat the names and units rows every 1024
data rows.
"""

from __future__ import annotations

import re

from .text import Table

TESTSUITE = "MTS TestSuite/TestWorks"
SERIES_793 = "MTS 793 (.dat, header repeated)"
_KEY_VALUE = re.compile(r"^[A-Za-z][\w .()/-]{0,40}:\s")


def _bare_units(table: Table) -> bool:
    return bool(table.units) and not any(u.startswith(("(", "[")) for u in table.units if u)


def detect_793(lines: list[str], table: Table) -> str | None:
    """None if the table is an MTS 793 series, else why not."""
    if table.repeats < 1:
        return "no header repeated inside the data"
    if not _bare_units(table):
        return "no bare units row (mm, kN, sec)"
    return None


def detect_testsuite(lines: list[str], table: Table) -> str | None:
    """None if the file is a TestSuite/TestWorks export, else why not."""
    if not _bare_units(table):
        return "no names row followed by a bare units row (mm, N, sec)"
    pre = table.preamble
    if pre and not all(_KEY_VALUE.match(ln) for ln in pre[:3]):
        return "preamble is not 'Key: value' lines"
    return None
