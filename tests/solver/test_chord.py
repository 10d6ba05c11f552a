"""Chord steps and refined solves: the same equilibria and sensitivities with fewer factorisations.

Reference: the same solver with ``chord=0`` (a factorisation for every correction, as
before chord steps existed). Both converge to ``‖r‖∞ ≤ rtol · level + atol``, so their
forces may differ by about that tolerance (1e-8 of the load level), not more (observed:
1.1e-8 of the force on A1 and A3).
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringModel
from bipanto.experiments import preset
from bipanto.solver import NewtonOptions, PathSolver

U = np.linspace(2.5, 50.0, 20)


def _solve(name: str, sensitivities: bool = False, **kw):
    # chord steps serve the cubic predictor (the quintic's guess is factorised at once)
    kw.setdefault("predictor", "cubic")
    exp = preset(name)
    ps = PathSolver(SpringModel(exp.network, PAPER_PARAMS), exp.reduction(), NewtonOptions(**kw))
    return ps, ps.solve_path(U, sensitivities=sensitivities)


@pytest.mark.parametrize("name", ["A1", "A3"])
def test_chord_steps_save_factorisations_not_accuracy(name):
    ref_ps, ref = _solve(name, chord=0.0)
    ps, res = _solve(name)
    assert ref_ps.n_chord == 0 and ps.n_chord > 0
    # measured: A1 47 -> 27, A3 42 -> 24
    assert ps.n_factorizations < 0.7 * ref_ps.n_factorizations
    # each is within the tolerance of the exact equilibrium (rtol 1e-8 of the largest
    # single reaction, a fraction of F), so they may differ by a few 1e-8 of F
    np.testing.assert_allclose(res.force, ref.force, rtol=5e-8, atol=1e-9)
    # the soft directions take the tolerance in mm (A3: 3e-6 mm on a 150 mm sheet)
    np.testing.assert_allclose(res.positions, ref.positions, rtol=0, atol=1e-5)
    # every correction, chord or Newton, lowered the residual of its step
    for h in res.residual_history:
        assert all(b < a for a, b in zip(h, h[1:]))


def test_refined_sensitivities_match_those_of_fresh_factorisations():
    _, ref = _solve("A3", sensitivities=True, chord=0.0)
    ps, res = _solve("A3", sensitivities=True)
    assert ps.n_refinements > 0
    for p, v in ref.force_sensitivity.items():
        # the states differ by the solver tolerance, the derivatives by no more than that
        # times the path's sensitivity to the state (observed 9e-8 for k_r2)
        np.testing.assert_allclose(res.force_sensitivity[p], v, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(
            res.position_sensitivity[p], ref.position_sensitivity[p], atol=1e-5
        )


def test_refined_solve_reaches_the_direct_solution():
    """On the tangent of a converged state, from the factorisation of another state."""
    exp = preset("A1")
    ps = PathSolver(SpringModel(exp.network, PAPER_PARAMS), exp.reduction())
    z = ps.red.z0()
    near = ps._state(z, np.zeros(0), 20.0)
    s = ps._state(z + 1e-3 * np.sin(np.arange(z.size)), np.zeros(0), 20.3)
    solve, _ = ps._factor(near)
    ps.factored_state = near
    B = np.random.default_rng(1).standard_normal((ps.red.nz, 3))
    X = ps.refined_solve(s, solve, B)
    A = ps.reduced_tangent(s)
    direct = np.linalg.solve(A.toarray(), B)
    np.testing.assert_allclose(X, direct, rtol=1e-9, atol=1e-12 * np.abs(direct).max())
    assert ps.n_refinements >= 1  # the factorisation was not of A itself
