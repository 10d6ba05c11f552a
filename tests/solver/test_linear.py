"""Sparse direct solves behind ``factorize``: SPD, symmetric indefinite, singular."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from bipanto.solver import SingularTangentError, factorize
from bipanto.solver.linear import Factorizer, cholmod_available


def _spd(n=30, seed=0):
    rng = np.random.default_rng(seed)
    B = sp.random(n, n, density=0.2, random_state=rng) + sp.eye(n)
    return (B @ B.T + sp.eye(n)).tocsr()


_NEEDS_CHOLMOD = [
    pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse not installed"),
]


@pytest.mark.parametrize("method", ["splu", pytest.param("cholmod", marks=_NEEDS_CHOLMOD)])
def test_spd_solve(method):
    A = _spd()
    b = np.arange(30.0)
    x = factorize(A, method)(b)
    np.testing.assert_allclose(A @ x, b, rtol=1e-10, atol=1e-10)


def test_saddle_point_solve():
    """Indefinite KKT matrix [[K, Gᵀ], [G, 0]] (as used with Bilateral constraints)."""
    K = _spd(10)
    G = sp.csr_matrix(np.eye(10)[:3])
    A = sp.bmat([[K, G.T], [G, None]], format="csc")
    b = np.ones(13)
    x = factorize(A, "splu")(b)
    np.testing.assert_allclose(A @ x, b, rtol=1e-10, atol=1e-10)


def test_multiple_right_hand_sides():
    A = _spd()
    B = np.random.default_rng(1).standard_normal((30, 3))
    X = factorize(A)(B)
    np.testing.assert_allclose(A @ X, B, rtol=1e-10, atol=1e-10)


def test_singular_raises():
    A = sp.csr_matrix(np.diag([1.0, 2.0, 0.0]))
    with pytest.raises(SingularTangentError):
        factorize(A)


@pytest.mark.parametrize("method", ["auto", "splu", pytest.param("cholmod", marks=_NEEDS_CHOLMOD)])
def test_factorizer_reuses_pattern_with_new_values(method):
    """Same sparsity, new values: the solve uses the new values (symbolic reuse only);
    a different sparsity pattern is analysed afresh."""
    fac = Factorizer(method)
    A1 = _spd(40, seed=3)
    A2 = (A1 + A1.multiply(A1 > 0) * 0.5 + 3 * sp.eye(40)).tocsr()  # same pattern
    b = np.linspace(-1.0, 1.0, 40)
    for A in (A1, A2, _spd(40, seed=9), A1):
        np.testing.assert_allclose(A @ fac(A)(b), b, rtol=1e-9, atol=1e-10)


def test_factorizer_indefinite_symmetric():
    """A symmetric indefinite matrix (e.g. a tangent past a bifurcation) is solved
    accurately, whichever backend is used (CHOLMOD may not take it as SPD)."""
    fac = Factorizer("auto")
    A = sp.csr_matrix(np.diag([2.0, -1.0, 3.0]) + 0.1 * np.ones((3, 3)))
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(A @ fac(A)(b), b, rtol=1e-12)
    np.testing.assert_allclose(A @ fac(A, symmetric=False)(b), b, rtol=1e-12)


@pytest.mark.parametrize("method", ["splu", pytest.param("cholmod", marks=_NEEDS_CHOLMOD)])
def test_factorizer_indefinite_needs_pivoting(method):
    """Indefinite and well conditioned (eigenvalues ≈ 1.618, -0.618) but with a tiny
    leading diagonal pivot: only a pivoting factorisation solves it accurately."""
    A = sp.csr_matrix(np.array([[1e-20, 1.0], [1.0, 1.0]]))
    b = np.array([1.0, 2.0])  # exact solution (1, 1)
    x = Factorizer(method)(A)(b)
    np.testing.assert_allclose(x, [1.0, 1.0], rtol=1e-10)


def test_factorizer_rejects_unknown_method():
    with pytest.raises(ValueError, match="umfpack"):
        Factorizer("umfpack")


@pytest.mark.parametrize("method", ["pardiso", "qdldl"])
def test_stale_solve_of_a_refactorised_pattern_stays_correct(method):
    """A solve kept from an earlier factorisation of the same pattern solves its own matrix
    (the backend refactorises in place; the old solve must not use the new values)."""
    from bipanto.solver.linear import available_methods

    if method not in available_methods():
        pytest.skip(f"{method} not installed")
    fac = Factorizer(method)
    A1 = _spd(40, seed=3)
    A2 = (A1 + 3 * sp.eye(40)).tocsr()
    b = np.linspace(-1.0, 1.0, 40)
    s1 = fac(A1)
    s2 = fac(A2)
    np.testing.assert_allclose(A2 @ s2(b), b, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(A1 @ s1(b), b, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("method", ["pardiso", "qdldl"])
def test_ldlt_backends_report_the_inertia(method):
    """Negative pivots of LDLᵀ = negative eigenvalues (Sylvester), checked densely."""
    from bipanto.solver.linear import available_methods

    if method not in available_methods():
        pytest.skip(f"{method} not installed")
    fac = Factorizer(method)
    A = _spd(40, seed=5)
    w = np.linalg.eigvalsh(A.toarray())
    for shift in (0.0, 0.5 * (w[2] + w[3]), 0.5 * (w[9] + w[10])):
        M = (A - shift * sp.eye(40)).tocsr()
        x = fac(M)(np.ones(40))
        assert fac.n_negative == int(np.count_nonzero(w < shift))
        np.testing.assert_allclose(M @ x, np.ones(40), rtol=1e-8, atol=1e-9)


def test_pardiso_threads_by_size_and_load(monkeypatch):
    """One MKL thread on small systems; all cores on large ones only while they are idle."""
    from bipanto.solver import pardiso

    monkeypatch.delenv("BIPANTO_PARDISO_THREADS", raising=False)
    monkeypatch.setattr(pardiso.os, "cpu_count", lambda: 2)
    big = pardiso.PARALLEL_UNKNOWNS
    monkeypatch.setattr(pardiso, "_LARGE_THREADS", None)  # a fresh process
    monkeypatch.setattr(pardiso.os, "getloadavg", lambda: (0.4, 0.4, 0.4))
    assert pardiso._threads_for(1618) == 1 and pardiso._threads_for(big) == 0
    monkeypatch.setattr(pardiso, "_LARGE_THREADS", None)
    monkeypatch.setattr(pardiso.os, "getloadavg", lambda: (5.0, 5.0, 5.0))
    assert pardiso._threads_for(big) == 1
    monkeypatch.setenv("BIPANTO_PARDISO_THREADS", "2")
    assert pardiso._threads_for(1618) == 2
    monkeypatch.setenv("BIPANTO_PARDISO_THREADS", "two")
    with pytest.raises(ValueError, match="BIPANTO_PARDISO_THREADS must be an integer"):
        pardiso._threads_for(big)


def test_pardiso_threads_are_chosen_once_per_process(monkeypatch):
    """The load is read at the first large analysis only: later ones keep its choice."""
    from bipanto.solver import pardiso

    monkeypatch.delenv("BIPANTO_PARDISO_THREADS", raising=False)
    monkeypatch.setattr(pardiso.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(pardiso, "_LARGE_THREADS", None)
    reads = []

    def load(value):
        def getloadavg():
            reads.append(value)
            return (value, value, value)

        return getloadavg

    big = pardiso.PARALLEL_UNKNOWNS
    monkeypatch.setattr(pardiso.os, "getloadavg", load(0.5))
    assert pardiso._threads_for(10) == 1 and reads == []  # small systems read no load
    assert pardiso._threads_for(big) == 0
    monkeypatch.setattr(pardiso.os, "getloadavg", load(7.0))  # the machine got busy
    assert pardiso._threads_for(big) == 0 and pardiso._threads_for(4 * big) == 0
    assert reads == [0.5]
    # the other way round: chosen at a busy moment, kept when the machine is idle
    monkeypatch.setattr(pardiso, "_LARGE_THREADS", None)
    assert pardiso._threads_for(big) == 1
    monkeypatch.setattr(pardiso.os, "getloadavg", load(0.1))
    assert pardiso._threads_for(big) == 1
    # an explicit count still overrides the kept choice
    monkeypatch.setenv("BIPANTO_PARDISO_THREADS", "2")
    assert pardiso._threads_for(big) == 2


def _laplacian(n: int) -> sp.csr_matrix:
    """5-point Laplacian of an ``n×n`` grid (Dirichlet), SPD with cond ≈ (2n/π)²."""
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    return (sp.kron(sp.eye(n), T) + sp.kron(T, sp.eye(n))).tocsr()


def test_single_precision_pardiso_halves_the_factor():
    """``single``: PARDISO's float32 factor is half the double one (its own count,
    iparm(17)), its solves are accurate to float32 round-off times the condition number,
    not to double's, and both give the same inertia of an indefinite matrix."""
    from bipanto.solver import pardiso

    if not pardiso.available():
        pytest.skip("pypardiso not installed")
    A = _laplacian(60)  # 3600 unknowns, cond ≈ 1.5e3
    b = np.sin(np.arange(A.shape[0], dtype=float))
    out = {}
    for single in (False, True):
        F = pardiso.PardisoLDL(A, mtype=2, single=single)
        F.factor(A)
        x = F.solve(b)
        assert x.dtype == np.float64
        rel = np.abs(A @ x - b).max() / np.abs(b).max()
        out[single] = (int(F.iparm[16]), rel)
    assert out[True][0] < 0.6 * out[False][0]  # kB of the numerical factor
    assert out[False][1] < 1e-12
    eps32 = float(np.finfo(np.float32).eps)
    assert 1e-12 < out[True][1] < 100 * eps32 * 1.5e3
    # inertia: a shift between the 5th and 6th eigenvalues (sin² closed form) leaves 5
    # (or more, with multiplicities) negative pivots in both precisions
    n = 60
    lam = np.sort(
        (4 * np.sin(np.arange(1, n + 1) * np.pi / (2 * (n + 1))) ** 2)[:, None]
        + (4 * np.sin(np.arange(1, n + 1) * np.pi / (2 * (n + 1))) ** 2)[None, :],
        axis=None,
    )
    shift = 0.5 * (lam[5] + lam[6])
    M = (A - shift * sp.eye(A.shape[0])).tocsr()
    for single in (False, True):
        F = pardiso.PardisoLDL(M, mtype=-2, single=single)
        F.factor(M)
        assert F.n_negative == int(np.count_nonzero(lam < shift))


def test_factorizer_single_from_switches_by_size():
    """``Factorizer(single_from=N)`` factorises matrices of ≥ N unknowns in float32 (their
    solves no longer meet double-precision residuals) and smaller ones in float64."""
    from bipanto.solver.linear import available_methods

    if "pardiso" not in available_methods():
        pytest.skip("pypardiso not installed")
    fac = Factorizer("pardiso", pool=False, single_from=2000)
    small, big = _laplacian(20), _laplacian(60)
    for A, single in ((small, False), (big, True)):
        b = np.cos(np.arange(A.shape[0], dtype=float))
        x = fac(A)(b)
        assert fac._refactor.single is single
        rel = np.abs(A @ x - b).max() / np.abs(b).max()
        assert bool(rel > 1e-12) is single


def test_large_symmetric_pardiso_keeps_one_analysis(monkeypatch):
    """From ``LDL_ONLY_UNKNOWNS`` on, the first indefinite matrix frees the Cholesky's
    analysis and the LDLᵀ (sharing its pattern arrays) factorises every later matrix;
    the inertia stays exact (shifts of the grid Laplacian, eigenvalues in closed form)."""
    from bipanto.solver import pardiso

    if not pardiso.available():
        pytest.skip("pypardiso not installed")
    n = 30
    A = _laplacian(n)
    s1 = 4 * np.sin(np.arange(1, n + 1) * np.pi / (2 * (n + 1))) ** 2
    lam = np.sort((s1[:, None] + s1[None, :]).ravel())
    shift = 0.5 * (lam[2] + lam[3])
    M = (A - shift * sp.eye(n * n)).tocsr()
    b = np.ones(n * n)
    for limit, keeps in ((10**9, True), (100, False)):
        monkeypatch.setattr(pardiso, "LDL_ONLY_UNKNOWNS", limit)
        F = pardiso.SymmetricPardiso(A)
        F.factor(A)
        assert F.n_negative == 0 and F._ldl is None
        F.factor(M)
        assert F.n_negative == int(np.count_nonzero(lam < shift))
        np.testing.assert_allclose(M @ F.solve(b), b, rtol=1e-9)
        assert (F._spd is not None) is keeps
        assert F._ldl.indices is (F._spd.indices if keeps else F._ldl.indices)
        F.factor(A)  # after an indefinite matrix the next goes to the LDLᵀ anyway
        assert F.n_negative == 0 and F._active is F._ldl
        F.factor(A)  # positive definite again: the Cholesky, or the LDLᵀ without it
        assert F.n_negative == 0 and (F._active is F._spd) is keeps
        np.testing.assert_allclose(A @ F.solve(b), b, rtol=1e-9)
        assert F.alive


def test_stale_single_precision_solve_raises():
    """A single-precision factorisation keeps no matrix: solving with it after its pattern
    was refactorised is an error naming the cause, not a silently wrong answer."""
    from bipanto.solver.linear import available_methods

    if "pardiso" not in available_methods():
        pytest.skip("pypardiso not installed")
    fac = Factorizer("pardiso", pool=False, single_from=100)
    A1 = _laplacian(20)
    s1 = fac(A1)
    s2 = fac((A1 + sp.eye(400)).tocsr())
    b = np.ones(400)
    assert np.abs((A1 + sp.eye(400)) @ s2(b) - b).max() < 1e-4
    with pytest.raises(RuntimeError, match="single-precision factorisation of 400 unknowns"):
        s1(b)
