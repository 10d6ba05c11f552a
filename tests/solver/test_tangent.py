"""The reduced (and multiplier-augmented) tangent of PathSolver is the exact Jacobian.

Newton converges quadratically only if ``PathSolver.reduced_tangent`` is the derivative
of the reduced residual. Here both are evaluated at seeded, non-equilibrium states via
``PathSolver._state`` (the state object ``reduced_tangent`` takes) and compared with a
central FD (h = 1e-6) of the residual ``[Jᵀ f + Gᵀ λ ; g]`` in ``(z, λ)``:

* eliminated clamps only (the refilled reduced pattern Jᵀ K J);
* a pivoted rigid body (weights ∂q/∂θ and the curvature term);
* an extra energy term (skfem COOData path);
* nonlinear Bilateral constraints with their g_qq terms.

Also: a nonlinear Bilateral constraint (node on a circle) reproduces PivotedRigidBody.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from bipanto import PAPER_PARAMS, SpringModel, bipantographic
from bipanto.constraints import Bilateral, Fixed, PivotedRigidBody, Prescribed, Reduction
from bipanto.elements import ElementValues
from bipanto.lattice import chain
from bipanto.solver import NewtonOptions, PathSolver
from tests._helpers import assert_close, fd_jacobian


def _residual(solver, nz):
    def fun(y):
        s = solver._state(y[:nz], y[nz:], U, order=1)
        return np.concatenate([s.r, s.c])

    return fun


U = 3.0  # mm, load parameter of the checked states


def check_tangent(model, red, seed, lam_scale=1.0):
    solver = PathSolver(model, red)
    rng = np.random.default_rng(seed)
    z = red.z0()
    z[: red.nf] += rng.uniform(-0.3, 0.3, red.nf)
    z[red.nf :] += rng.uniform(-0.05, 0.05, red.nz - red.nf)
    lam = lam_scale * rng.uniform(-1.0, 1.0, red.n_multipliers)
    s = solver._state(z, lam, U)
    A = solver.reduced_tangent(s).toarray()
    y = np.concatenate([z, lam])
    fd = fd_jacobian(_residual(solver, red.nz), y)
    n = red.nz + red.n_multipliers
    assert A.shape == (n, n)
    assert_close(A, fd, rtol=1e-6, atol_frac=1e-7, what="reduced tangent")
    np.testing.assert_allclose(A, A.T, atol=1e-9 * np.abs(A).max())


@pytest.fixture(scope="module")
def net():
    return bipantographic(2, 2)


def test_clamped(net):
    red = Reduction(net, [Fixed("left"), Prescribed("right", (1.0, 0.0))])
    check_tangent(SpringModel(net, PAPER_PARAMS), red, seed=1)


def test_rigid_body(net):
    p = net.X[net.vertex(0, 0)] + [-5.1, -4.35]
    red = Reduction(
        net, [PivotedRigidBody("left", tuple(p)), Prescribed([net.vertex(2, 2)], (0.0, 1.0))]
    )
    check_tangent(SpringModel(net, PAPER_PARAMS), red, seed=2)


class _Anchor:
    """Extra energy term: ½ c |x_a - x_a(ref)|² on one node (a soft support)."""

    def __init__(self, node, X, c):
        self.dofs = np.array([[2 * node, 2 * node + 1]])
        self.X, self.c = np.asarray(X, float), c

    def evaluate(self, q, order=2):
        d = q[self.dofs[0]] - self.X
        K = self.c * np.eye(2)[None] if order >= 2 else None
        return ElementValues(np.array([0.5 * self.c * d @ d]), (self.c * d)[None], K, self.dofs)


def test_extra_term_and_rigid_body(net):
    node = int(net.nodes("centres")[3])
    model = SpringModel(net, PAPER_PARAMS, extra_terms=[_Anchor(node, net.X[node], 7.0)])
    p = net.X[net.vertex(0, 0)] + [-5.1, -4.35]
    red = Reduction(net, [PivotedRigidBody("left", tuple(p)), Prescribed("right")])
    check_tangent(model, red, seed=3)


class _Link:
    """Extra energy term: ½ c |(x_a - x_b) - (X_a - X_b)|² between two nodes no spring joins.

    Its block adds entries outside the springs' pattern (as contact pairs do), so the
    reduced tangent's sparsity changes — the rigid body's curvature must still land on
    the rotation angle's diagonal.
    """

    def __init__(self, a, b, X, c):
        self.dofs = np.array([[2 * a, 2 * a + 1, 2 * b, 2 * b + 1]])
        self.D, self.c = np.asarray(X[a] - X[b], float), c
        B = np.hstack([np.eye(2), -np.eye(2)])
        self.K = c * (B.T @ B)[None]

    def evaluate(self, q, order=2):
        x = q[self.dofs[0]]
        d = x[:2] - x[2:] - self.D
        f = self.c * np.concatenate([d, -d])[None]
        return ElementValues(
            np.array([0.5 * self.c * d @ d]), f, self.K if order >= 2 else None, self.dofs
        )


def test_extra_term_outside_the_pattern_and_rigid_body(net):
    a, b = (int(i) for i in net.nodes("centres")[[0, 3]])
    model = SpringModel(net, PAPER_PARAMS, extra_terms=[_Link(a, b, net.X, 7.0)])
    p = net.X[net.vertex(0, 0)] + [-5.1, -4.35]
    red = Reduction(net, [PivotedRigidBody("left", tuple(p)), Prescribed("right")])
    solver = PathSolver(model, red)
    s = solver._state(red.z0(), np.zeros(0), U)
    assert solver.reduced_tangent(s).nnz > solver._rpattern.nnz  # the link is new structure
    check_tangent(model, red, seed=5)


def circle(node: int, centre, radius: float, n_dof: int, name: str) -> Bilateral:
    """g(q) = |x_node - c|² - R² (one row), g_q = 2 (x - c)ᵀ, Σλ g_qq = 2 λ₀ I on the node.

    ``lam`` is this condition's own multiplier vector (length 1), per the Bilateral
    docstring: ``g_qq(q, lam (k,))`` with ``k`` the rows of ``g``.
    """
    c = np.asarray(centre, float)
    d = np.array([2 * node, 2 * node + 1])

    def g(q):
        x = q[d] - c
        return np.array([x @ x - radius**2])

    def g_q(q):
        return sp.csr_matrix((2 * (q[d] - c), (np.zeros(2, int), d)), shape=(1, n_dof))

    def g_qq(q, lam):
        assert len(lam) == 1, f"{name}: got {len(lam)} multipliers for a 1-row constraint"
        return sp.csr_matrix((2 * lam[0] * np.ones(2), (d, d)), shape=(n_dof, n_dof))

    return Bilateral(g, g_q, g_qq, name)


def test_one_nonlinear_bilateral(net):
    model = SpringModel(net, PAPER_PARAMS)
    a = int(net.nodes("centres")[0])
    cond = circle(a, net.X[a] + [3.0, 4.0], 5.0, net.n_dof, "circle a")
    red = Reduction(net, [Fixed("left"), Prescribed("right"), cond])
    check_tangent(model, red, seed=4, lam_scale=5.0)


def test_two_nonlinear_bilaterals(net):
    model = SpringModel(net, PAPER_PARAMS)
    a, b = (int(i) for i in net.nodes("centres")[[0, 3]])
    conds = [
        circle(a, net.X[a] + [3.0, 4.0], 5.0, net.n_dof, "circle a"),
        circle(b, net.X[b] + [-6.0, 8.0], 10.0, net.n_dof, "circle b"),
    ]
    red = Reduction(net, [Fixed("left"), Prescribed("right"), *conds])
    check_tangent(model, red, seed=5, lam_scale=5.0)


def test_bilateral_circle_equals_pivoted_rigid_body():
    """Chain 0–1–2: bar 0–1 as a PivotedRigidBody about node 0, or node 0 fixed and node 1
    kept on the circle |x₁ - x₀| = L by a nonlinear Bilateral: same equilibria (the bar
    0–1 is then unstrained in both), and the multiplier path converges quadratically."""
    L = 2.0
    net = chain(2, length=L)
    fam = {"bar": "k_e", "bend": "k_r"}
    model = SpringModel(net, {"k_e": 4.0, "k_r": 3.0}, family_parameters=fam)
    opts = NewtonOptions(rtol=1e-12, atol=1e-12)
    u = [0.2, 0.8, 1.5]
    rigid = PathSolver(
        model,
        Reduction(net, [PivotedRigidBody([0, 1], (0.0, 0.0)), Prescribed([2], (0.0, 1.0))]),
        opts,
    ).solve_path(u)
    cond = circle(1, (0.0, 0.0), L, net.n_dof, "hinge circle")
    red = Reduction(net, [Fixed([0]), Prescribed([2], (0.0, 1.0)), cond])
    bil = PathSolver(model, red, opts).solve_path(u)
    np.testing.assert_allclose(bil.positions, rigid.positions, atol=1e-9)
    np.testing.assert_allclose(bil.force, rigid.force, rtol=1e-9)
    th = np.arctan2(bil.positions[:, 1, 1], bil.positions[:, 1, 0])
    np.testing.assert_allclose(th, rigid.rotations[:, 0], atol=1e-10)
