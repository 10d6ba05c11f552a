"""The large-system strategy of the path solver (``newton.LARGE_SYSTEM``) reaches the
same equilibria as the default one, with fewer factorisations.

The strategy (CG corrections and slopes preconditioned by the last factorisation, the
predictor of lowest energy, an energy Armijo line search) is switched on for systems of
at least 100 k unknowns; here its threshold is lowered so that a 30×30-cell sheet
(18 k unknowns) takes it. Reference: the same path with the default strategy. Both
converge to ``‖r‖∞ ≤ rtol · level + atol`` (rtol 1e-8), so forces may differ by about
that tolerance of the load level, not more.
"""

from __future__ import annotations

import numpy as np
import pytest

import bipanto
from bipanto.experiments import build, preset
from bipanto.solver import NewtonOptions, PathSolver, newton, sensitivity, state

N = 30
PATH = np.linspace(0.1, 1.0, 10) * 1.7 * N  # bench_scale.py's path: 10 % nominal strain


def _sheet(monkeypatch, large: bool):
    monkeypatch.setattr(newton, "LARGE_SYSTEM", 1000 if large else 10**9)
    monkeypatch.setattr(state, "TANGENT_CHUNK", 997)  # tangents assembled in chunks
    exp = build("sheet", "extension", N, N)
    ps = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    assert ps.large is large
    return ps, ps.solve_path(PATH)


@pytest.fixture(scope="module")
def paths():
    mp = pytest.MonkeyPatch()
    try:
        ref = _sheet(mp, False)
        big = _sheet(mp, True)
    finally:
        mp.undo()
    return ref, big


def test_large_strategy_reaches_the_same_equilibria(paths):
    (_, ref), (_, res) = paths
    assert res.complete and ref.complete
    # tolerance: rtol 1e-8 of the load level (the largest reaction, ~ the force here)
    np.testing.assert_allclose(res.force, ref.force, rtol=5e-8, atol=1e-9)
    np.testing.assert_allclose(res.positions, ref.positions, rtol=0, atol=1e-5)
    for r in (res.residual, ref.residual):
        assert np.all(r <= 1e-8 * np.abs(res.force).max() * 10 + 1e-9)


def test_large_strategy_replaces_factorisations_by_cg(paths):
    (ref_ps, _), (ps, _) = paths
    # measured: 12 -> 11 factorisations, 24 CG solves (slopes and one correction)
    assert ps.n_krylov > 0 and ps.n_inexact > 0
    assert ref_ps.n_krylov == 0 and ref_ps.n_inexact == 0
    assert ps.n_factorizations < ref_ps.n_factorizations
    assert sum(ps.predictors.values()) == len(PATH)  # every step chose a predictor


@pytest.mark.parametrize("name", ["A1", "A3"])
def test_small_systems_keep_the_default_strategy(name):
    exp = preset(name)
    ps = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    assert not ps.large
    ps.solve_path(np.linspace(2.5, 50.0, 20))
    assert ps.n_krylov == 0 and ps.n_inexact == 0 and not ps.predictors


def test_large_strategy_with_sensitivities(monkeypatch):
    """dF/dp from CG-refined solves agrees with the default strategy's."""
    out = {}
    for large in (False, True):
        monkeypatch.setattr(newton, "LARGE_SYSTEM", 1000 if large else 10**9)
        exp = build("sheet", "extension", 12, 12)
        ps = PathSolver(
            bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction(), NewtonOptions()
        )
        out[large] = ps.solve_path(PATH[:4] * 12 / N, sensitivities="force")
    for p, v in out[False].force_sensitivity.items():
        np.testing.assert_allclose(out[True].force_sensitivity[p], v, rtol=1e-6, atol=1e-9)


def test_a_refactorised_slope_hands_its_factorisation_on(monkeypatch):
    """When the slope's CG misses (here forced: one solve allowed), ``refined_solve``
    factorises the converged state's tangent, and the next step must start from that
    factorisation: calling the earlier one, stale since, makes the backend analyse and
    factorise that earlier matrix again beside the new one (on 300×300 cells a second
    2.7 GB factor and 0.95 GB analysis, found by memray)."""
    from bipanto.solver import linear

    monkeypatch.setattr(newton, "LARGE_SYSTEM", 1000)
    monkeypatch.setattr(sensitivity, "KRYLOV_MAXITER", 1)
    rebuilt = []
    call = linear._Generation.__call__

    def counting(self, b):
        if self._own is None and self._owner.generation != self._gen:
            rebuilt.append(b.shape)
        return call(self, b)

    monkeypatch.setattr(linear._Generation, "__call__", counting)
    refactorised = []
    refined = PathSolver.refined_solve

    def watching(self, *args, **kwargs):
        out = refined(self, *args, **kwargs)
        refactorised.append(self.refactored is not None)
        return out

    monkeypatch.setattr(PathSolver, "refined_solve", watching)
    exp = build("sheet", "extension", 20, 20)
    ps = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    res = ps.solve_path(np.linspace(0.1, 1.0, 5) * 1.7 * 20)
    assert res.complete
    assert any(refactorised)  # the case under test happened (main: 1 stale call here)
    assert rebuilt == []


def test_large_strategy_factorises_in_single_precision(paths, monkeypatch):
    """The large strategy factorises in float32 (half the factor's memory); the equilibria
    above are those of the double-precision reference. ``factor_precision="double"``
    and arc-length continuation (whose bordered solves are not refined) keep float64."""
    (ref_ps, _), (ps, _) = paths
    assert ps.single and ps.factorizer._refactor.single
    assert not ref_ps.single and not ref_ps.factorizer._refactor.single
    monkeypatch.setattr(newton, "LARGE_SYSTEM", 1000)
    exp = build("sheet", "extension", 10, 10)
    model = bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS)
    double = PathSolver(model, exp.reduction(), NewtonOptions(factor_precision="double"))
    assert double.large and not double.single
    from bipanto.solver.arclength import ArcLengthSolver

    arc = ArcLengthSolver(PathSolver(model, exp.reduction()))
    assert arc.ps.large and not arc.ps.single and arc.ps.factorizer.single_from is None


def test_cg_is_not_tried_on_an_indefinite_preconditioner(monkeypatch):
    """CG needs a positive definite preconditioner: after an LDLᵀ with negative pivots the
    large strategy factorises at once instead of spending solves on a CG that stops on
    the first non-positive ``r·M⁻¹r`` (300×300 cells: 2-3 solves each, steps 8-10)."""
    monkeypatch.setattr(newton, "LARGE_SYSTEM", 100)
    exp = build("sheet", "extension", 6, 6)
    ps = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    s = ps._state(ps.red.z0(), np.zeros(0), 1.0)
    A = ps.reduced_tangent(s)
    solve, _ = ps._factor(s, A)
    b = np.ones(A.shape[0])
    out = ps._pcg(A, b, solve, 1e-10, 25, 0.0, "test")
    assert out.converged and out.iterations >= 1  # positive definite: CG runs
    n = ps.n_solves
    ps.factorizer.n_negative = 3  # as after an LDLᵀ with three negative pivots
    out = ps._pcg(A, b, solve, 1e-10, 25, 0.0, "test")
    assert not out.converged and out.reason == "indefinite" and out.iterations == 0
    assert ps.n_solves == n


def test_large_strategy_offers_the_quintic_by_energy(paths, monkeypatch):
    """With the default ``predictor="quintic"`` a large system adds the Hermite quintic
    through its last three states to the candidates chosen by energy (its slopes are
    CG-exact); with ``"cubic"`` it is not offered. Either way the equilibria are the
    reference's (to the solver tolerance, as above)."""
    (_, ref), (ps, res) = paths
    assert ps.opt.predictor == "quintic"
    # steps 3-10 have three knots; 30×30 cells: the quintic was the lowest on 7 of them
    assert ps.predictors.get("quintic", 0) >= 3
    monkeypatch.setattr(newton, "LARGE_SYSTEM", 1000)
    exp = build("sheet", "extension", N, N)
    model = bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS)
    cubic = PathSolver(model, exp.reduction(), NewtonOptions(predictor="cubic"))
    out = cubic.solve_path(PATH)
    assert "quintic" not in cubic.predictors and sum(cubic.predictors.values()) == len(PATH)
    for r in (res, out):
        np.testing.assert_allclose(r.force, ref.force, rtol=5e-8, atol=1e-9)


def _large_sheet(monkeypatch, n: int = 10):
    monkeypatch.setattr(newton, "LARGE_SYSTEM", 100)
    exp = build("sheet", "extension", n, n)
    ps = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    assert ps.large
    return ps


def test_descend_takes_the_chord_step_to_the_energy_minimum(monkeypatch):
    """:meth:`PathSolver._descend`: the chord direction ``-M⁻¹ r`` of a positive definite
    ``M`` (here the reference state's tangent) descends the energy; the step goes to the
    minimum of the quadratic through ``E(0)``, ``E'(0)``, ``E(1)``, which on a smooth
    energy is near the minimum along the line. The opposite direction ascends: refused."""
    ps = _large_sheet(monkeypatch)
    s0 = ps._state(ps.red.z0(), np.zeros(0), 0.0)
    solve, _ = ps._factor(s0)
    # an overshooting guess: the reference positions moved by twice the step's slope
    u = 2.0
    dz = ps._tangent_direction(s0, solve)
    s = ps._state(ps.red.z0() + 2.0 * u * dz, np.zeros(0), u)
    d = -solve(s.r)
    full = ps._trial(s, d, 1.0)
    assert float(s.r @ d) < 0
    t = ps._descend(s, d, full)
    assert t is not None and ps.n_descents == 1
    alpha = float(np.abs(t.z - s.z).max() / np.abs(d).max())
    assert 0 < alpha <= 1
    # Armijo on the energy, and no worse than the full step or half the chosen one
    assert t.energy <= s.energy + 1e-4 * alpha * float(s.r @ d)
    assert t.energy <= full.energy + 1e-12 * abs(full.energy)
    assert t.energy <= ps._trial(s, d, 0.5 * alpha).energy
    assert ps._descend(s, -d, ps._trial(s, -d, 1.0)) is None and ps.n_descents == 1


def test_a_short_cg_correction_is_taken_once_in_a_row(monkeypatch):
    """A CG correction that misses the forcing (1e-3 of the residual) within its solves
    but brought the linear residual below :data:`newton.KRYLOV_SHORT` of the nonlinear
    one is taken, not twice in a row; one that did not reach it is refused (the caller
    factorises). 10×10 cells, the reference state's factorisation as preconditioner of
    the tangent at u = 5 mm (measured: CG at 0.107, 0.015 and 0.0021 of the residual
    after 1, 3 and 4 solves)."""
    ps = _large_sheet(monkeypatch)
    s0 = ps._state(ps.red.z0(), np.zeros(0), 0.0)
    solve, _ = ps._factor(s0)
    u = 5.0
    s = ps._state(ps.red.z0() + u * ps._tangent_direction(s0, solve), np.zeros(0), u, order=1)
    tol = 1e-8 * s.level
    monkeypatch.setattr(newton, "NEWTON_KRYLOV_MAXITER", 1)
    d, A = ps._inexact_correction(s, solve, s.r, tol)
    assert d is None and A is not None and ps.n_krylov_short == 0  # 0.107 > 0.1: refused
    monkeypatch.setattr(newton, "NEWTON_KRYLOV_MAXITER", 3)
    d, A = ps._inexact_correction(s, solve, s.r, tol)
    assert d is not None and A is None and ps.n_krylov_short == 1
    K = ps.reduced_tangent(s)
    linear = np.abs(K @ d + s.r).max()
    assert 1e-3 * s.res < linear <= newton.KRYLOV_SHORT * s.res
    d, A = ps._inexact_correction(s, solve, s.r, tol)  # the next miss: refused
    assert d is None and ps.n_krylov_short == 1
    monkeypatch.setattr(newton, "NEWTON_KRYLOV_MAXITER", 6)
    d, A = ps._inexact_correction(s, solve, s.r, tol)  # within the forcing: taken
    assert d is not None and np.abs(K @ d + s.r).max() <= 1e-3 * s.res
    assert ps.n_krylov_short == 1 and not ps._short_last
