"""Dense χ² along branches (CycleSettings) and the history dispatch of the evaluator.

* interpolation on each branch: a force linear in ``u`` on every branch (another
  line per branch, continuous at the turning points) is reproduced exactly at
  irregular samples, each sample from its own branch;
* the branch-pooled noise estimate recovers the generator's σ = 25 mN
  (``tests/diagnosis/truth/cyclic-elastic.json``);
* an elastic model has no memory: through the evaluator (a reversing path goes
  to the history solver) its force at the samples of the cyclic elastic record
  equals a monotone simulation at the same displacements, the residuals at the
  generating stiffnesses are at the noise level, and the path sensitivities
  equal finite differences of the evaluation.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import bipanto
from bipanto.experiments.cycles import cycle_noise, cyclic_target
from bipanto.experiments.recordings import Recording, load_dataset
from bipanto.identification.cost import CycleSettings
from bipanto.identification.evaluator import Evaluator

ROOT = Path(__file__).resolve().parents[2]
TRUTH = json.loads((ROOT / "tests/diagnosis/truth/cyclic-elastic.json").read_text("utf-8"))


def test_samples_take_their_own_branch() -> None:
    rng = np.random.default_rng(3)
    u = np.r_[np.sort(rng.uniform(0, 10, 40)), 10, np.sort(rng.uniform(4, 10, 30))[::-1], 4]
    u = np.r_[0, u, np.sort(rng.uniform(4, 14, 30)), 14]
    t = np.arange(u.size, dtype=float)
    rec = Recording("T", "extension", 3, 4, 17 / np.sqrt(2), u, np.ones_like(u), time=t)
    target = CycleSettings({"T": 0.01}, 20).target(rec)
    assert len(rec.branches) == 3 and target.branch.max() == 2
    lines = {0: (2.0, 0.0), 1: (5.0, -30.0), 2: (3.0, -22.0)}  # continuous at the turns

    def line(b, x):
        a, c = lines[b]
        return a * x + c

    # path forces: each path point on its branch's line
    ct = cyclic_target(rec, 20)
    force = np.array([line(b, x) for b, x in zip(ct.branch, ct.u)])
    got = target.at_samples(force[:, None])[:, 0]
    # a sample at a turning point lies on both lines; elsewhere on its branch's own
    want = np.array([line(b, x) for b, x in zip(target.branch, u)])
    inner = ~np.isin(np.arange(u.size), rec.branches.stop)
    np.testing.assert_allclose(got[inner & (target.branch > 0)], want[inner & (target.branch > 0)])
    first = inner & (target.branch == 0) & (u > ct.u[0])  # beyond the F(0) = 0 start
    np.testing.assert_allclose(got[first], want[first])


@pytest.fixture(scope="module")
def elastic():
    ds = load_dataset(ROOT / "data" / "cyclic-elastic").subset(["A1"])
    sigma = {r.name: cycle_noise(r) for r in ds}
    return ds, sigma, Evaluator(ds, settings=CycleSettings(sigma, 50))


def test_noise_from_the_branches(elastic) -> None:
    _, sigma, _ = elastic
    assert sigma["A1"] == pytest.approx(TRUTH["noise_N"], rel=0.1)


def test_elastic_history_is_the_monotone_curve_at_the_noise_level(elastic) -> None:
    ds, sigma, ev = elastic
    e = ev.evaluate(TRUTH["base"], jacobian=("k_e", "k_r1", "k_r2"))
    rec = ds["A1"]
    grid = np.linspace(0.5, rec.u_max, 100)
    mono = bipanto.simulate("A1", TRUTH["base"], grid)
    curve = CubicSpline(np.r_[0.0, grid], np.r_[0.0, mono.force])
    # cubic spline per branch on 1 mm steps against one on 0.5 mm steps (O(h⁴))
    np.testing.assert_allclose(e.simulated["A1"], curve(rec.displacement), atol=2e-3)
    rms = np.sqrt(np.mean(e.residuals["A1"] ** 2))
    assert 0.9 < rms < 1.15  # the generating model, whitened by the record's σ
    h = 1e-4
    for k, name in enumerate(e.jac_names):
        p = dict(TRUTH["base"])
        p[name] *= 1 + h
        fd = (ev.evaluate(p).residuals["A1"] - e.residuals["A1"]) / (h * TRUTH["base"][name])
        scale = np.abs(fd).max()
        assert np.abs(e.jacobian["A1"][:, k] - fd).max() < 2e-3 * scale, name
