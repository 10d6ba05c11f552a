"""Paths with memory (bipanto.solver.history) on a small sheet.

* an elastic model is path-independent: up–down histories give the monotone
  solver's forces at the same displacements, and zero force back at u = 0;
* elastoplastic pins: the work of the reaction equals stored + dissipated
  energy (energy balance, trapezoidal rule), every unloading branch ends at
  zero force with a residual displacement, and plastic strain is committed only
  at converged states (forcing step cuts does not change the result);
* Newton converges quadratically at plastic states (consistent tangent).
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS
from bipanto.experiments import build
from bipanto.model import SpringModel
from bipanto.physics.plasticity import plastic_model
from bipanto.solver import NewtonOptions, PathSolver
from bipanto.solver.history import (
    HistoryModel,
    check_levels,
    cycle_history,
    solve_history,
)

PLASTIC = {**PAPER_PARAMS, "M_y": 1.0, "H_p": 3.0, "N_y": 0.3, "H_e": 4.0}


@pytest.fixture(scope="module")
def exp():
    return build("T", "extension", 3, 4)


def _solver(exp, plastic: bool, families=("pin",), **opts) -> PathSolver:
    m = (
        plastic_model(exp.network, PLASTIC, families)
        if plastic
        else SpringModel(exp.network, PAPER_PARAMS)
    )
    return PathSolver(m, exp.reduction(), NewtonOptions(**opts))


def test_elastic_history_is_path_independent(exp) -> None:
    up = np.linspace(1.0, 12.0, 12)
    ref = _solver(exp, False).solve_path(up)
    hist = np.r_[up, up[-2::-1], 0.0, up]  # up, down to 0, up again
    res = solve_history(_solver(exp, False), hist)
    np.testing.assert_allclose(res.force[: up.size], ref.force, rtol=1e-7)
    np.testing.assert_allclose(res.force[up.size : 2 * up.size - 1], ref.force[-2::-1], rtol=1e-7)
    assert abs(res.force[2 * up.size - 1]) < 1e-9 * ref.force.max()
    np.testing.assert_allclose(res.force[-up.size :], ref.force, rtol=1e-7)
    assert res.branch.max() == 2 and res.dissipated_energy.max() == 0.0


@pytest.mark.parametrize("families", [("pin",), ("bar",)])
def test_plastic_cycles_balance_energy_and_end_at_zero_force(exp, families) -> None:
    sv = _solver(exp, True, families)
    assert isinstance(sv.model, HistoryModel)
    res = cycle_history(sv, [4.0, 8.0, 12.0], step=0.1, name="T")
    assert res.complete and len(res.cycles) == 3
    ends = np.flatnonzero(np.diff(res.branch) != 0)  # last state of each branch but the last
    unload_ends = np.r_[ends[1::2], res.n_steps - 1]
    fmax = np.abs(res.force).max()
    assert np.all(np.abs(res.force[unload_ends]) <= 1e-6 * fmax)
    resid = np.array([c.residual_mm for c in res.cycles])
    assert np.all(resid > 0) and np.all(np.diff(resid) > 0)  # larger cycles, more plastic set
    np.testing.assert_allclose(resid, res.displacement[unload_ends])
    # work of the reaction = stored + dissipated, at every state (trapezoidal rule, 0.1 mm)
    total = res.stored_energy + res.dissipated_energy
    np.testing.assert_allclose(res.work, total, rtol=2e-3, atol=2e-3 * total.max())
    c = res.cycles[-1]
    assert c.dissipated_mJ > 0 and c.work_mJ == pytest.approx(
        res.work[-1] - res.work[unload_ends[-2]]
    )


def test_history_is_committed_only_at_converged_states(exp) -> None:
    """Forced step cuts (max_iter=2) retry from the committed state: same curve."""
    path = np.r_[np.linspace(0.5, 10.0, 20), np.linspace(9.5, 4.0, 12)]
    a = solve_history(_solver(exp, True), path)
    b = solve_history(_solver(exp, True, max_iter=2), path)
    assert b.cuts.sum() > 0
    np.testing.assert_allclose(b.force, a.force, rtol=1e-5, atol=1e-6 * np.abs(a.force).max())


def test_monotone_solve_path_commits_too(exp) -> None:
    u = np.linspace(0.5, 10.0, 20)
    a = _solver(exp, True).solve_path(u)
    b = solve_history(_solver(exp, True), u)
    np.testing.assert_allclose(a.force, b.force, rtol=1e-8)
    assert a.force[-1] < _solver(exp, False).solve_path(u).force[-1]  # yielding pins soften


def test_newton_converges_quadratically_at_plastic_states(exp) -> None:
    res = solve_history(_solver(exp, True, rtol=1e-11, atol=1e-12), np.linspace(1.0, 10.0, 10))
    rates = []
    for h in res.residual_history[3:]:
        r = np.asarray(h)
        r = r[r > 1e-11]  # above round-off
        if r.size >= 3:
            rates.append(np.log(r[-1] / r[-2]) / np.log(r[-2] / r[-3]))
    assert rates and np.median(rates) > 1.6, rates


def test_bad_levels_and_histories_are_refused() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        check_levels([10, 5])
    with pytest.raises(ValueError, match="finite"):
        solve_history(None, [1.0, float("nan")])


def test_elastic_cycles_unload_to_the_reference(exp) -> None:
    """Without memory the force reaches zero only at u = 0: no residual, nothing dissipated."""
    res = cycle_history(_solver(exp, False), [4.0, 8.0], step=0.5)
    assert [c.residual_mm for c in res.cycles] == [0.0, 0.0]
    assert abs(res.force[-1]) < 1e-9 * np.abs(res.force).max()
    assert res.dissipated_energy.max() == 0.0
    np.testing.assert_allclose(res.work[-1], 0.0, atol=1e-3 * res.work.max())
