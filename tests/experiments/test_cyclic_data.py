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


def _generator():
    import importlib.util
    import sys

    path = ROOT / "scripts" / "make_cyclic.py"
    spec = importlib.util.spec_from_file_location("make_cyclic", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_cyclic"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_generators_bouc_wen_law_is_close_to_but_not_the_fitted_law() -> None:
    """Bouc–Wen (n = 6) vs the return mapping: same asymptote, rounded yield, FD tangent."""
    from bipanto.physics.plasticity import PlasticLaw

    gen = _generator()
    k, sy, hh = 4.0, 1.0, 2.0
    bw, pl = gen.BoucWenLaw(sy, hh, k, 1), PlasticLaw(sy, hh, 1)
    s = np.r_[np.linspace(0.0, 0.8, 81)[1:], np.linspace(0.8, -0.8, 161)[1:]]
    K = np.array([k])
    a, b = [], []
    for x in s:
        xs = np.array([x])
        a.append(bw(xs, K)[1][0])
        b.append(pl(xs, K)[1][0])
        bw.commit(xs)
        pl.commit(xs, K)
    a, b = np.array(a), np.array(b)
    dev = np.abs(a - b) / np.abs(b).max()
    assert dev.max() > 0.02  # a different law: the yield is rounded
    assert dev[79] < 0.01 and dev[-1] < 0.01  # far past yield both follow σ_y ± E_t (s ∓ s_y)
    # its tangent is the derivative of its force (forward differentiation of the sub-steps)
    xs, h = np.array([0.5]), 1e-7
    f = lambda v: bw(np.array([v]), K)[1][0]  # noqa: E731
    assert bw(xs, K)[2][0] == pytest.approx((f(0.5 + h) - f(0.5 - h)) / (2 * h), rel=1e-5)
