"""Bar length and hinge turn angle: values, exact derivatives, invariances, smoothness.

Derivatives are checked against central finite differences (h = 1e-6 mm on unit-size
geometry, truncation ~h² and round-off ~1e-16/h, so agreement to ~1e-8 relative is
expected; tolerances are rtol 1e-6). The turn-angle sign follows the spec: with
r1 = x_s - x_p, r2 = x_q - x_s, Δφ = atan2(r1 × r2, r1 · r2), positive for a left turn.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.elements import (
    bar_length,
    bar_length_derivatives,
    turn_angle,
    turn_angle_derivatives,
)
from tests._helpers import assert_close, fd_jacobian, rotation

KINDS = {
    "bar": (bar_length_derivatives, 2),
    "hinge": (turn_angle_derivatives, 3),
}


def random_elements(nodes: int, m: int, seed: int) -> np.ndarray:
    """``m`` random, well-shaped elements of ``nodes`` nodes, shape ``(m, nodes, 2)``.

    Consecutive nodes are 0.5..1.5 mm apart, so lengths stay away from 0 and turn
    angles are spread over (-π, π) without touching ±π.
    """
    rng = np.random.default_rng(seed)
    x = np.zeros((m, nodes, 2))
    x[:, 0] = rng.uniform(-2, 2, size=(m, 2))
    heading = rng.uniform(-math.pi, math.pi, size=m)
    for a in range(1, nodes):
        if a > 1:
            heading = heading + rng.uniform(-2.8, 2.8, size=m)
        step = rng.uniform(0.5, 1.5, size=m)
        x[:, a] = x[:, a - 1] + step[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
    return x


def _per_element_fd(fun, x: np.ndarray) -> np.ndarray:
    """FD derivative of an elementwise function ``fun(x) -> (m, ...)`` w.r.t. its own coords.

    Perturbs local coordinate ``a`` of all elements at once (elements are independent).
    Returns ``(m, ..., nd)``.
    """
    m, k, _ = x.shape
    cols = []
    for a in range(2 * k):

        def f(t, a=a):
            y = x.reshape(m, -1).copy()
            y[:, a] += t
            return fun(y.reshape(m, k, 2))

        h = 1e-6
        cols.append((f(h) - f(-h)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_and_hessian_vs_fd(kind, seed):
    """First derivative vs FD of the value, second vs FD of the first; symmetry."""
    deriv, k = KINDS[kind]
    x = random_elements(k, 40, seed)
    g, g_q, g_qq = deriv(x)
    assert g_q.shape == (40, 2 * k) and g_qq.shape == (40, 2 * k, 2 * k)
    assert_close(g_q, _per_element_fd(lambda y: deriv(y, 1)[0], x), what=f"{kind} gradient")
    assert_close(g_qq, _per_element_fd(lambda y: deriv(y, 1)[1], x), what=f"{kind} Hessian")
    np.testing.assert_allclose(g_qq, np.swapaxes(g_qq, 1, 2), rtol=0, atol=1e-12)
    _, _, none = deriv(x, order=1)
    assert none is None


def test_value_functions_agree_with_derivative_functions():
    xb = random_elements(2, 10, 3)
    xh = random_elements(3, 10, 4)
    np.testing.assert_allclose(bar_length(xb), bar_length_derivatives(xb)[0], rtol=1e-15)
    np.testing.assert_allclose(turn_angle(xh), turn_angle_derivatives(xh)[0], rtol=1e-15)


def test_bar_hand_values():
    """Bar (0,0)–(3,4): l = 5, l_q = [-e, e], l_qq = (I - e eᵀ)/l in ±blocks, e = (0.6, 0.8)."""
    x = np.array([[[0.0, 0.0], [3.0, 4.0]]])
    l, l_q, l_qq = bar_length_derivatives(x)
    assert l[0] == pytest.approx(5.0)
    np.testing.assert_allclose(l_q[0], [-0.6, -0.8, 0.6, 0.8])
    P = (np.eye(2) - np.outer([0.6, 0.8], [0.6, 0.8])) / 5.0
    np.testing.assert_allclose(l_qq[0], np.block([[P, -P], [-P, P]]), atol=1e-15)


@pytest.mark.parametrize(
    "q, expected",
    [
        ((0.0, 1.0), math.pi / 2),  # left turn
        ((0.0, -1.0), -math.pi / 2),  # right turn
        ((1.0, 0.0), 0.0),  # straight
        ((1.0, 1.0), math.pi / 4),
        ((-1.0, 1e-9), math.pi - 1e-9),  # almost folded back, from the left
    ],
)
def test_turn_angle_sign_convention(q, expected):
    """p = (-1, 0), s = (0, 0): Δφ is the counter-clockwise angle from r1 = (1, 0) to r2 = q."""
    x = np.array([[[-1.0, 0.0], [0.0, 0.0], list(q)]])
    assert turn_angle(x)[0] == pytest.approx(expected, abs=1e-12)


def test_turn_angle_hand_gradient():
    """p=(-1,0), s=(0,0), q=(0,1): φ = θ(r2) - θ(r1) with θ_r = (-r_y, r_x)/|r|².

    ∂φ/∂x_p = θ_r(r1) = (0, 1); ∂φ/∂x_q = θ_r(r2) = (-1, 0); ∂φ/∂x_s = -(sum) = (1, -1).
    """
    x = np.array([[[-1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]])
    _, phi_q, _ = turn_angle_derivatives(x)
    np.testing.assert_allclose(phi_q[0], [0, 1, 1, -1, -1, 0], atol=1e-15)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_rigid_motion_invariance(kind):
    """Lengths and turn angles are invariant under rigid motions; gradients rotate with them.

    Consequences checked too: the gradient has zero resultant (translation) and zero
    moment Σ x_a × g_a (rotation), for every element.
    """
    deriv, k = KINDS[kind]
    x = random_elements(k, 30, 7)
    g, g_q, g_qq = deriv(x)
    for theta in (0.3, 2.5, -3.0, math.pi):
        R = rotation(theta)
        y = x @ R.T + np.array([5.0, -7.0])
        h, h_q, h_qq = deriv(y)
        np.testing.assert_allclose(h, g, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(
            h_q.reshape(30, k, 2), g_q.reshape(30, k, 2) @ R.T, rtol=1e-10, atol=1e-12
        )
        Rb = np.kron(np.eye(k), R)
        np.testing.assert_allclose(h_qq, Rb @ g_qq @ Rb.T, rtol=1e-9, atol=1e-11)
    gv = g_q.reshape(30, k, 2)
    np.testing.assert_allclose(gv.sum(axis=1), 0.0, atol=1e-13)
    moment = np.sum(x[..., 0] * gv[..., 1] - x[..., 1] * gv[..., 0], axis=1)
    np.testing.assert_allclose(moment, 0.0, atol=1e-12)


def _triple(theta1: float, theta2: float) -> np.ndarray:
    """Triple with r1 at polar angle theta1 and r2 at theta2 (unit lengths 1 and 1.3)."""
    s = np.array([0.4, -0.2])
    p = s - np.array([math.cos(theta1), math.sin(theta1)])
    q = s + 1.3 * np.array([math.cos(theta2), math.sin(theta2)])
    return np.array([[p, s, q]])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_turn_angle_smooth_near_pi(sign):
    """For |Δφ| → π (but < π) the atan2 form stays smooth: no jumps, exact derivatives.

    Sweep Δφ = ±(π - δ), δ from 0.3 down to 1e-5: the value follows the sweep
    (equal to the prescribed angle to 1e-12) and the analytic gradient matches FD with
    a step much smaller than δ.
    """
    deltas = np.geomspace(0.3, 1e-5, 40)
    vals = []
    for d in deltas:
        x = _triple(0.7, 0.7 + sign * (math.pi - d))
        phi, phi_q, phi_qq = turn_angle_derivatives(x)
        vals.append(phi[0])
        fd = fd_jacobian(lambda y: turn_angle(y.reshape(1, 3, 2)), x.ravel(), h=1e-8).ravel()
        assert_close(phi_q[0], fd, rtol=1e-5, atol_frac=1e-6, what=f"gradient at δ={d:g}")
    vals = np.asarray(vals)
    np.testing.assert_allclose(vals, sign * (math.pi - deltas), rtol=0, atol=1e-12)
    assert np.all(np.abs(np.diff(vals)) < 0.1)  # monotone approach, no 2π jumps


def test_turn_angle_across_polar_branch_cut():
    """r1 and r2 on opposite sides of the polar-angle branch cut (θ1 ≈ π, θ2 ≈ -π).

    Differencing absolute angles would give θ2 - θ1 ≈ -2π + 0.1; the turn angle is
    +0.1 and stays smooth while the pair rotates through the cut.
    """
    vals = []
    for shift in np.linspace(-0.2, 0.2, 41):
        th1 = math.pi - 0.05 + shift
        vals.append(turn_angle(_triple(th1, th1 + 0.1))[0])
    np.testing.assert_allclose(vals, 0.1, atol=1e-12)
    x = _triple(math.pi - 0.05, -math.pi + 0.05)
    assert turn_angle(x)[0] == pytest.approx(0.1, abs=1e-12)
    _, phi_q, phi_qq = turn_angle_derivatives(x)
    fd = fd_jacobian(lambda y: turn_angle(y.reshape(1, 3, 2)), x.ravel()).ravel()
    assert_close(phi_q[0], fd, what="gradient at branch cut")
    fd2 = fd_jacobian(lambda y: turn_angle_derivatives(y.reshape(1, 3, 2), 1)[1], x.ravel())
    assert_close(phi_qq[0], fd2.reshape(6, 6), what="Hessian at branch cut")
