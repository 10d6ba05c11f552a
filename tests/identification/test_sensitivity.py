"""Loss surface (paper Fig. 9), profiles and train/test prediction."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from bipanto.identification import Evaluator, loss_surface, profiles, train_test
from bipanto.plotting.fit import plot_history, plot_loss_surface

from ._data import TRUTH


def test_loss_surface_has_its_minimum_at_the_generating_beta(tiny, tmp_path: Path) -> None:
    ev = Evaluator(tiny)
    s = loss_surface(ev, TRUTH, span=0.3, n=3)
    K = np.array(s.cost)
    assert K.shape == (3, 3) and np.argmin(K) == 4 and K[1, 1] < 1e-4
    assert np.all(K[[0, 2], :] > 1e-2) and np.all(K[:, [0, 2]] > 1e-2)
    np.testing.assert_allclose(s.x, [12.6, 18.0, 23.4])
    np.testing.assert_allclose(s.line_values, [8.4, 12.0, 15.6])
    assert np.argmin(s.line_cost) == 1
    assert set(s.per_experiment) == {"X", "S", "P"}
    assert ev.evaluations == 12  # 3x3 grid + 3-point line
    s.to_json(tmp_path / "s.json")
    s.to_csv(tmp_path / "s.csv")
    assert json.loads((tmp_path / "s.json").read_text())["pair"] == ["k_r1", "k_r2"]
    rows = list(csv.DictReader((tmp_path / "s.csv").open()))
    assert len(rows) == 12 and {r["kind"] for r in rows} == {"surface", "line"}
    assert plot_loss_surface(s, tmp_path / "s.png") == [str(tmp_path / "s.png")]
    plot_history(
        [{"params": TRUTH, "cost": 0.1}, {"params": TRUTH, "cost": float("inf")}],
        tmp_path / "h.png",
    )
    assert (tmp_path / "h.png").stat().st_size > 0


def test_profiles_slices_and_reoptimised(tiny) -> None:
    ev = Evaluator(tiny)
    pr = profiles(ev, TRUTH, span=0.2, n=3, names=["k_e"])
    assert np.argmin(pr["k_e"].cost) == 1 and not pr["k_e"].optimised
    opt = profiles(ev, TRUTH, span=0.2, n=3, names=["k_r2"], optimise=True)["k_r2"]
    # re-fitting the others lowers the cost away from the optimum, never raises it
    sl = profiles(ev, TRUTH, span=0.2, n=3, names=["k_r2"])["k_r2"]
    assert all(o <= s * (1 + 1e-9) for o, s in zip(opt.cost, sl.cost))
    assert opt.cost[1] < 1e-4 and len(opt.others) == 3


def test_train_test_predicts_the_held_out_experiment(tiny) -> None:
    r = train_test(tiny, ["X", "P"])
    assert r.test["experiments"] == ["S"] and r.test["cost"] < 1e-3
    with pytest.raises(ValueError, match="nothing is left"):
        train_test(tiny, ["X", "S", "P"])
    with pytest.raises(ValueError, match="unknown experiment"):
        train_test(tiny, ["Q"])
