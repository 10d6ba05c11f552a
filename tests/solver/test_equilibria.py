"""Equilibrium paths of the paper's load cases: physics the solution must satisfy.

* mirror symmetry of the A1 extension (spec: sheet and clamps symmetric);
* reported force = d(equilibrium energy)/du (spec "Reported force"), for A1, shear A2
  and point force A3, by a 4th-order central difference of PathResult.energy on a dense
  uniform path (truncation O(h⁴), h = 0.5 mm);
* A3: a non-zero counter-clockwise rigid-body rotation and a vanishing moment about the
  pivot of the internal forces on the rigid body;
* A1 forces at the paper parameters against the independent reference model quoted in
  the spec (≈15.3 N at 25 mm, ≈58.6 N at 50 mm);
* Lagrange-multiplier (Bilateral) clamps reproduce the eliminated ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

from bipanto import PAPER_PARAMS, NewtonOptions, SpringModel, simulate
from bipanto.constraints import Bilateral, Fixed, Prescribed, Reduction
from bipanto.experiments import PAPER_PIVOT, preset
from bipanto.solver import PathSolver

A = 17.0  # mm, cell side (spec: a = √2 ε, ε = 17/√2)
TIGHT = NewtonOptions(rtol=1e-10, atol=1e-10)


def mirror_map(X: np.ndarray, S: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Index of the node at the mirror image ``S X + c`` of every reference node."""
    Y = X @ S.T + c
    d = np.linalg.norm(Y[:, None, :] - X[None, :, :], axis=2)
    perm = d.argmin(axis=1)
    assert d[np.arange(len(X)), perm].max() < 1e-9, "the sheet is not mirror symmetric"
    assert np.unique(perm).size == len(X)
    return perm


@pytest.fixture(scope="module")
def a1_path():
    return simulate("A1", PAPER_PARAMS, [5.0, 15.0, 25.0, 40.0], TIGHT)


def test_a1_symmetric_about_mid_height(a1_path):
    """Mirror y → N a - y maps the A1 sheet, its clamps and the load (u, 0) onto themselves,
    so the (unique, continued) solution is mirror symmetric: x(S X) = S x(X)."""
    exp = preset("A1")
    X = exp.network.X
    N = 9
    S = np.diag([1.0, -1.0])
    c = np.array([0.0, N * A])
    perm = mirror_map(X, S, c)
    for x in a1_path.positions:
        np.testing.assert_allclose(x[perm], x @ S.T + c, atol=1e-7)
        assert np.abs(x[:, 1] - X[:, 1]).max() > 1.0  # the check is not vacuous


def test_a1_symmetric_left_right(a1_path):
    """Mirror x → M a - x swaps the clamps; the mirrored solution has the right clamp at
    rest and the left one moved by -u, i.e. it equals the original after a rigid
    translation by (u, 0). Energy is invariant under both (rest values are reference
    values), so x(S X) = S x(X) + (M a + u, 0)."""
    exp = preset("A1")
    X = exp.network.X
    M = 9
    S = np.diag([-1.0, 1.0])
    perm = mirror_map(X, S, np.array([M * A, 0.0]))
    for u, x in zip(a1_path.displacement, a1_path.positions):
        np.testing.assert_allclose(x[perm], x @ S.T + [M * A + u, 0.0], atol=1e-7)


def test_b1_symmetric_about_mid_height():
    """B1 (7×11, reinforced clamps incl. the centre nodes of the boundary columns) is
    mirror symmetric about y = N a / 2 as well; moderate u, before any self-contact."""
    exp = preset("B1")
    res = simulate(exp, PAPER_PARAMS, [5.0, 15.0], TIGHT)
    X = exp.network.X
    S = np.diag([1.0, -1.0])
    c = np.array([0.0, 7 * A])
    perm = mirror_map(X, S, c)
    for x in res.positions:
        np.testing.assert_allclose(x[perm], x @ S.T + c, atol=1e-7)


def test_a2_shear_point_symmetric():
    """Shear A2: the half-turn about the sheet centre c swaps the clamps; the turned
    solution has the right clamp at rest and the left one moved by (0, -u), i.e. it is
    the original translated by (0, -u). So x(2c - X) = 2c - x(X) + (0, u).
    (No mirror symmetry: shear is not invariant under a reflection.)"""
    exp = preset("A2")
    res = simulate(exp, PAPER_PARAMS, [3.0, 8.0], TIGHT)
    X = exp.network.X
    c = np.array([9 * A / 2, 9 * A / 2])
    perm = mirror_map(X, -np.eye(2), 2 * c)
    for u, x in zip(res.displacement, res.positions):
        np.testing.assert_allclose(x[perm], 2 * c - x + [0.0, u], atol=1e-7)
    # a reflection about the mid-height is *not* a symmetry of the shear solution
    permh = mirror_map(X, np.diag([1.0, -1.0]), np.array([0.0, 9 * A]))
    x = res.positions[-1]
    assert np.abs(x[permh] - (x * [1, -1] + [0, 9 * A])).max() > 1.0


def _fd4(E: np.ndarray, h: float) -> np.ndarray:
    """4th-order central difference at interior points 2..n-3 of a uniform sample."""
    return (-E[4:] + 8 * E[3:-1] - 8 * E[1:-3] + E[:-4]) / (12 * h)


@pytest.mark.parametrize("name, umax", [("A1", 30.0), ("A2", 15.0), ("A3", 30.0)])
def test_force_is_energy_derivative(name, umax):
    """PathResult.force = dE*/du: f·q_u equals the derivative of the stored energy
    along the equilibrium path (E* stationary in z, so dE*/du = ∂E/∂q · ∂q/∂u)."""
    h = 0.5
    u = np.arange(1, int(umax / h) + 1) * h
    res = simulate(name, PAPER_PARAMS, u, TIGHT)
    assert res.complete
    E = np.r_[0.0, res.energy]  # E*(0) = 0: stress-free reference
    F = np.r_[0.0, res.force]
    fd = _fd4(E, h)
    scale = np.abs(F).max()
    np.testing.assert_allclose(F[2:-2], fd, rtol=1e-6, atol=1e-6 * scale)  # seen: ~1e-8
    assert scale > 1.0


@pytest.fixture(scope="module")
def a3():
    exp = preset("A3")
    res = simulate(exp, PAPER_PARAMS, [5.0, 15.0, 30.0], TIGHT)
    return exp, res


def test_a3_rotation_sign(a3):
    """Pushing the top-right vertex up turns the left rigid body counter-clockwise.

    The sheet acts like a cantilever with an upward tip load: the clamp must resist a
    counter-clockwise moment, so a clamp free to rotate turns counter-clockwise (θ > 0),
    increasingly with u, but less than a rigid rotation of the whole sheet about the
    pivot would need to lift the loaded vertex by u (θ < u / lever arm).
    """
    exp, res = a3
    th = res.rotations[:, 0]
    assert res.rotations.shape == (3, 1)
    assert np.all(th > 1e-3) and np.all(np.diff(th) > 0)
    net = exp.network
    pivot = net.X[net.vertex(0, 0)] + np.asarray(PAPER_PIVOT)
    lever = net.X[net.vertex(9, 9), 0] - pivot[0]
    assert np.all(th < res.displacement / lever)
    assert np.all(res.force > 0)  # the vertex has to be pushed up


def test_a3_moment_about_pivot_vanishes(a3):
    """At equilibrium the internal forces on the rigid body have no moment about the pivot:
    Σ_body (x_a - p) × f_a = 0, with f = ∂E/∂q recomputed from the positions."""
    exp, res = a3
    net = exp.network
    model = SpringModel(net, PAPER_PARAMS)
    body = net.nodes("left")
    p = net.X[net.vertex(0, 0)] + np.asarray(PAPER_PIVOT)
    for x in res.positions:
        f = model.evaluate(x.ravel(), 1)[1].reshape(-1, 2)
        r = x[body] - p
        m = r[:, 0] * f[body, 1] - r[:, 1] * f[body, 0]
        scale = np.abs(m).sum()
        assert scale > 1.0  # individual moments are large ...
        assert abs(m.sum()) < 1e-8 * scale  # ... but balance
        # the rigid body keeps its shape and its distances to the pivot
        np.testing.assert_allclose(
            np.linalg.norm(r, axis=1), np.linalg.norm(net.X[body] - p, axis=1), rtol=1e-12
        )


def test_a1_paper_magnitudes():
    """Spec (model.md, "Conventions"): the paper's k_e = 15.03, k_r1 = 14.53, k_r2 = 22.10
    give about 15.3 N at 25 mm and 58.6 N at 50 mm in an independent reference model."""
    res = simulate("A1", {"k_e": 15.03, "k_r1": 14.53, "k_r2": 22.10}, np.linspace(2.5, 50.0, 20))
    f = dict(zip(np.round(res.displacement, 6), res.force))
    assert f[25.0] == pytest.approx(15.3, rel=0.01)
    assert f[50.0] == pytest.approx(58.6, rel=0.01)
    assert np.all(np.diff(res.force) > 0)  # monotone stiffening curve


def _selector(dofs: np.ndarray, n: int) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(dofs.size), (np.arange(dofs.size), dofs)), shape=(dofs.size, n))


@pytest.fixture(scope="module")
def a1_model():
    exp = preset("A1")  # 9×9 sheet
    return exp.network, SpringModel(exp.network, PAPER_PARAMS)


def test_bilateral_fixed_clamp_equals_eliminated(a1_model):
    """Left clamp as g(q) = q_left - X_left = 0 (multipliers) vs eliminated Fixed('left')."""
    net, model = a1_model
    left = net.nodes("left")
    dofs = np.r_[2 * left, 2 * left + 1]
    G = _selector(dofs, net.n_dof)
    clamp = Bilateral(lambda q: q[dofs] - net.q0[dofs], lambda q: G, name="left clamp")
    u = [10.0, 25.0]
    ref = PathSolver(model, Reduction(net, [Fixed("left"), Prescribed("right")]), TIGHT).solve_path(
        u
    )
    res = PathSolver(model, Reduction(net, [clamp, Prescribed("right")]), TIGHT).solve_path(u)
    np.testing.assert_allclose(res.positions, ref.positions, atol=1e-8)
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-9)
    # the left reactions (= -λ) balance the driven clamp: Σ_left f_x = -F
    for x, F in zip(res.positions, res.force):
        f = model.evaluate(x.ravel(), 1)[1]
        assert f[2 * left].sum() == pytest.approx(-F, rel=1e-8)


def _tied_right_clamp(net):
    """Right clamp: one node driven by (u, 0), the others tied to it by linear g(q) = 0."""
    right = net.nodes("right")
    ref, others = int(right[0]), right[1:]
    rows = []
    for c in (0, 1):
        for o in others:
            rows.append((2 * o + c, 2 * ref + c))
    n = net.n_dof
    G = sp.csr_matrix(
        (np.tile([1.0, -1.0], len(rows)), (np.repeat(np.arange(len(rows)), 2), np.ravel(rows))),
        shape=(len(rows), n),
    )
    g0 = G @ net.q0
    tie = Bilateral(lambda q: G @ q - g0, lambda q: G, name="right clamp ties")
    return [Fixed("left"), Prescribed([ref]), tie]


def test_bilateral_tied_clamp_same_solution(a1_model):
    """Driving one clamp node and tying the rest to it gives the same equilibria."""
    net, model = a1_model
    u = [10.0, 25.0]
    ref = PathSolver(model, Reduction(net, [Fixed("left"), Prescribed("right")]), TIGHT).solve_path(
        u
    )
    res = PathSolver(model, Reduction(net, _tied_right_clamp(net)), TIGHT).solve_path(u)
    np.testing.assert_allclose(res.positions, ref.positions, atol=1e-7)
    np.testing.assert_allclose(res.energy, ref.energy, rtol=1e-9)


def test_bilateral_tied_clamp_reports_clamp_force(a1_model):
    """The reported force is the whole clamp reaction = dE*/du, however the clamp is posed."""
    net, model = a1_model
    u = [10.0, 25.0]
    ref = PathSolver(model, Reduction(net, [Fixed("left"), Prescribed("right")]), TIGHT).solve_path(
        u
    )
    res = PathSolver(model, Reduction(net, _tied_right_clamp(net)), TIGHT).solve_path(u)
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-7)


def test_shear_direction_and_mechanism():
    """A2 shear: right clamp moves by (0, u) with x held, the reported force is vertical
    and positive, and the clamp nodes (incl. the reinforcing centres) move rigidly."""
    exp = preset("A2")
    res = simulate(exp, PAPER_PARAMS, [2.0, 6.0], TIGHT)
    net = exp.network
    for u, x in zip(res.displacement, res.positions):
        for s in ("right", "centre_right"):
            ids = net.nodes(s)
            np.testing.assert_allclose(x[ids], net.X[ids] + [0.0, u], atol=1e-12)
        for s in ("left", "centre_left"):
            ids = net.nodes(s)
            np.testing.assert_allclose(x[ids], net.X[ids], atol=1e-12)
    assert np.all(res.force > 0)
    assert math.isfinite(res.force[-1])


def test_bilateral_tied_clamp_sensitivities_match_eliminated(a1_model):
    """Implicit-differentiation dF/dp through the multiplier system equals the eliminated
    model's (itself FD-checked in test_simulate.py): same physics, different algebra."""
    net, model = a1_model
    u = [10.0, 25.0]
    ref = PathSolver(model, Reduction(net, [Fixed("left"), Prescribed("right")]), TIGHT).solve_path(
        u, sensitivities=True
    )
    res = PathSolver(model, Reduction(net, _tied_right_clamp(net)), TIGHT).solve_path(
        u, sensitivities=True
    )
    for p in ("k_e", "k_r1", "k_r2"):
        np.testing.assert_allclose(res.force_sensitivity[p], ref.force_sensitivity[p], rtol=1e-6)
    # the adjoint through the multiplier system (test_adjoint.py) gives the same
    adj = PathSolver(model, Reduction(net, _tied_right_clamp(net)), TIGHT).solve_path(
        u, sensitivities="force"
    )
    assert adj.position_sensitivity is None
    for p in ("k_e", "k_r1", "k_r2"):
        np.testing.assert_allclose(adj.force_sensitivity[p], res.force_sensitivity[p], rtol=1e-9)
