"""Eliminated constraints (Reduction): the map q(z, u), its Jacobian and curvature.

Checked on a 2×2 sheet: fixed dofs stay at X, prescribed dofs follow X + u·d, rigid-body
nodes follow p + R(θ)(X - p), free dofs equal z; J = ∂q/∂z against central FD of q;
the curvature term Σ_i f_i ∂²q_i/∂z² against FD of Jᵀ f at fixed f; conflicting
conditions raise ConstraintError naming the node.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import bipantographic
from bipanto.constraints import (
    Bilateral,
    ConstraintError,
    Fixed,
    PivotedRigidBody,
    Prescribed,
    Reduction,
)
from tests._helpers import assert_close, fd_jacobian, rotation

PIVOT = (-5.1, -4.35)


@pytest.fixture(scope="module")
def net():
    return bipantographic(2, 2)


@pytest.fixture(scope="module")
def red(net):
    conds = [
        PivotedRigidBody("left", PIVOT),
        Fixed("centre_left", components=(1,)),
        Prescribed("right", direction=(0.3, -0.7)),
        Prescribed([net.vertex(2, 1)], direction=(0.0, 1.0), components=(1,)),
    ]
    return Reduction(net, conds)


def random_z(red, seed):
    rng = np.random.default_rng(seed)
    z = red.z0()
    z[: red.nf] += rng.uniform(-0.5, 0.5, red.nf)
    z[red.nf :] = rng.uniform(-0.3, 0.3, len(red.rigid))
    return z


def test_sizes(net, red):
    """3 left vertices on the body, y of 2 centres fixed, 3·2 + 1 prescribed dofs, 1 angle."""
    n_claimed = 2 * 3 + 2 + 6 + 1
    assert red.nf == net.n_dof - n_claimed
    assert red.nz == red.nf + 1
    assert red.z0().shape == (red.nz,)
    np.testing.assert_array_equal(red.q(red.z0(), 0.0), net.q0)


def test_q_reproduces_conditions(net, red):
    z = random_z(red, 1)
    u = 2.7
    q = red.q(z, u)
    X = net.X
    x = q.reshape(-1, 2)
    cl = net.nodes("centre_left")
    np.testing.assert_array_equal(x[cl, 1], X[cl, 1])  # Fixed y only
    right = net.nodes("right")
    np.testing.assert_allclose(x[right], X[right] + u * np.array([0.3, -0.7]), rtol=1e-15)
    v = net.vertex(2, 1)
    assert x[v, 1] == pytest.approx(X[v, 1] + u)
    theta = z[-1]
    left = net.nodes("left")
    p = np.array(PIVOT)
    np.testing.assert_allclose(x[left], p + (X[left] - p) @ rotation(theta).T, rtol=1e-14)
    assert red.rotations(z) == pytest.approx([theta])
    # free dofs are z, in order; the x of vertex (2,1) and x of centre_left are free
    np.testing.assert_array_equal(q[red.free], z[: red.nf])
    assert 2 * v in red.free and 2 * cl[0] in red.free
    # the load direction q_u = ∂q/∂u
    np.testing.assert_allclose((red.q(z, u + 1e-3) - red.q(z, u - 1e-3)) / 2e-3, red.q_u, atol=1e-9)


def test_jacobian_vs_fd(red):
    z = random_z(red, 2)
    J = red.J(z).toarray()
    assert J.shape == (red.n_dof, red.nz)
    assert_close(J, fd_jacobian(lambda y: red.q(y, 1.3), z), what="J")


def test_jacobian_without_rigid_body(net):
    red = Reduction(net, [Fixed("left"), Prescribed("right")])
    z = red.z0() + 0.1
    assert_close(red.J(z).toarray(), fd_jacobian(lambda y: red.q(y, 0.5), z), what="J")
    assert red.curvature(z, np.ones(net.n_dof)) is None


def test_curvature_vs_fd(red):
    """d(J(z)ᵀ f)/dz at fixed f equals the curvature term Σ f_i ∂²q_i/∂z²."""
    z = random_z(red, 3)
    f = np.random.default_rng(4).standard_normal(red.n_dof)
    C = red.curvature(z, f).toarray()
    fd = fd_jacobian(lambda y: red.J(y).T @ f, z)
    assert_close(C, fd, what="curvature")
    # only the rotation angle has curvature
    C[-1, -1] = 0.0
    np.testing.assert_array_equal(C, 0.0)


def test_rigid_body_preserves_distances(net, red):
    z = random_z(red, 5)
    x = red.q(z, 0.0).reshape(-1, 2)[net.nodes("left")]
    X = net.X[net.nodes("left")]
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    D = np.linalg.norm(X[:, None] - X[None], axis=2)
    np.testing.assert_allclose(d, D, atol=1e-12)
    p = np.array(PIVOT)
    np.testing.assert_allclose(np.linalg.norm(x - p, axis=1), np.linalg.norm(X - p, axis=1))


def test_conflicting_conditions_name_the_node(net):
    v = int(net.nodes("left")[0])
    with pytest.raises(ConstraintError, match=rf"node {v} component 0 is already constrained"):
        Reduction(net, [Fixed("left"), Prescribed("left")])
    with pytest.raises(ConstraintError, match=rf"PivotedRigidBody: node {v} "):
        Reduction(net, [Fixed([v], components=(0,)), PivotedRigidBody("left", PIVOT)])
    # disjoint components of the same nodes do not conflict
    red = Reduction(
        net, [Fixed("left", components=(0,)), Prescribed("left", direction=(0, 1), components=(1,))]
    )
    assert red.nf == net.n_dof - 2 * 3


@pytest.mark.parametrize(
    "cond, match",
    [
        (Fixed([], components=(0, 1)), "has no nodes"),
        (Fixed("left", components=(2,)), "components must be 0 and/or 1"),
        (Fixed("left", components=()), "components must be 0 and/or 1"),
        (Prescribed("right", direction=(1.0, float("nan"))), "direction must be 2 numbers"),
        (Prescribed("right", direction=(1.0, 0.0, 0.0)), "direction must be 2 numbers"),
    ],
)
def test_bad_conditions(net, cond, match):
    with pytest.raises(ConstraintError, match=match):
        Reduction(net, [cond])
    assert issubclass(ConstraintError, ValueError)


class _Roller:
    """Not a condition type, though it has ``nodes``."""

    nodes = "left"


def test_unknown_condition_type(net):
    with pytest.raises(ConstraintError, match="unknown condition type"):
        Reduction(net, [_Roller()])


def test_non_condition_object_gives_constraint_error(net):
    with pytest.raises(ConstraintError, match="unknown condition type"):
        Reduction(net, ["left"])


def test_unknown_node_set(net):
    with pytest.raises(KeyError, match="'nowhere'"):
        Reduction(net, [Fixed("nowhere")])


def test_bilateral_multiplier_count(net):
    """Bilateral conditions are kept (not eliminated): their rows are the multipliers."""
    left = net.nodes("left")
    dofs = np.r_[2 * left, 2 * left + 1]

    cond = Bilateral(
        lambda q: q[dofs] - net.q0[dofs], lambda q: np.eye(net.n_dof)[dofs], name="clamp"
    )
    red = Reduction(net, [cond, Prescribed("right")])
    assert red.n_multipliers == dofs.size
    assert red.nf == net.n_dof - 2 * 3  # the bilateral dofs stay free
