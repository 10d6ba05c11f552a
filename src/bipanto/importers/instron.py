"""Instron Bluehill 2 / 3 / Universal ``Specimen_RawData_*.csv``.

A preamble of ``key,"value",unit`` lines (Bluehill 2) or
``Section : key,"value",unit`` (Bluehill 3 / Universal), possibly a results
table (names, units, one row per specimen) before the curve; the curve's
names row is followed by units in parentheses (``(s)``, ``(mm)``, ``(kN)``).
Numbers are often quoted, may have thousands separators, an empty first
column, ``-----`` for missing values; localised Windows writes semicolons
and decimal commas in its code page (Windows-1250 Polish, Italian, German).
"""

from __future__ import annotations

from .text import Table

BLUEHILL = "Instron Bluehill"


def detect(lines: list[str], table: Table) -> str | None:
    """None if the table is a Bluehill curve, else why not."""
    units = [u for u in (table.units or []) if u]
    if not units or not all(u.startswith("(") and u.endswith(")") for u in units):
        return "no units row in parentheses, e.g. (mm),(N)"
    return None
