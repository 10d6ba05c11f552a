"""Units of exported channels and their conversion to N, mm, s.

A unit cell may be bare (``mm``), in parentheses (``(kN)``, Instron) or in
brackets (``[s]``, testXpert); channel names may carry their unit
(``Standardkraft [N]``, ``Load (kN)``). Units the data set format has no
use for (``MPa``, ``%``, ``mm/mm``) are still recognised so that a units row
is told apart from a names row.
"""

from __future__ import annotations

import re

#: unit -> (quantity, factor to N / mm / s)
_UNITS: dict[str, tuple[str, float]] = {
    "n": ("force", 1.0),
    "kn": ("force", 1e3),
    "mn": ("force", 1e-3),  # mN (case folded: MN would be absurd here)
    "lbf": ("force", 4.4482216152605),
    "kgf": ("force", 9.80665),
    "mm": ("length", 1.0),
    "m": ("length", 1e3),
    "cm": ("length", 10.0),
    "µm": ("length", 1e-3),
    "um": ("length", 1e-3),
    "μm": ("length", 1e-3),
    "in": ("length", 25.4),
    "s": ("time", 1.0),
    "sec": ("time", 1.0),
    "secs": ("time", 1.0),
    "ms": ("time", 1e-3),
    "min": ("time", 60.0),
    "h": ("time", 3600.0),
    "px": ("pixel", 1.0),
    "pixel": ("pixel", 1.0),
    "pixels": ("pixel", 1.0),
}
_OTHER = {
    "mm/mm", "%", "mpa", "gpa", "pa", "n/mm", "n/mm²", "n/mm^2", "mm/min", "mm/s", "-", "1",
    "°", "deg", "rad", "hz", "v", "mv", "°c", "mm^2", "mm²", "kn/mm", "j", "nmm", "n·mm",
    "mm/mm/s", "1/s", "cycles", "n/m", "%/min",
}  # fmt: skip
_BRACKETED = re.compile(r"^\s*[\[(]\s*([^\])]*)\s*[\])]\s*$")
_NAME_UNIT = re.compile(r"^(.*?)\s*(?:[\[(]\s*([^\])]+?)\s*[\])]|\bin\s+(\S+))\s*$")


def _bare(cell: str) -> str:
    m = _BRACKETED.match(cell)
    return (m.group(1) if m else cell).strip()


def parse_unit(cell: str) -> tuple[str, float] | None:
    """``(quantity, factor)`` of a unit cell, ``("other", 1)`` for known others, else None.

    ``quantity`` is ``"force"``, ``"length"``, ``"time"``, ``"pixel"`` or
    ``"other"``; multiplying a value by ``factor`` gives N, mm or s.
    """
    u = _bare(cell)
    key = u.lower()
    if u == "MN":  # meganewton: no such machine in a lab, but it is not a name either
        return ("force", 1e6)
    if key in _UNITS:
        return _UNITS[key]
    if key in _OTHER:
        return ("other", 1.0)
    return None


def split_name_unit(name: str) -> tuple[str, str | None]:
    """``("Standardkraft", "N")`` from ``"Standardkraft [N]"``; unit None if none."""
    m = _NAME_UNIT.match(name)
    if m and m.group(1).strip():
        unit = m.group(2) or m.group(3)
        if parse_unit(unit) is not None:
            return m.group(1).strip(), unit
    return name.strip(), None


#: plausible ranges after conversion; outside, the unit is most likely wrong
PLAUSIBLE = {
    "length": (1e-3, 2000.0),  # largest |displacement|, mm
    "force": (1e-4, 1e6),  # largest |force|, N
    "time": (0.5, 1e6),  # duration, s
}
