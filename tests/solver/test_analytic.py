"""Hand-checkable equilibria solved with PathSolver, compared with closed forms.

Small SpringNetworks (``bipanto.lattice.chain``) with custom family→parameter maps and
the condition objects of ``bipanto.constraints``; each expected value is derived in the
test's docstring, independently of the library.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from bipanto import SpringModel
from bipanto.constraints import Fixed, PivotedRigidBody, Prescribed, Reduction
from bipanto.elements import Polynomial
from bipanto.lattice import chain
from bipanto.solver import NewtonOptions, PathSolver

FAM = {"bar": "k_e", "bend": "k_r"}
TIGHT = NewtonOptions(rtol=1e-12, atol=1e-12)


def solve(net, params, conds, path, laws=None):
    model = SpringModel(net, params, family_parameters=FAM, laws=laws or {})
    return PathSolver(model, Reduction(net, conds), TIGHT).solve_path(path)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_chain_axial_stretch(sign):
    """n bars in series, first node fixed, last moved by (u, 0): F = k_e u / n.

    The straight chain stays straight (zero transverse residual by symmetry); each bar
    stretches by u/n; the reaction is the bar force k_e u/n; energy n·½k_e(u/n)².
    """
    n, L, k_e = 4, 2.0, 7.0
    net = chain(n, length=L)
    u = sign * np.linspace(0.1, 1.0, 5)
    r = solve(net, {"k_e": k_e, "k_r": 0.3}, [Fixed("first"), Prescribed("last")], u)
    np.testing.assert_allclose(r.force, k_e * u / n, rtol=1e-10)
    np.testing.assert_allclose(r.energy, 0.5 * k_e * u**2 / n, rtol=1e-10)
    i = np.arange(n + 1)
    np.testing.assert_allclose(r.positions[:, :, 0], i * L + np.outer(u, i / n), atol=1e-10)
    np.testing.assert_allclose(r.positions[:, :, 1], 0.0, atol=1e-12)


def test_chain_axial_nonlinear_law():
    """Same chain with a Polynomial bar law: F = k (s + c2 s² + c3 s³), s = u/n."""
    n, k, c2, c3 = 3, 5.0, 0.8, 2.0
    net = chain(n, length=1.5)
    u = np.linspace(0.2, 1.2, 6)
    r = solve(
        net,
        {"k_e": k, "k_r": 0.5},
        [Fixed("first"), Prescribed("last")],
        u,
        laws={"bar": Polynomial(c2, c3)},
    )
    s = u / n
    np.testing.assert_allclose(r.force, k * (s + c2 * s**2 + c3 * s**3), rtol=1e-10)


def test_single_bar_driven_obliquely():
    """Bar (0,0)–(L,0); the end is moved to (L, u), no free dof.

    l = √(L² + u²); the reaction along y is k (l - L) · u / l.
    """
    L, k = 2.0, 3.0
    net = chain(1, length=L)
    u = np.array([0.5, 1.0, 2.0, 4.0])
    r = solve(net, {"k_e": k}, [Fixed("first"), Prescribed("last", (0.0, 1.0))], u)
    l = np.hypot(L, u)
    np.testing.assert_allclose(r.force, k * (l - L) * u / l, rtol=1e-12)


def test_single_bar_rigid_rotation():
    """Bar (0,0)–(L,0); the end's y is driven to u, its x free: a pure rotation.

    Equilibrium keeps the length: x = √(L² - u²) (up to u = 0.9 L, a 64° rotation),
    zero energy and zero reaction — large rotations cost nothing.
    """
    L = 2.0
    net = chain(1, length=L)
    u = np.linspace(0.1, 0.9, 9) * L
    r = solve(
        net, {"k_e": 10.0}, [Fixed("first"), Prescribed("last", (0.0, 1.0), components=(1,))], u
    )
    np.testing.assert_allclose(r.positions[:, 1, 0], np.sqrt(L**2 - u**2), rtol=1e-10)
    np.testing.assert_allclose(r.force, 0.0, atol=1e-9)
    np.testing.assert_allclose(r.energy, 0.0, atol=1e-18)


def test_two_bar_chain_with_hinge():
    """Nodes 0=(0,0), 1=(L,0) fixed; node 2 (at (2L,0)) has y driven to u, x free.

    With a = x₂ - L, l = √(a² + u²) and the turn angle at node 1 φ = atan2(u, a)
    (r1 = (L, 0), r2 = (a, u): cross L u, dot L a):

        E = ½ k_e (l - L)² + ½ k_r φ²
        ∂E/∂a = k_e (l - L) a/l - k_r φ u/l² = 0          (x equilibrium of node 2)
        F = ∂E/∂u = k_e (l - L) u/l + k_r φ a/l²          (reported reaction)

    The root a(u) is found with brentq. For small u: a ≈ L, φ ≈ u/L, so
    F ≈ k_r u / L² (the hinge moment k_r φ balanced by F times the arm L).
    """
    L, k_e, k_r = 3.0, 10.0, 2.0
    net = chain(2, length=L)
    u = np.array([0.01, 0.3, 1.0, 1.8, 2.4])
    r = solve(
        net,
        {"k_e": k_e, "k_r": k_r},
        [Fixed([0, 1]), Prescribed([2], (0.0, 1.0), components=(1,))],
        u,
    )
    F, xs = [], []
    for ui in u:

        def g(a, ui=ui):
            l = math.hypot(a, ui)
            return k_e * (l - L) * a / l - k_r * math.atan2(ui, a) * ui / l**2

        a = brentq(g, 1e-9, 2 * L, xtol=1e-14)
        l = math.hypot(a, ui)
        F.append(k_e * (l - L) * ui / l + k_r * math.atan2(ui, a) * a / l**2)
        xs.append(L + a)
    np.testing.assert_allclose(r.positions[:, 2, 0], xs, rtol=1e-9)
    np.testing.assert_allclose(r.force, F, rtol=1e-8)
    # small-deflection asymptote F ≈ k_r u / L², relative error O(u²)
    assert r.force[0] == pytest.approx(k_r * u[0] / L**2, rel=1e-3)


def test_rigid_body_rotation_moment_balance():
    """Bar 0–1 is a rigid body pivoting at node 0; node 2 is moved to (2L, u).

    Reduced unknown: θ, node 1 at L(cos θ, sin θ). Hand-written energy
    E(θ) = ½ k_e (|x₂ - x₁| - L)² + ½ k_r φ², φ = atan2(r1 × r2, r1 · r2) with
    r1 = x₁ - x₀, r2 = x₂ - x₁, minimised over θ with scipy. The reported force is the
    vertical reaction at node 2; the moment about the pivot of the internal forces on the
    rigid body vanishes at equilibrium.
    """
    L, k_e, k_r = 2.0, 4.0, 3.0
    net = chain(2, length=L)
    u = np.array([0.2, 0.8, 1.5])
    r = solve(
        net,
        {"k_e": k_e, "k_r": k_r},
        [PivotedRigidBody([0, 1], (0.0, 0.0)), Prescribed([2], (0.0, 1.0))],
        u,
    )

    def energy(th, ui):
        x1 = L * np.array([math.cos(th), math.sin(th)])
        r1, r2 = x1, np.array([2 * L, ui]) - x1
        phi = math.atan2(r1[0] * r2[1] - r1[1] * r2[0], r1 @ r2)
        return 0.5 * k_e * (np.linalg.norm(r2) - L) ** 2 + 0.5 * k_r * phi**2

    for k, ui in enumerate(u):
        th = minimize_scalar(
            lambda t, ui=ui: energy(t, ui),
            bounds=(-1.0, 1.5),
            method="bounded",
            options={"xatol": 1e-10},
        ).x
        assert r.rotations[k, 0] == pytest.approx(th, abs=1e-6)
        # the spring pulls node 1 towards the raised node 2: a counter-clockwise rotation
        assert r.rotations[k, 0] > 0
        model = SpringModel(net, {"k_e": k_e, "k_r": k_r}, family_parameters=FAM)
        f = model.evaluate(r.positions[k].ravel(), 1)[1].reshape(-1, 2)
        x = r.positions[k]
        moment = sum(x[a, 0] * f[a, 1] - x[a, 1] * f[a, 0] for a in (0, 1))
        assert abs(moment) < 1e-10
