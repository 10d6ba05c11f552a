"""Which column is time, crosshead displacement and force, from its name and unit.

Machine software names its channels in the user's language: ``Crosshead``,
``Extension``, ``Traversenweg``, ``Przemieszczenie``...; a channel is only
taken for a role when its unit is of the right kind (length, force, time),
so ``Load (MPa)`` is never a force and ``Strain 1 (mm/mm)`` never a
displacement. Extensometer, strain and stress channels are excluded: the
crosshead (machine) displacement is what the data set format holds.
"""

from __future__ import annotations

import unicodedata

from .units import parse_unit, split_name_unit

ROLES = ("time", "displacement", "force")
#: role -> names, best first (folded: lower case, no accents)
VOCABULARY: dict[str, tuple[str, ...]] = {
    "time": (
        "time", "test time", "prufzeit", "testzeit", "zeit", "versuchszeit", "czas",
        "godzina", "tempo", "temps", "tiempo", "running time", "total time", "sec",
    ),
    "displacement": (
        "crosshead", "crosshead displacement", "traversenweg", "traversenweg absolut",
        "standardweg", "position", "axial displacement", "displacement", "extension",
        "traverse", "weg", "verschiebung", "przemieszczenie", "polozenie trawersy",
        "spostamento", "posizione", "corsa traversa", "deplacement", "desplazamiento",
        "tensile displacement", "tensile extension",
    ),
    "force": (
        "load", "force", "standardkraft", "kraft", "axial force", "axial load",
        "obciazenie", "sila", "carico", "forza", "charge", "fuerza", "prufkraft",
    ),
}  # fmt: skip
_QUANTITY = {"time": "time", "displacement": "length", "force": "force"}
#: words that make a channel something else (strain, stress, extensometer, results)
_EXCLUDE = (
    "strain", "dehnung", "odksztalcenie", "deformazione", "stress", "spannung", "naprezenie",
    "tensione", "extensometer", "video", " at ", "maximum", "max.", "rate", "energy",
    "cycle", "zyklus", "temperature",
)  # fmt: skip


def fold(name: str) -> str:
    """Lower case without accents and surrounding punctuation (``Prüfzeit`` -> ``prufzeit``)."""
    n = unicodedata.normalize("NFKD", name.replace("ł", "l").replace("Ł", "L"))
    n = "".join(ch for ch in n if not unicodedata.combining(ch)).lower()
    return " ".join(n.replace("_", " ").split()).strip(" .:")


def score(role: str, name: str) -> int:
    """How well a channel name fits a role (0: not at all; exact names score highest)."""
    base, _ = split_name_unit(name)
    f = fold(base)
    if not f or any(w.strip() in f.split() or w in f" {f} " for w in _EXCLUDE):
        return 0
    vocab = VOCABULARY[role]
    for k, word in enumerate(vocab):
        if f == word:
            return 2 * len(vocab) - k
    for k, word in enumerate(vocab):
        if word in f.split() or (len(word) > 4 and word in f):
            return len(vocab) - k
    return 0


def unit_of(name: str, unit_cell: str | None) -> str | None:
    """The unit of a column: its units-row cell, else the one in its name."""
    if unit_cell and parse_unit(unit_cell) is not None:
        return unit_cell
    return split_name_unit(name)[1]


def pick(names: list[str], units: list[str] | None) -> dict[str, int]:
    """Column index per role (roles with no fitting column are left out)."""
    out: dict[str, int] = {}
    for role in ROLES:
        best, best_s = None, 0
        for j, name in enumerate(names):
            if j in out.values():
                continue
            u = unit_of(name, units[j] if units else None)
            q = parse_unit(u)[0] if u else None
            if q is not None and q != _QUANTITY[role]:
                continue
            s = score(role, name)
            if s > best_s:
                best, best_s = j, s
        if best is not None:
            out[role] = best
    return out
