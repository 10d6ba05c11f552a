"""Arc-length continuation and stability against closed forms.

Von Mises truss loaded through a soft spring (snap-back). Bars of stiffness
``k`` from ``(±a, 0)`` to the apex ``(0, h)``; the apex moves vertically only
(its x is fixed) by ``w``; with ``y = h - w`` and bar length
``l = √(a² + y²)``, ``L = √(a² + h²)``, the vertical force the truss resists
with is ``F(y) = 2k (L/l - 1) y``. Its maximum (the snap-through load under
force control) is at ``dF/dy = 2k (L a²/l³ - 1) = 0``: ``l* = (L a²)^{1/3}``.
A vertical spring ``k_s`` of length ``L_s`` above the apex is pushed down at
its top by ``u``; it carries the same force, so ``u = w + F/k_s``. The
reduced tangent (one unknown, the apex height) is ``dF/dw + k_s``; it
vanishes — ``u`` turns back, a snap-back — where ``2k(1 - L a²/l³) = -k_s``:
``l_c = (L a² / (1 + k_s/(2k)))^{1/3}``, ``y = ±√(l_c² - a²)``.

Euler column: ``n`` bars (``k_e``, length ``L``) with hinges ``k`` at the
interior nodes, ends pinned, the far end pushed in by ``u``. In the straight
state each bar has length ``l = L - u/n`` and force ``N = -k_e u/n``; the
lateral tangent is ``(k/l²) D₂ᵀD₂ + (N/l) D₁ᵀD₁`` with ``D₁``, ``D₂`` first and
second differences, both diagonal in the modes ``sin(jπi/n)``
(eigenvalue of ``D₁ᵀD₁``: ``λ_j = 4 sin²(jπ/2n)``), so the first mode bifurcates
at ``k_e u/n = k λ_1 / l``: with ``c = k λ_1 / k_e`` and ``s = u/n``,
``s (L - s) = c``, ``s = (L - √(L² - 4c))/2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bipanto
from bipanto import SpringModel
from bipanto.constraints import Fixed, Prescribed, Reduction
from bipanto.experiments import Experiment
from bipanto.lattice import chain
from bipanto.lattice.network import SpringNetwork
from bipanto.solver import ArcLengthOptions, ArcLengthSolver, NewtonOptions, PathSolver

TIGHT = NewtonOptions(rtol=1e-12, atol=1e-12)
A, H, K, KS, LS = 10.0, 2.0, 10.0, 0.2, 20.0


def von_mises_solver(linear_solver: str = "auto") -> PathSolver:
    net = SpringNetwork(
        X=np.array([[-A, 0.0], [A, 0.0], [0.0, H], [0.0, H + LS]]),
        bars=np.array([[0, 2], [1, 2], [2, 3]]),
        hinges=np.zeros((0, 3), int),
        bar_family=np.array(["bar", "bar", "spring"]),
        hinge_family=np.zeros(0, str),
        node_sets={"base": [0, 1], "apex": [2], "top": [3]},
    )
    model = SpringModel(net, {"k": K, "k_s": KS}, family_parameters={"bar": "k", "spring": "k_s"})
    red = Reduction(
        net,
        [Fixed("base"), Fixed("apex", components=(0,)), Prescribed("top", direction=(0.0, -1.0))],
    )
    opt = NewtonOptions(rtol=1e-12, atol=1e-12, linear_solver=linear_solver)
    return PathSolver(model, red, opt)


def truss_force(y):
    L = math.hypot(A, H)
    return 2 * K * (L / np.hypot(A, y) - 1) * y


def test_von_mises_snap_back_limit_points_and_limit_load():
    r = ArcLengthSolver(von_mises_solver(), ArcLengthOptions(ds=0.5)).solve(8.0)
    assert r.complete and r.n_steps <= 50
    assert r.control == "arc-length"
    # every state is an equilibrium of the closed form: F = F(y), u = w + F/k_s
    y = r.positions[:, 2, 1]
    np.testing.assert_allclose(r.force, truss_force(y), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.displacement, (H - y) + r.force / KS, rtol=1e-9)
    # the path turns back in u (snap-back) and ends at u_end exactly
    assert np.any(np.diff(r.displacement) < 0)
    assert r.displacement[-1] == pytest.approx(8.0, abs=1e-12)
    # stability: unstable (1 negative eigenvalue) exactly between the two turning points
    L = math.hypot(A, H)
    lc = (L * A * A / (1 + KS / (2 * K))) ** (1 / 3)
    yc = math.sqrt(lc * lc - A * A)
    assert np.array_equal(r.negative_eigenvalues == 1, np.abs(y) < yc)
    limits = [c for c in r.critical_points if c.kind == "limit point"]
    assert len(limits) == 2
    for c, yy in zip(limits, (yc, -yc)):
        F = truss_force(yy)
        assert c.force == pytest.approx(F, rel=1e-6)
        assert c.displacement == pytest.approx(H - yy + F / KS, rel=1e-6)
        assert abs(c.eigenvalue) < 1e-8
    # the limit load under force control: the truss' maximum force
    ls = (L * A * A) ** (1 / 3)
    F_max = truss_force(math.sqrt(ls * ls - A * A))
    fmax = [c for c in r.critical_points if c.kind == "force maximum"]
    assert len(fmax) == 1 and fmax[0].force == pytest.approx(F_max, rel=1e-6)
    assert max(r.force[: fmax[0].step + 2]) <= F_max * (1 + 1e-12)


@pytest.mark.parametrize("method", ["splu", "qdldl", "pardiso", "cholmod"])
def test_inertia_is_the_same_with_every_linear_solver(method):
    from bipanto.solver.linear import available_methods

    if method not in available_methods():
        pytest.skip(f"{method} not installed")
    ref = ArcLengthSolver(von_mises_solver("splu"), ArcLengthOptions(ds=0.5)).solve(8.0)
    r = ArcLengthSolver(von_mises_solver(method), ArcLengthOptions(ds=0.5)).solve(8.0)
    np.testing.assert_array_equal(r.negative_eigenvalues, ref.negative_eigenvalues)
    np.testing.assert_allclose(r.force, ref.force, rtol=1e-9, atol=1e-12)


def test_corrector_converges_quadratically():
    """Residuals of the bordered Newton corrector: r_{k+1} ≤ C r_k² (exact Jacobian).

    Steps without cuts only (a cut step's history joins two attempts); the last state
    (landed on u_end by displacement control) is left out. Pairs whose successor is at
    round-off (< 1e-13 N) say nothing about the rate.
    """
    r = ArcLengthSolver(von_mises_solver(), ArcLengthOptions(ds=0.5)).solve(8.0)
    pairs = [
        (h[i], h[i + 1])
        for h, c in zip(r.residual_history[:-1], r.cuts[:-1])
        if c == 0
        for i in range(len(h) - 1)
        if h[i] < 1e-2 and h[i + 1] > 1e-13
    ]
    assert len(pairs) >= 20
    C = max(b / a**2 for a, b in pairs)
    assert C < 10.0  # N⁻¹; linear convergence would give ratios ~ 1/r_k, i.e. >> 100


def column(n=6, L=10.0, k_e=100.0, k=5.0):
    net = chain(n, length=L)
    exp = Experiment("column", net, (Fixed("first"), Prescribed("last", direction=(-1.0, 0.0))))
    params = {"k_e": k_e, "k_r": k}
    model = SpringModel(net, params, family_parameters={"bar": "k_e", "bend": "k_r"})
    c = k * 4 * math.sin(math.pi / (2 * n)) ** 2 / k_e
    s = (L - math.sqrt(L * L - 4 * c)) / 2
    return exp, model, n * s, k_e * s


def test_euler_column_bifurcation_and_branch_switching():
    exp, model, u_cr, P_cr = column()
    opt = ArcLengthOptions(ds=0.1 * u_cr)
    r = bipanto.simulate(
        exp, model.params, [1.5 * u_cr], TIGHT, model=model, control="arc-length", arc_length=opt
    )
    bif = [c for c in r.critical_points if c.kind == "bifurcation"]
    assert len(bif) == 1
    assert bif[0].displacement == pytest.approx(u_cr, rel=1e-8)
    assert bif[0].force == pytest.approx(P_cr, rel=1e-8)
    assert (bif[0].negative_before, bif[0].negative_after) == (0, 1)
    # the mode is the first sine, lateral only
    i = np.arange(7)
    mode = bif[0].mode
    np.testing.assert_allclose(np.abs(mode[:, 1]), np.sin(np.pi * i / 6), atol=1e-6)
    np.testing.assert_allclose(mode[:, 0], 0.0, atol=1e-6)
    # straight fundamental path: stable before, unstable after u_cr
    np.testing.assert_array_equal(r.negative_eigenvalues, (r.displacement > u_cr).astype(int))
    assert np.abs(r.positions[:, :, 1]).max() < 1e-9

    # on request the path switches onto the buckled branch, which is stable
    sw = ArcLengthOptions(ds=0.1 * u_cr, ds_max=5 * u_cr, switch_branch=True)
    b = bipanto.simulate(
        exp, model.params, [3 * u_cr], TIGHT, model=model, control="arc-length", arc_length=sw
    )
    after = b.arc_length > bif[0].arc_length + 1e-9
    assert after.sum() >= 3
    assert np.abs(b.positions[after, :, 1]).max() > 0.1  # buckled sideways
    assert np.all(b.negative_eigenvalues[after] == 0)
    assert b.displacement[-1] == pytest.approx(3 * u_cr)
    # post-buckling of the elastic chain: the force stays near the critical load
    np.testing.assert_allclose(b.force[after], P_cr, rtol=0.05)


def test_mode_export_and_drawing(tmp_path):
    pytest.importorskip("meshio")
    from bipanto.solver.stability import export_mode, plot_mode

    exp, model, u_cr, _ = column()
    r = bipanto.simulate(
        exp,
        model.params,
        [1.5 * u_cr],
        TIGHT,
        model=model,
        control="arc-length",
        arc_length=ArcLengthOptions(ds=0.1 * u_cr),
    )
    c = next(c for c in r.critical_points if c.kind == "bifurcation")
    (vtu,) = export_mode(tmp_path / "mode.vtu", exp.network, c, scale=2.0)
    import meshio

    m = meshio.read(vtu)
    np.testing.assert_allclose(m.point_data["mode"][:, :2], 2.0 * c.mode)
    (png,) = plot_mode(tmp_path / "mode.png", exp.network, c)
    assert png.stat().st_size > 1000


def test_arc_length_options_are_validated():
    with pytest.raises(ValueError, match="ArcLengthOptions.ds"):
        ArcLengthOptions(ds=-1.0)
    with pytest.raises(ValueError, match="ArcLengthOptions.max_steps"):
        ArcLengthOptions(max_steps=0)
    with pytest.raises(ValueError, match="control"):
        bipanto.simulate("A1", bipanto.PAPER_PARAMS, [1.0], control="arclength")


def test_cli_control_arc_length(tmp_path):
    """``bipanto simulate --control arc-length`` follows the branch to the last displacement."""
    import json

    from bipanto.cli import main

    code = main(
        ["simulate", "A1", "--control", "arc-length", "--max-displacement", "10", "--steps", "5"]
        + ["--out", str(tmp_path), "--no-plot", "--quiet"]
    )
    assert code == 0
    out = json.loads((tmp_path / "result.json").read_text())
    assert out["control"] == "arc-length"
    assert out["displacement_mm"][-1] == pytest.approx(10.0)
    assert out["negative_eigenvalues"] == [0] * len(out["displacement_mm"])
    ref = bipanto.simulate("A1", bipanto.PAPER_PARAMS, [10.0])
    assert out["force_N"][-1] == pytest.approx(float(ref.force[-1]), rel=1e-7)
