"""The paper's five experiments (Table 1 of Harsch et al. 2022)."""

from __future__ import annotations

import math

from .experiment import Experiment, build

EPS = 17.0 / math.sqrt(2.0)  # mm, half cell diagonal (cell side 17 mm)

#: name -> (test kind, rows N, columns M, reinforced)
PRESETS: dict[str, tuple[str, int, int, bool]] = {
    "A1": ("extension", 9, 9, False),
    "B1": ("extension", 7, 11, True),
    "A2": ("shear", 9, 9, True),
    "B2": ("shear", 7, 11, True),
    "A3": ("point", 9, 9, False),
}

#: the paper's identified values, read in mm–N units (see model.md)
PAPER_PARAMS = {"k_e": 15.03, "k_r1": 14.53, "k_r2": 22.10}
#: the paper's Nelder–Mead start
PAPER_START = {"k_e": 20.0, "k_r1": 10.0, "k_r2": 50.0}


def preset(name: str) -> Experiment:
    """One of the paper's experiments by name (``"A1"``, ``"B1"``, ``"A2"``, ``"B2"``, ``"A3"``)."""
    key = str(name).upper()
    if key not in PRESETS:
        raise ValueError(f"unknown experiment preset {name!r}; known: {', '.join(PRESETS)}")
    kind, rows, cols, reinforced = PRESETS[key]
    return build(key, kind, rows, cols, EPS, math.pi / 6.0, reinforced)
