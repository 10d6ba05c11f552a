"""Newton–Raphson path solver: convergence rate, failure handling, predictors, checks.

* Quadratic convergence: A1 extension solved to u = 25 mm in one step from the
  reference with ``predictor="none"`` and tolerances below the round-off floor of the
  residual (~1e-12 N: forces of ~10 N summed in double precision); the residual history
  must show ``r_{k+1} <= C r_k²`` with bounded C and an observed order ≈ 2.
* A Newton failure raises ConvergenceError carrying the partial result, or with
  ``on_failure="return"`` returns ``complete=False`` with a RuntimeWarning.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, ConvergenceError, NewtonOptions, SpringModel, simulate
from bipanto.experiments import build, preset
from bipanto.solver import PathSolver, check_path


@pytest.fixture(scope="module")
def a1():
    exp = preset("A1")
    return exp, SpringModel(exp.network, PAPER_PARAMS)


@pytest.mark.parametrize("u", [10.0, 25.0])
def test_quadratic_convergence(a1, u):
    exp, model = a1
    opts = NewtonOptions(rtol=1e-14, atol=1e-10, predictor="none")
    res = PathSolver(model, exp.reduction(), opts).solve_path([u])
    assert res.cuts[0] == 0, "the single step should not need cutting"
    r = np.asarray(res.residual_history[0])
    assert r[-1] <= 1e-10 and r[0] > 1.0
    # pairs (r_k, r_{k+1}) clear of the round-off floor (the final residual)
    floor = r[-1]
    k = np.flatnonzero(r[1:] > 100 * floor)
    assert k.size >= 3
    last = k[-3:]
    C = r[last + 1] / r[last] ** 2
    assert np.all(C < 1.0), f"r_k+1 / r_k² = {C}"  # bounded (observed 0.1..0.3 1/N)
    # observed order from the last three residuals above the floor
    k2 = k[-1]
    order = math.log(r[k2 + 1] / r[k2]) / math.log(r[k2] / r[k2 - 1])
    assert order > 1.8, f"observed order {order:.2f}"


@pytest.fixture(scope="module")
def failing():
    """A1 with at most 4 iterations and no step cuts: 0.5, 1 mm converge, 40 mm does not."""
    return NewtonOptions(max_iter=4, max_cuts=0), [0.5, 1.0, 40.0]


def test_failure_raises_with_partial_result(failing):
    opts, path = failing
    with pytest.raises(ConvergenceError, match="failed to converge beyond u = 1 mm") as ei:
        simulate("A1", PAPER_PARAMS, path, opts)
    err = ei.value
    assert err.displacement == pytest.approx(1.0)
    assert err.attempted == pytest.approx(40.0)
    assert np.isfinite(err.residual) and err.residual > 0
    res = err.result
    assert res is not None and not res.complete
    np.testing.assert_allclose(res.displacement, [0.5, 1.0])
    assert res.force.shape == (2,) and res.positions.shape[0] == 2
    np.testing.assert_allclose(res.requested, path)
    assert "INCOMPLETE" in res.report()


def test_failure_return_warns(failing):
    opts, path = failing
    opts = NewtonOptions(max_iter=opts.max_iter, max_cuts=0, on_failure="return")
    with pytest.warns(RuntimeWarning, match="failed to converge"):
        res = simulate("A1", PAPER_PARAMS, path, opts)
    assert res.complete is False
    assert res.n_steps == 2 and res.n_steps < len(res.requested)
    assert "attempted u = 40" in res.message
    assert res.summary()["complete"] is False


def test_single_iteration_fails_immediately():
    """max_iter = 1, max_cuts = 0: even the first step fails; the partial result is empty."""
    with pytest.raises(ConvergenceError) as ei:
        simulate("A1", PAPER_PARAMS, [5.0, 10.0], NewtonOptions(max_iter=1, max_cuts=0))
    assert ei.value.displacement == 0.0 and ei.value.attempted == pytest.approx(5.0)
    assert ei.value.result.n_steps == 0


def test_step_cutting_recovers():
    """Too few iterations for a big step, but step halving reaches it and records cuts."""
    res = simulate("A1", PAPER_PARAMS, [20.0], NewtonOptions(max_iter=6, predictor="none"))
    ref = simulate("A1", PAPER_PARAMS, [20.0])
    assert res.complete and res.cuts[0] > 0
    assert res.force[0] == pytest.approx(ref.force[0], rel=1e-7)


@pytest.mark.parametrize("predictor", ["tangent", "secant", "none"])
def test_predictors_reach_the_same_path(predictor):
    """Predictors only change the starting guess: every one gives the default's path."""
    exp = build("small", "extension", 3, 3)
    u = np.linspace(2.0, 20.0, 6)
    ref = simulate(exp, PAPER_PARAMS, u)
    res = simulate(exp, PAPER_PARAMS, u, NewtonOptions(predictor=predictor))
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-7)
    np.testing.assert_allclose(res.positions, ref.positions, atol=1e-6)


def test_converged_residuals_within_tolerance(a1):
    exp, model = a1
    opts = NewtonOptions(rtol=1e-9, atol=1e-9)
    res = PathSolver(model, exp.reduction(), opts).solve_path([5.0, 10.0])
    red = exp.reduction()
    for k in range(res.n_steps):
        q = res.positions[k].ravel()
        _, f, _ = model.evaluate(q, 1)
        z = np.r_[q[red.free]]
        r = red.J(z).T @ f
        level = np.abs(f[red.constrained]).max()
        assert np.abs(r).max() <= 1e-9 * level + 1e-9
        assert res.residual[k] == pytest.approx(np.abs(r).max(), rel=1e-6, abs=1e-12)


def test_stability_monitor_matches_dense_eigenvalues():
    """min_eigenvalue = smallest-|λ| eigenvalue of the reduced tangent Jᵀ K J (no rigid body)."""
    exp = build("small", "extension", 2, 2)
    model = SpringModel(exp.network, PAPER_PARAMS)
    red = exp.reduction()
    res = PathSolver(model, red, NewtonOptions(stability=True)).solve_path([2.0, 4.0])
    assert res.min_eigenvalue is not None and res.min_eigenvalue.shape == (2,)
    for k in range(2):
        K = model.evaluate(res.positions[k].ravel())[2].toarray()
        w = np.linalg.eigvalsh(K[np.ix_(red.free, red.free)])
        assert res.min_eigenvalue[k] == pytest.approx(w[np.argmin(np.abs(w))], rel=1e-6)
    assert np.all(res.min_eigenvalue > 0)  # stable: the clamps remove the mechanism


@pytest.mark.parametrize(
    "path, match",
    [
        ([1.0, float("nan")], r"displacements\[1\] is nan"),
        ([float("inf")], r"displacements\[0\] is inf"),
        ([1.0, 3.0, 2.0], r"strictly monotone.*displacements\[2\] = 2.0"),
        ([0.0, 1.0], "strictly monotone"),
        ([-1.0, 1.0], "strictly monotone"),
        ([], "non-empty"),
        ([[1.0, 2.0]], "1-D"),
        (["a"], "numbers"),
    ],
)
def test_check_path_rejects(path, match):
    with pytest.raises(ValueError, match=match):
        check_path(path)


def test_check_path_accepts():
    np.testing.assert_array_equal(check_path(2.5), [2.5])
    np.testing.assert_array_equal(check_path([-1.0, -2.0]), [-1.0, -2.0])


def test_compression_path():
    """Negative (monotone decreasing) paths work; the reported force then is negative."""
    exp = build("small", "extension", 2, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = simulate(exp, PAPER_PARAMS, [-0.5, -1.0])
    assert res.complete and np.all(res.force < 0)


def test_recorded_energy_is_the_models_energy():
    """Iterates sum their element energies only when read (most are never recorded); the
    recorded ``energy`` is the model's total energy at the recorded positions, exactly."""
    exp = preset("A1")
    solver = PathSolver(SpringModel(exp.network, PAPER_PARAMS), exp.reduction())
    s = solver._state(solver.red.z0(), np.zeros(0), 1.0, order=1)
    assert s.energy_ is None
    assert s.energy == solver.model.energy(s.q) and s.energy_ == s.energy
    res = solver.solve_path([5.0, 10.0])
    for E, x in zip(res.energy, res.positions):
        assert E == solver.model.energy(x.ravel())
