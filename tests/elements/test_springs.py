"""SpringTerm (kinematics × law): element energy, force and tangent.

For every element family (2-node truss, 3-node rotational) and law (Linear,
Polynomial, Exponential) on seeded random networks at moderately deformed states
(perturbation 0.15 mm on ~1 mm elements):

* element force vs central FD of the element energy (h = 1e-6, rtol 1e-6);
* element tangent vs central FD of the element force; tangent symmetry;
* energy invariant under rigid translation + rotation, forces rotate with the body;
* a rigidly moved reference state has zero energy and zero force.

Hand-computed single-element values check the formulas ``f = ψ_s s_q`` and
``K = ψ_ss s_q ⊗ s_q + ψ_s s_qq`` directly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.elements import (
    Exponential,
    Linear,
    Polynomial,
    SpringTerm,
    bar_length,
    element_dofs,
    turn_angle,
)
from tests._helpers import assert_close, perturbed, rotation

LAWS = {
    "linear": Linear(),
    "polynomial": Polynomial(c2=0.8, c3=3.0),
    "softening": Polynomial(c2=-0.5, c3=0.0),
    "exponential": Exponential(s_c=0.1),
}
N_NODES = 12


def random_term(kind: str, law, seed: int) -> tuple[SpringTerm, np.ndarray]:
    """A term with distinct-node elements on a jittered grid; rest values from the grid."""
    rng = np.random.default_rng(seed)
    X = np.stack(np.meshgrid(np.arange(4.0), np.arange(3.0)), -1).reshape(-1, 2)
    X += rng.uniform(-0.2, 0.2, X.shape)
    k = 2 if kind == "truss" else 3
    conn = np.array([rng.choice(N_NODES, size=k, replace=False) for _ in range(15)])
    x = X[conn]
    rest = bar_length(x) if kind == "truss" else turn_angle(x)
    stiff = rng.uniform(0.5, 3.0, size=len(conn))
    term = SpringTerm(kind, conn, rest, stiff, law=law, name=kind)
    return term, X.ravel()


def _fd_elementwise(fun, q: np.ndarray, dofs: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """``d fun_e / d q_{dofs[e, a]}`` for an elementwise ``fun(q) -> (m, ...)``."""
    cols = {}
    for i in np.unique(dofs):
        qp, qm = q.copy(), q.copy()
        qp[i] += h
        qm[i] -= h
        cols[int(i)] = (fun(qp) - fun(qm)) / (2 * h)
    m, nd = dofs.shape
    out = np.stack([np.stack([cols[int(dofs[e, a])][e] for a in range(nd)], -1) for e in range(m)])
    return out


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("kind", ["truss", "rotation"])
def test_force_and_tangent_vs_fd(kind, law):
    term, q0 = random_term(kind, LAWS[law], seed=11)
    q = perturbed(q0, 0.15, seed=12)
    v = term.evaluate(q)
    nd = 4 if kind == "truss" else 6
    assert v.force.shape == (15, nd) and v.tangent.shape == (15, nd, nd)
    np.testing.assert_array_equal(v.dofs, element_dofs(term.conn))
    fd_f = _fd_elementwise(lambda y: term.evaluate(y, 0).energy, q, v.dofs)
    assert_close(v.force, fd_f, what=f"{kind}/{law} force")
    fd_K = _fd_elementwise(lambda y: term.evaluate(y, 1).force, q, v.dofs)
    assert_close(v.tangent, fd_K, what=f"{kind}/{law} tangent")
    np.testing.assert_allclose(
        v.tangent, np.swapaxes(v.tangent, 1, 2), rtol=0, atol=1e-12 * np.abs(v.tangent).max()
    )
    # order 0 / 1 give the same energy and force, no tangent
    v1 = term.evaluate(q, order=1)
    assert v1.tangent is None
    np.testing.assert_array_equal(v1.energy, v.energy)
    np.testing.assert_array_equal(v1.force, v.force)


def test_element_dofs_layout():
    """Dof of node a, component c is 2a + c; elements row-major (x then y per node)."""
    np.testing.assert_array_equal(element_dofs(np.array([[3, 0, 5]])), [[6, 7, 0, 1, 10, 11]])


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("kind", ["truss", "rotation"])
def test_rigid_motion_invariance(kind, law):
    """E(R q + t) = E(q), f(R q + t) = R f(q), K(R q + t) = R K Rᵀ (blockwise)."""
    term, q0 = random_term(kind, LAWS[law], seed=21)
    q = perturbed(q0, 0.15, seed=22)
    v = term.evaluate(q)
    nd = v.force.shape[1]
    for theta, t in [(0.4, (3.0, -1.0)), (-2.9, (0.0, 10.0)), (math.pi, (-4.0, 2.0))]:
        R = rotation(theta)
        y = (q.reshape(-1, 2) @ R.T + t).ravel()
        w = term.evaluate(y)
        np.testing.assert_allclose(w.energy, v.energy, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(
            w.force.reshape(-1, 2), v.force.reshape(-1, 2) @ R.T, rtol=1e-9, atol=1e-11
        )
        Rb = np.kron(np.eye(nd // 2), R)
        np.testing.assert_allclose(w.tangent, Rb @ v.tangent @ Rb.T, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("kind", ["truss", "rotation"])
def test_rigid_motion_of_reference_is_free(kind, law):
    """A rigidly moved stress-free reference has zero energy and zero force."""
    term, q0 = random_term(kind, LAWS[law], seed=31)
    for theta in (0.0, 1.0, -2.5, 3.1):
        y = (q0.reshape(-1, 2) @ rotation(theta).T + [7.0, -3.0]).ravel()
        v = term.evaluate(y, order=1)
        assert np.abs(v.energy).max() < 1e-24
        assert np.abs(v.force).max() < 1e-10
        np.testing.assert_allclose(term.strain(y), 0.0, atol=1e-12)


def test_truss_hand_values():
    """Bar (0,0)–(2,0), rest 1.5, k = 3: s = 0.5, ψ = ½·3·0.25, f = 3·0.5·[-1,0,1,0].

    Tangent: axial k = 3 on xx blocks, transverse ψ_s / l = 1.5 / 2 = 0.75 on yy blocks.
    """
    term = SpringTerm("truss", [[0, 1]], [1.5], [3.0])
    v = term.evaluate(np.array([0.0, 0.0, 2.0, 0.0]))
    assert v.energy[0] == pytest.approx(0.375)
    np.testing.assert_allclose(v.force[0], [-1.5, 0, 1.5, 0])
    B = np.diag([3.0, 0.75])
    np.testing.assert_allclose(v.tangent[0], np.block([[B, -B], [-B, B]]), atol=1e-15)


def test_rotation_hand_values():
    """Hinge p=(-1,0), s=(0,0), q=(0,1) with rest 0, k = 2: Δφ = π/2.

    ψ = ½·2·(π/2)², f = k Δφ φ_q with φ_q = [0,1, 1,-1, -1,0] (see test_kinematics).
    """
    term = SpringTerm("rotation", [[0, 1, 2]], [0.0], [2.0])
    v = term.evaluate(np.array([-1.0, 0.0, 0.0, 0.0, 0.0, 1.0]))
    assert v.energy[0] == pytest.approx((math.pi / 2) ** 2)
    np.testing.assert_allclose(v.force[0], math.pi * np.array([0, 1, 1, -1, -1, 0]), atol=1e-14)


def test_rotation_spring_near_pi():
    """A hinge bent to Δφ = π - 1e-3 (rest π - 0.2) still has FD-consistent force."""
    d = 1e-3
    x = np.array([-1.0, 0.0, 0.0, 0.0, math.cos(math.pi - d), math.sin(math.pi - d)])
    term = SpringTerm("rotation", [[0, 1, 2]], [math.pi - 0.2], [1.0])
    v = term.evaluate(x)
    assert term.strain(x)[0] == pytest.approx(0.2 - d, abs=1e-12)
    fd = _fd_elementwise(lambda y: term.evaluate(y, 0).energy, x, v.dofs, h=1e-7)
    assert_close(v.force, fd, rtol=1e-5, what="force near π")


def test_with_stiffness_and_law():
    term = SpringTerm("truss", [[0, 1]], [1.0], [2.0], parameter="k_e", name="bar")
    q = np.array([0.0, 0.0, 1.3, 0.0])
    t2 = term.with_stiffness(6.0)
    assert t2.evaluate(q).energy[0] == pytest.approx(3 * term.evaluate(q).energy[0])
    assert t2.parameter == "k_e" and t2.name == "bar"
    t3 = term.with_law(Polynomial(c2=1.0))
    s = 0.3
    assert t3.evaluate(q).energy[0] == pytest.approx(2.0 * (s**2 / 2 + s**3 / 3))


def test_bad_kind():
    with pytest.raises(ValueError, match="kind must be 'truss' or 'rotation'"):
        SpringTerm("beam", [[0, 1]], [1.0], [1.0])
