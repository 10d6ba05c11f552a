"""Cost for cyclic records (bipanto.experiments.cycles) against the paper's cost (eq. 20).

* on the bundled monotone records (data/paper-synthetic) the cost points, the
  interpolated record, the residuals and K equal those of
  :mod:`bipanto.identification.cost` exactly;
* on a cyclic record every branch is sampled at the paper's spacing, each
  experiment weighs like 20 points, and the cost of the generating model is
  at the noise level while a wrong yield moment costs more.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bipanto import PAPER_PARAMS
from bipanto.experiments import build
from bipanto.experiments.cycles import cyclic_cost, cyclic_residuals, cyclic_target
from bipanto.experiments.recordings import Recording, load_dataset
from bipanto.identification.cost import experiment_residuals, make_target, total_cost
from bipanto.physics.plasticity import plastic_model
from bipanto.solver import PathSolver
from bipanto.solver.history import cycle_history, solve_history

BUNDLED = Path(__file__).resolve().parents[2] / "data" / "paper-synthetic"


def test_monotone_records_give_exactly_the_papers_cost() -> None:
    ds = load_dataset(BUNDLED)
    rng = np.random.default_rng(0)
    old, new = [], []
    for rec in ds:
        a, b = make_target(rec), cyclic_target(rec)
        np.testing.assert_array_equal(b.u, a.u)
        np.testing.assert_array_equal(b.measured, a.measured)
        assert b.weight == 1.0 and b.f_max == a.f_max
        sim = a.measured * (1 + 0.1 * rng.standard_normal(a.u.size))  # any simulated force
        old.append(experiment_residuals(a, sim, None))
        new.append(cyclic_residuals(b, sim))
        np.testing.assert_array_equal(new[-1], old[-1])
    assert cyclic_cost(new) == pytest.approx(total_cost(old), rel=1e-15)


@pytest.fixture(scope="module")
def cyclic_record():
    """A plastic-pin sheet cycled to 4, 8, 12 mm, sampled irregularly with 25 mN noise."""
    exp = build("T", "extension", 3, 4)
    p = {**PAPER_PARAMS, "M_y": 1.0, "H_p": 3.0}
    res = cycle_history(PathSolver(plastic_model(exp.network, p), exp.reduction()), [4, 8, 12], 0.1)
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, res.time[-1], 400))
    u = np.interp(t, res.time, res.displacement)
    f = np.interp(t, res.time, res.force) + rng.normal(0, 0.025, t.size)
    rec = Recording("T", "extension", 3, 4, 17 / np.sqrt(2), u, f, time=t)
    return exp, p, rec


def test_cyclic_record_is_sampled_along_every_branch(cyclic_record) -> None:
    _, _, rec = cyclic_record
    t = cyclic_target(rec)
    assert len(rec.branches) == 6
    assert np.unique(t.branch).tolist() == list(range(6))
    h = rec.u_max / 20
    steps = np.abs(np.diff(np.r_[0.0, t.u]))
    assert np.all(steps <= 1.5 * h)  # the paper's spacing on every branch
    assert t.weight == pytest.approx(np.sqrt(20 / t.n_points))
    # each branch ends at its turning point
    ends = np.flatnonzero(np.diff(t.branch))
    np.testing.assert_allclose(t.u[ends], rec.displacement[rec.branches.turning_points])


def test_cyclic_cost_is_small_at_the_truth_and_larger_elsewhere(cyclic_record) -> None:
    exp, p, rec = cyclic_record
    t = cyclic_target(rec)

    def cost(params):
        sv = PathSolver(plastic_model(exp.network, params), exp.reduction())
        return cyclic_cost([cyclic_residuals(t, solve_history(sv, t.u).force)])

    k_true = cost(p)
    assert k_true < 0.02  # noise 25 mN on a ~4 N record, interpolation of the sampling
    assert cost({**p, "M_y": 1.3}) > 3 * k_true
