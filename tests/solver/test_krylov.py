"""Preconditioned CG (solver.krylov) with the factorisation of a nearby matrix."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bipanto.solver.krylov import pcg


def _laplacian(n: int, soft: float = 1.0) -> sp.csr_matrix:
    """1-D chain of springs (stiffness 1, the middle one ``soft``), both ends clamped."""
    k = np.ones(n + 1)
    k[n // 2] = soft
    main = k[:-1] + k[1:]
    return sp.diags([-k[1:-1], main, -k[1:-1]], [-1, 0, 1], format="csr")


def test_pcg_with_an_exact_preconditioner_takes_one_solve():
    A = _laplacian(50)
    b = np.random.default_rng(0).standard_normal(50)
    out = pcg(A, b, spla.factorized(A.tocsc()), 1e-13, 10)
    assert out.converged and out.iterations == 1 and out.reason == "converged"
    np.testing.assert_allclose(out.x, np.linalg.solve(A.toarray(), b), rtol=1e-10)


def test_pcg_with_a_nearby_factorisation_needs_few_solves():
    """A changed soft spring is a rank-one change: CG needs about two solves for it
    (exact arithmetic: at most 1 + rank), where refinement with the old factor crawls."""
    A, M = _laplacian(200, soft=1e-3), _laplacian(200, soft=0.3)
    b = np.random.default_rng(1).standard_normal(200)
    solve = spla.factorized(M.tocsc())
    out = pcg(A, b, solve, 1e-13, 25)
    assert out.converged and out.iterations <= 4
    exact = np.linalg.solve(A.toarray(), b)
    np.testing.assert_allclose(out.x, exact, rtol=1e-9, atol=1e-12 * np.abs(exact).max())
    assert out.relative_residual <= 1e-13
    # iterative refinement (Richardson) with the same factor contracts by ‖M⁻¹(A-M)‖ ≈ 1
    x = solve(b)
    for _ in range(4):
        x = x + solve(b - A @ x)
    assert np.abs(A @ x - b).max() > 1e3 * np.abs(A @ out.x - b).max()


def test_pcg_absolute_tolerance_stops_early():
    A, M = _laplacian(200, soft=1e-3), _laplacian(200, soft=0.3)
    b = np.random.default_rng(2).standard_normal(200)
    solve = spla.factorized(M.tocsc())
    r0 = np.abs(b - A @ solve(b)).max()
    out = pcg(A, b, solve, 0.0, 25, atol=0.5 * r0)
    assert out.converged
    assert np.abs(A @ out.x - b).max() <= 0.5 * r0


def test_pcg_reports_indefinite_matrices_and_the_iteration_limit():
    A = _laplacian(60)
    b = np.random.default_rng(3).standard_normal(60)
    shifted = (A - 1.0 * sp.eye(60)).tocsr()  # about half the eigenvalues negative
    out = pcg(shifted, b, lambda v: v, 1e-13, 200)
    assert not out.converged and out.reason == "indefinite"
    out = pcg(A, b, lambda v: v, 1e-13, 3)
    assert not out.converged and out.reason == "maxiter" and out.iterations == 3


def test_pcg_patience_lets_cg_resolve_outlying_modes():
    """Six springs softened by 3e-4 … 0.3 against the preconditioner: in exact arithmetic
    CG needs about 1 + 6 solves (rank-six change), gaining little over the first four.
    Projected from those, the rate stops CG (``patience`` 4); with 10 it converges."""
    k = np.ones(201)

    def chain(k):
        return sp.diags([-k[1:-1], k[:-1] + k[1:], -k[1:-1]], [-1, 0, 1], format="csc")

    soft = k.copy()
    soft[[20, 50, 80, 110, 140, 170]] = [1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3]
    A = chain(soft).tocsr()
    solve = spla.factorized(chain(k))
    b = np.random.default_rng(5).standard_normal(200)
    early = pcg(A, b, solve, 1e-12, 25, patience=4)
    assert not early.converged and early.reason == "maxiter" and early.iterations == 4
    out = pcg(A, b, solve, 1e-12, 25, patience=10)
    assert out.converged and out.iterations <= 1 + 6 + 2
    np.testing.assert_allclose(A @ out.x, b, atol=1e-9)
