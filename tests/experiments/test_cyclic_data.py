"""The bundled cyclic data sets (scripts/make_cyclic.py) load as cyclic records.

Each set holds A1 and A2 cycled to 10 … 50 mm (five loading and five
unloading branches, turning points at the levels), says ``synthetic = true``
and has its truth in ``tests/diagnosis/truth/cyclic-<set>.json``; plastic sets
end with a residual displacement that grows with the level, the elastic
control returns to about zero.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bipanto.experiments.recordings import load_dataset

ROOT = Path(__file__).resolve().parents[2]
SETS = ("plastic-pins", "plastic-bars", "elastic")


@pytest.mark.parametrize("name", SETS)
def test_cyclic_set_loads_with_ten_branches(name: str) -> None:
    ds = load_dataset(ROOT / "data" / f"cyclic-{name}")
    truth = json.loads((ROOT / "tests" / "diagnosis" / "truth" / f"cyclic-{name}.json").read_text())
    assert ds.names == truth["experiments"]
    for rec in ds:
        assert rec.provenance["synthetic"] is True and rec.cyclic
        br = rec.branches
        assert len(br) == 10 and br.direction.tolist() == [1, -1] * 5
        peaks = rec.displacement[br.turning_points[::2]]
        np.testing.assert_allclose(peaks, truth["levels_mm"], atol=0.3)  # sampling near a peak
        ends = np.r_[rec.displacement[br.turning_points[1::2]], rec.displacement[-1]]
        resid = truth["cycles"][rec.name]["residual_mm"]
        np.testing.assert_allclose(ends, resid, atol=0.3)
        if name == "elastic":
            assert max(resid) < 0.05
        else:
            assert np.all(np.diff(resid) > 0) and resid[-1] > 2.0
