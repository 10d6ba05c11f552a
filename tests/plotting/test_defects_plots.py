"""Figures of the defect search and the free-form law (PNG, headless)."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.diagnosis.defects import Defect, DefectSearch
from bipanto.plotting.defects import defect_map, freeform_plot


def _search() -> DefectSearch:
    res = np.full((10, 10), 0.02)
    res[5:7, 3:5] = 0.3  # the corners of cell (5, 3)
    res[0, 0] = np.nan  # a vertex DIC never saw
    d = Defect("A1", (5, 3), "pin", 7.5, 0.9)
    return DefectSearch([d], [d], [], [], {"A1": 0.02}, residual_map={"A1": res})


def test_defect_map_is_a_png(tmp_path):
    out = defect_map(_search(), "A1", tmp_path / "defects-A1")
    assert out.suffix == ".png" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 5000


def test_defect_map_refuses_a_specimen_without_dic(tmp_path):
    with pytest.raises(ValueError, match="B1: no DIC residual map"):
        defect_map(_search(), "B1", tmp_path / "x")


def test_freeform_plot_with_check_curves(tmp_path):
    s = np.linspace(0, 0.6, 21)
    rec = {"family": "pins", "strain": s, "stiffness": 14 * (1 + s), "band": 0.5 + s}
    out = freeform_plot(
        rec, tmp_path / "law", lambda x: 14 * (1 + 0.9 * x), "cubic", lambda x: 14 + x
    )
    assert out.read_bytes()[:4] == b"\x89PNG"
