"""The quintic Hermite predictor and its exact slopes (``NewtonOptions.predictor``).

References: a polynomial of degree 5 is its own Hermite interpolant through three knots
(values and derivatives), and two knots give the cubic of :func:`predictors.hermite`; the
slopes the quintic uses are compared with a direct sparse solve of each converged
state's own reduced tangent, ``dz/du = -K_r⁻¹ Jᵀ K q_u`` (independent of the residual
differences that correct them); the paths are compared with the cubic predictor's,
both converged to ``‖r‖∞ ≤ rtol · level + atol`` (so forces agree to a few 1e-8 of F,
as in ``test_chord.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from bipanto import PAPER_PARAMS, SpringModel
from bipanto.experiments import preset
from bipanto.solver import ConvergenceError, NewtonOptions, PathSolver
from bipanto.solver.predictors import hermite, hermite_knots

U = np.linspace(2.5, 50.0, 20)


def test_hermite_knots_reproduce_a_quintic_and_the_cubic():
    rng = np.random.default_rng(3)
    c = rng.standard_normal((6, 4))  # four components, degree 5

    def p(u):
        return sum(c[k] * u**k for k in range(6))

    def dp(u):
        return sum(k * c[k] * u ** (k - 1) for k in range(1, 6))

    knots = [(u, p(u), dp(u)) for u in (0.0, 0.7, 1.5)]
    for u in (0.3, 1.5, 2.0, 3.5):  # inside and beyond the knots
        val, der = hermite_knots(knots, u, derivative=True)
        np.testing.assert_allclose(val, p(u), rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(der, dp(u), rtol=1e-11, atol=1e-11)
    # two knots: the cubic Hermite extrapolation of the cubic predictor, unequal spacing
    (u0, z0, m0), (u1, z1, m1) = knots[1:]
    np.testing.assert_allclose(
        hermite_knots(knots[1:], 2.4), hermite(u0, z0, m0, u1, z1, m1, 2.4), rtol=1e-13
    )


class _Recording(PathSolver):
    """Keeps every (state, slope) the quintic predictor was given."""

    def _exact_slope(self, s, solve, m_guess):
        m = super()._exact_slope(s, solve, m_guess)
        self.slopes.append((s, m))
        return m


def _solve(name: str, cls=PathSolver, **kw):
    kw.setdefault("predictor", "quintic")
    exp = preset(name)
    ps = cls(SpringModel(exp.network, PAPER_PARAMS), exp.reduction(), NewtonOptions(**kw))
    ps.slopes = []
    return ps, ps.solve_path(U)


@pytest.mark.parametrize("name", ["A1", "A3"])  # A3: a rigid body on a pivot
def test_slopes_match_a_direct_solve_of_each_state(name):
    ps, _ = _solve(name, _Recording)
    assert ps.quintic and len(ps.slopes) == len(U)
    worst = 0.0
    for s, m in ps.slopes:
        A = ps.reduced_tangent(s)
        Kqu, _ = ps._load_tangent(s)
        exact = -spla.spsolve(A.tocsc(), ps.red.JT(Kqu, s.w))
        worst = max(worst, np.abs(m - exact).max() / np.abs(exact).max())
    # measured: A1 1.7e-8 … 5.2e-7, A3 1.9e-8 … 9.3e-8 (the states themselves are 1e-9 … 1e-13
    # of the load level from equilibrium); the iterate's slope of the cubic: 1e-6 … 1e-2
    assert worst < 1e-6


@pytest.mark.parametrize("name", ["A1", "A3"])
def test_quintic_reaches_the_cubic_path_with_fewer_iterates(name):
    ref_ps, ref = _solve(name, predictor="cubic")
    ps, res = _solve(name)
    np.testing.assert_allclose(res.force, ref.force, rtol=5e-8, atol=1e-9)
    np.testing.assert_allclose(res.positions, ref.positions, rtol=0, atol=1e-5)
    # measured: factorisations A1 27 -> 23, A3 24 -> 22; solves A1 92 -> 67, A3 130 -> 64
    assert ps.n_factorizations <= ref_ps.n_factorizations
    assert ps.n_solves < 0.8 * ref_ps.n_solves
    for h in res.residual_history:  # every correction lowered the residual of its step
        assert all(b < a for a, b in zip(h, h[1:]))


def test_one_newton_correction_per_step_mid_path():
    """A1 from 7.5 to 40 mm: the quintic guess (≤ 1e-4 of the load level) is factorised
    and one Newton correction meets the tolerance (1e-8 of the level)."""
    _, res = _solve("A1")
    mid = [h for u, h in zip(res.displacement, res.residual_history) if 7.5 <= u <= 40.0]
    assert len(mid) == 14
    assert all(len(h) == 2 for h in mid), [len(h) for h in mid]


def test_models_with_history_and_the_cubic_option_take_the_cubic():
    """The residual differences of the exact slope would see the committed history."""
    exp = preset("A1")

    class WithHistory(SpringModel):
        def commit(self, q):  # a model with memory (plasticity) has one
            pass

    quintic = NewtonOptions(predictor="quintic")
    red = exp.reduction()
    assert PathSolver(SpringModel(exp.network, PAPER_PARAMS), red, quintic).quintic
    assert not PathSolver(WithHistory(exp.network, PAPER_PARAMS), red, quintic).quintic
    cubic = NewtonOptions(predictor="cubic")
    assert not PathSolver(SpringModel(exp.network, PAPER_PARAMS), red, cubic).quintic


def test_the_quintic_is_the_default():
    assert NewtonOptions().predictor == "quintic"
    exp = preset("A1")
    assert PathSolver(SpringModel(exp.network, PAPER_PARAMS), exp.reduction()).quintic
    with pytest.raises(ValueError, match="predictor must be one of"):
        NewtonOptions(predictor="quartic")


class _Astray(PathSolver):
    """The quintic's guesses not a number: its path must fail (a residual of NaN ends
    Newton's iterations at once, every step cut too)."""

    def _hermite_guess(self, z, dz_du, poly, u, lam):
        z_guess, m = super()._hermite_guess(z, dz_du, poly, u, lam)
        return z_guess + np.nan, m


def test_a_path_the_quintic_fails_is_followed_again_with_the_cubic():
    """The whole path again from u = 0 with the cubic: main's cubic path, bit for bit
    the same forces as ``predictor="cubic"``, each state reported once."""
    exp = preset("A1")
    model = SpringModel(exp.network, PAPER_PARAMS)
    ps = _Astray(model, exp.reduction())
    calls = []
    res = ps.solve_path(U[:6], progress=calls.append, name="A1")
    assert ps.n_fallbacks == 1 and res.complete
    assert sum(calls) == 6 and res.displacement.size == 6
    ref = PathSolver(model, exp.reduction(), NewtonOptions(predictor="cubic"))
    np.testing.assert_array_equal(res.force, ref.solve_path(U[:6]).force)
    assert ps.quintic  # the next path starts with the quintic again


def test_a_path_neither_follows_still_raises():
    """A failure of the cubic too is reported as before (a ConvergenceError with the
    partial result), after both tries."""
    exp = preset("A1")
    model = SpringModel(exp.network, PAPER_PARAMS)
    opt = NewtonOptions(max_iter=1, max_cuts=1)
    ps = _Astray(model, exp.reduction(), opt)
    with pytest.raises(ConvergenceError) as err:
        ps.solve_path(U, name="A1")
    assert ps.n_fallbacks == 1
    assert not err.value.result.complete


def test_the_diagnosis_tutorials_b1_at_its_start_parameters():
    """B1 of ``data/concealed-contact`` at the diagnosis tutorial's baseline start
    (``k_e`` 35.9, ``k_r1`` 27.7, ``k_r2`` 15.8; 40 steps to 50 mm): near 47.8 mm the
    path passes close to a limit point (smallest tangent eigenvalue ~4e-4 N/mm), where
    the quintic's guesses failed every step cut; the default follows it to 50 mm and
    ends on the cubic's path."""
    exp = preset("B1")
    params = {"k_e": 35.9, "k_r1": 27.7, "k_r2": 15.8}
    u = np.linspace(0.0, 50.0, 41)[1:]
    ps = PathSolver(SpringModel(exp.network, params), exp.reduction())
    res = ps.solve_path(u)
    ref = PathSolver(
        SpringModel(exp.network, params), exp.reduction(), NewtonOptions(predictor="cubic")
    ).solve_path(u)
    assert res.complete and res.displacement[-1] == 50.0
    np.testing.assert_allclose(res.force, ref.force, rtol=5e-8, atol=1e-9)
