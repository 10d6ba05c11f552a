"""Stability monitor against an analytic buckling case; linear solvers and kernels agree.

Buckling reference (derived here): two bars of rest length L joined by a
rotational spring k at the middle node, ends pinned, the far end pushed in by
u. In the straight state each bar has length l = L - u/2 and axial force
N = k_e (l - L). The lateral stiffness of the middle node is the hinge's
k (2/l)² (the turn angle is -2 atan(w/l)) plus the geometric stiffness N/l of
each bar: λ = 4k/l² + 2N/l, which crosses zero at the discrete Euler load
N = -2k/l.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import bipanto
from bipanto.constraints import Fixed, Prescribed
from bipanto.experiments import Experiment
from bipanto.lattice import chain
from bipanto.solver import NewtonOptions
from bipanto.solver.linear import cholmod_available


def test_stability_monitor_matches_discrete_euler_buckling():
    L, k_e, k = 10.0, 100.0, 50.0
    net = chain(2, length=L)
    exp = Experiment("column", net, (Fixed("first"), Prescribed("last", direction=(-1.0, 0.0))))
    model = bipanto.SpringModel(
        net, {"k_e": k_e, "k_r": k}, family_parameters={"bar": "k_e", "bend": "k_r"}
    )
    u_cr = 4 * k / (L * k_e)  # from N = -2k/l with l ≈ L (first order)
    u = np.linspace(0.2, 2.0, 10) * u_cr
    # solved well below the 1e-9 of the comparison (the default rtol is 1e-8 of the load)
    opts = NewtonOptions(stability=True, rtol=1e-12, atol=1e-12)
    res = bipanto.simulate(exp, model.params, u, opts, model=model)
    l = L - u / 2
    N = k_e * (l - L)
    lam = 4 * k / l**2 + 2 * N / l
    assert res.min_eigenvalue is not None
    np.testing.assert_allclose(res.min_eigenvalue, lam, rtol=1e-9, atol=1e-9)
    assert res.min_eigenvalue[0] > 0 > res.min_eigenvalue[-1]  # stability is lost
    # the reported force is the reaction along the driving direction (-x): +N·(-1)
    np.testing.assert_allclose(res.force, -N, rtol=1e-9)


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse not installed")
def test_cholmod_and_superlu_give_the_same_curve():
    u = np.linspace(2.5, 50, 20)
    a = bipanto.simulate("A3", bipanto.PAPER_PARAMS, u, NewtonOptions(linear_solver="splu"))
    b = bipanto.simulate("A3", bipanto.PAPER_PARAMS, u, NewtonOptions(linear_solver="cholmod"))
    np.testing.assert_allclose(a.force, b.force, rtol=1e-8)
    np.testing.assert_allclose(a.rotations, b.rotations, rtol=1e-8, atol=1e-12)


def test_numpy_kernels_without_numba_give_the_same_curve():
    code = (
        "import numpy as np, bipanto, json;"
        "from bipanto.elements import compiled;"
        "r = bipanto.simulate('B1', bipanto.PAPER_PARAMS, np.linspace(5, 40, 8));"
        "print(json.dumps([compiled.AVAILABLE, r.force.tolist()]))"
    )
    env = dict(os.environ, BIPANTO_NUMBA="0")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    import json

    flag, force = json.loads(out.stdout.strip().splitlines()[-1])
    assert flag is False
    ref = bipanto.simulate("B1", bipanto.PAPER_PARAMS, np.linspace(5, 40, 8))
    np.testing.assert_allclose(force, ref.force, rtol=1e-8)


def test_branch_jump_guard_cuts_steps_without_changing_the_path():
    """An absurdly strict guard forces step cuts (the predictor is never that good),
    while the equilibria reached are the same as with the default guard."""
    u = np.linspace(5.0, 30.0, 6)
    ref = bipanto.simulate("A1", bipanto.PAPER_PARAMS, u)
    strict = bipanto.simulate(
        "A1", bipanto.PAPER_PARAMS, u, NewtonOptions(max_correction=1e-9, max_cuts=3)
    )
    assert ref.cuts.sum() == 0 and strict.cuts.sum() > 0
    np.testing.assert_allclose(strict.force, ref.force, rtol=1e-8)
    with pytest.raises(ValueError, match="max_correction"):
        NewtonOptions(max_correction=-1.0)


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse not installed")
def test_large_indefinite_systems_use_checked_ldlt(monkeypatch):
    """Above ``LARGE`` unknowns an indefinite tangent goes to CHOLMOD's LDL^T (SuperLU's
    fill would exhaust memory), accepted only when its solve is accurate; a matrix that
    needs pivoting still ends with SuperLU. Reference: numpy's dense solve."""
    import scipy.sparse as sp

    from bipanto.solver import linear

    monkeypatch.setattr(linear, "LARGE", 2)
    A = sp.csr_matrix(np.diag([2.0, -1.0, 3.0, 4.0]) + 0.1 * np.ones((4, 4)))
    b = np.arange(1.0, 5.0)
    fac = linear.Factorizer("cholmod")
    fac._mode = "supernodal"  # as on a large system: LL^T fails on the indefinite matrix
    x = fac(A)(b)
    assert fac.fallbacks == 1 and fac._ldl_symbolic is not None
    np.testing.assert_allclose(x, np.linalg.solve(A.toarray(), b), rtol=1e-12)
    B = sp.csr_matrix(np.array([[1e-20, 1.0], [1.0, 1.0]]))
    np.testing.assert_allclose(
        linear.Factorizer("cholmod")(B)(np.array([1.0, 2.0])), [1, 1], rtol=1e-10
    )


def _rotated(eigenvalues: list[float]) -> np.ndarray:
    """A dense symmetric matrix with the given eigenvalues (fixed random rotation)."""
    q, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((len(eigenvalues),) * 2))
    return q @ np.diag(eigenvalues) @ q.T


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse not installed")
def test_large_barely_indefinite_systems_use_shifted_minres(monkeypatch):
    """A large tangent with a tiny negative eigenvalue (as on the 300×300-cell sheet,
    docs/benchmarks.md) is solved by MINRES preconditioned with chol(A + βI); the first
    shift that works is remembered. Reference: numpy's dense solve of the same matrix."""
    import scipy.sparse as sp

    from bipanto.solver import linear

    monkeypatch.setattr(linear, "LARGE", 2)
    monkeypatch.setattr(linear, "SUPERNODAL", 2)
    A = sp.csr_matrix(_rotated([1.0, 2.0, 3.0, 5.0, -1e-7]))
    b = np.arange(1.0, 6.0)
    fac = linear.Factorizer("cholmod")
    solve = fac(A)
    x = solve(b)
    assert fac.fallbacks == 1 and fac.shifted == 1 and fac._ldl_symbolic is None
    assert fac._shift_exponent < -4  # a shift of the order of the negative eigenvalue
    np.testing.assert_allclose(x, np.linalg.solve(A.toarray(), b), rtol=1e-8)
    X = solve(np.column_stack([b, -2 * b]))  # several right-hand sides (sensitivities)
    np.testing.assert_allclose(X[:, 1], -2 * x, rtol=1e-8)
    # a clearly indefinite matrix: no shift up to 1e-6 of the diagonal makes it SPD,
    # so it goes to the checked LDL^T, and so does the next one of that pattern
    B = sp.csr_matrix(_rotated([1.0, 2.0, 3.0, 5.0, -1.0]))
    fac = linear.Factorizer("cholmod")
    y = fac(B)(b)
    assert fac.shifted == 0 and fac._shift_exponent is None and fac._ldl_symbolic is not None
    np.testing.assert_allclose(y, np.linalg.solve(B.toarray(), b), rtol=1e-10)
    np.testing.assert_allclose(fac(A)(b), x, rtol=1e-8)  # barely indefinite, via LDL^T now
    assert fac.shifted == 0 and fac.fallbacks == 2


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse not installed")
def test_inaccurate_minres_falls_back_to_ldlt(monkeypatch):
    """A MINRES result that fails the residual check is redone by LDL^T: never a wrong
    step. Reference: numpy's dense solve."""
    import scipy.sparse as sp

    from bipanto.solver import linear

    monkeypatch.setattr(linear, "LARGE", 2)
    monkeypatch.setattr(linear, "SUPERNODAL", 2)
    monkeypatch.setattr(linear, "_minres", lambda A, F: lambda b: 0.5 * F(b))
    A = sp.csr_matrix(_rotated([1.0, 2.0, 3.0, 5.0, -1e-7]))
    b = np.arange(1.0, 6.0)
    fac = linear.Factorizer("cholmod")
    x = fac(A)(b)
    assert fac.shifted == 1 and fac._ldl_symbolic is not None
    np.testing.assert_allclose(x, np.linalg.solve(A.toarray(), b), rtol=1e-8)
