"""ZwickRoell testXpert exports (CSV, TRA).

Latin-1 text, semicolon separated, decimal commas (also inside
e-notation: ``1,234E-03``), German channel names (``Prüfzeit``,
``Standardkraft``, ``Traversenweg absolut``) with a units row (``s``,
``N``, ``mm``) or units in brackets (``Standardkraft [N]``).
"""

from __future__ import annotations

from .channels import fold
from .text import Table

TESTXPERT = "ZwickRoell testXpert"
_NAMES = ("standardkraft", "traversenweg", "prufzeit", "standardweg", "dehnung", "kraft")


def detect(lines: list[str], table: Table) -> str | None:
    """None if the table is a testXpert export, else why not."""
    names = " ".join(fold(n) for n in table.names)
    if not any(w in names for w in _NAMES):
        return "no testXpert channel names (Standardkraft, Traversenweg, Prüfzeit)"
    if table.units and all(u.startswith("(") for u in table.units if u):
        return "units in parentheses (an Instron export)"
    return None
