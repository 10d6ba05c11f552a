"""Building blocks of the diagnosis: noise, dense evaluation, statistics, refit, generator.

Reference numbers: ``data/paper-synthetic`` was made with the baseline model at
the paper's optimum with σ = 25 mN load-cell noise (its README), so the dense
χ²/n there is ≈ 1 at those parameters.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bipanto.diagnosis import dense, states
from bipanto.diagnosis.screening import score
from bipanto.diagnosis.selection import compare, null_z
from bipanto.experiments import PAPER_PARAMS, preset
from bipanto.experiments.recordings import load_dataset
from bipanto.identification.evaluator import Evaluation
from bipanto.identification.optimize import LMOptions, levenberg_marquardt
from bipanto.identification.parameters import Parameter, Parameters
from bipanto.identification.stats import MAD_TO_SD, estimate_noise
from bipanto.identification.stats import FitStatistics as ModelStats
from bipanto.modelspec import BaseSpec
from bipanto.physics.contact_fit import FittedThicknessContactSpec
from bipanto.simulate import simulate
from bipanto.synthetic import jittered_grid
from bipanto.synthetic.concealed import ConcealedError, Concealment, make_dataset

DATA = Path(__file__).resolve().parents[2] / "data" / "paper-synthetic"


def _mad_noise(u, f):
    """Reference estimate: MAD of each sample against the linear interpolation of its
    neighbours, whose variance is σ²(1 + w² + (1−w)²) for white noise."""
    w = (u[2:] - u[1:-1]) / (u[2:] - u[:-2])
    e = (f[1:-1] - (w * f[:-2] + (1 - w) * f[2:])) / np.sqrt(1 + w**2 + (1 - w) ** 2)
    return float(MAD_TO_SD * np.median(np.abs(e)))


def test_record_noise_is_unbiased_and_more_efficient_than_mad():
    """Local cubic fits: mean σ̂ within 2 % of σ over 40 records, and less scatter."""
    sig = 0.025
    ours, mad = [], []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        u = jittered_grid(50.0, 240, 0.4, rng)
        f = 0.02 * u**2 + np.sin(u / 5.0) + rng.normal(0, sig, u.size)
        ours.append(estimate_noise(u, f))
        mad.append(_mad_noise(u, f))
    assert abs(np.mean(ours) / sig - 1) < 0.02
    assert np.std(ours) < np.std(mad)
    assert max(abs(np.array(ours) / sig - 1)) < 0.2


def test_record_noise_ignores_an_outlier():
    rng = np.random.default_rng(3)
    u = np.linspace(0, 50, 240)
    f = 0.01 * u**2 + rng.normal(0, 0.025, u.size)
    f[100] += 5.0
    assert abs(estimate_noise(u, f) / 0.025 - 1) < 0.15


@pytest.fixture(scope="module")
def b2():
    return load_dataset(DATA).subset(["B2"])


def test_dense_evaluation_matches_direct_solve_and_noise(b2):
    """Spline through a 100-step path = solve at the recorded displacements (< 1 mN)."""
    sigma = {"B2": estimate_noise(b2["B2"].displacement, b2["B2"].force)}
    ev = dense.evaluate(b2, BaseSpec(), PAPER_PARAMS, sigma, names=("k_e", "k_r1", "k_r2"))
    e = ev.experiments["B2"]
    u = e.u[1:40]
    direct = simulate(preset("B2"), PAPER_PARAMS, u).force
    assert np.abs(e.simulated[1:40] - direct).max() < 1e-3
    assert 0.85 < ev.chi2 / ev.n < 1.2
    h = 1e-4 * PAPER_PARAMS["k_e"]
    up = dense.evaluate(b2, BaseSpec(), {**PAPER_PARAMS, "k_e": PAPER_PARAMS["k_e"] + h}, sigma)
    dn = dense.evaluate(b2, BaseSpec(), {**PAPER_PARAMS, "k_e": PAPER_PARAMS["k_e"] - h}, sigma)
    fd = (up.experiments["B2"].simulated - dn.experiments["B2"].simulated) / (2 * h)
    np.testing.assert_allclose(e.jacobian[:, 0], fd, rtol=1e-4, atol=1e-7)


def test_flag_states_reuses_measures():
    exp = preset("B2")
    res = simulate(exp, PAPER_PARAMS, np.linspace(5, 50, 10))
    m = states.state_measures(exp.network, res.positions)
    a = states.flag_states(exp.network, res, gap_tol=1.0)
    b = states.flag_states(exp.network, res, gap_tol=1.0, measures=m)
    assert [(f.kind, f.from_mm, f.value) for f in a] == [(f.kind, f.from_mm, f.value) for f in b]


def test_thickness_sensitivity_matches_finite_differences():
    """Analytic dF/dt_c of the fitted-thickness contact spec vs central differences."""
    spec = FittedThicknessContactSpec(thickness=0.8)
    exp = preset("B1")
    u = np.linspace(5.0, 40.0, 8)
    p = {"k_e": 13.8, "k_r1": 16.2, "k_r2": 19.6, "k_c": 30.0, "t_c": 0.8}
    res = spec.simulate(exp, p, u, sensitivities=True)
    h = 1e-5
    fd = (
        spec.simulate(exp, {**p, "t_c": 0.8 + h}, u).force
        - spec.simulate(exp, {**p, "t_c": 0.8 - h}, u).force
    ) / (2 * h)
    an = res.force_sensitivity["t_c"]
    assert np.abs(an).max() > 0.1  # contact is active: the test can fail
    assert np.abs(an - fd).max() < 1e-5 * np.abs(an).max() + 1e-7


def test_score_is_the_linear_refit_gain():
    rng = np.random.default_rng(0)
    J, g = rng.normal(size=(200, 3)), rng.normal(size=200)
    r = J @ [0.3, -1.0, 2.0] + 0.7 * g + rng.normal(size=200)

    def sse(A):
        x, *_ = np.linalg.lstsq(A, r, rcond=None)
        return float(np.sum((r - A @ x) ** 2))

    S, beta, rho = score(r, J, g)
    assert S == pytest.approx(sse(J) - sse(np.column_stack([J, g])), rel=1e-10)
    assert beta == pytest.approx(-0.7, abs=0.15)  # r + β g removes the signature
    assert np.sign(rho) == np.sign(beta)  # ρ > 0: a positive β helps


def _stats(chi2, k, tail=1.0, se=None):
    return ModelStats(
        chi2,
        1200,
        k,
        chi2 + 2 * k,
        chi2 + k * math.log(1200),
        math.sqrt(chi2 / 1200),
        {},
        se or {},
        tail,
    )


def test_compare_accepts_only_beyond_noise():
    base = _stats(1300.0, 3, tail=2.0)
    good = compare(
        base, _stats(1180.0, 4, tail=1.0, se={"c_e": 0.01}), {"c_e": 0.2}, ["c_e"], 0.01, 4
    )
    assert good.accepted and good.f_p < 0.0025 and good.z == pytest.approx(20.0)
    # a χ² drop of 4 for one parameter is what noise does: rejected
    weak = compare(
        base, _stats(1296.0, 4, tail=1.9, se={"c_e": 0.01}), {"c_e": 0.2}, ["c_e"], 0.01, 4
    )
    assert not weak.accepted and "not beyond noise" in weak.reasons[0]
    # significant drop but the coefficient is within noise of its null
    null = compare(
        base, _stats(1180.0, 4, tail=1.0, se={"c_e": 0.1}), {"c_e": 0.2}, ["c_e"], 0.01, 4
    )
    assert not null.accepted and any("null" in r for r in null.reasons)
    # the held-out prediction must improve too
    worse = compare(
        base, _stats(1180.0, 4, tail=2.5, se={"c_e": 0.01}), {"c_e": 0.2}, ["c_e"], 0.01, 4
    )
    assert not worse.accepted and any("held-out" in r for r in worse.reasons)


def test_null_z_of_a_clamp_is_on_the_compliance():
    """z of C = 1/k against 0 equals k/se(k) (delta method)."""
    name, z = null_z({"k_clamp": 20.0}, {"k_clamp": 2.0}, ["k_clamp"])
    assert name == "k_clamp" and z == pytest.approx(10.0)


def _linear_eval(params, u, y, sigma):
    a, b = params["a"], params["b"]
    r = (a * u + b * u * u - y) / sigma
    J = np.column_stack([u, u * u]) / sigma
    return Evaluation(dict(params), {"X": r}, {"X": J}, ("a", "b"), kind="dense")


def test_levenberg_marquardt_reaches_the_least_squares_solution():
    rng = np.random.default_rng(1)
    u = np.linspace(0, 10, 100)
    y = 1.5 * u + 0.2 * u * u + rng.normal(0, 0.1, u.size)
    P = Parameters([Parameter("a", 0.5, -10, 10), Parameter("b", 0.0, -10, 10)])
    opts = LMOptions(max_iterations=30, min_gain=1e-9, rtol=1e-14)
    ev, res = levenberg_marquardt(lambda p: _linear_eval(p, u, y, 0.1), P, opts)
    ref = np.linalg.lstsq(np.column_stack([u, u * u]), y, rcond=None)[0]
    assert res.success
    assert ev.params["a"] == pytest.approx(ref[0], rel=1e-4)
    assert ev.params["b"] == pytest.approx(ref[1], rel=1e-4)
    # with b bounded below its optimum the fit ends on the bound, χ² still decreasing
    Pb = Parameters([Parameter("a", 0.5, -10, 10), Parameter("b", 0.0, -1, 0.1)])
    evb, resb = levenberg_marquardt(lambda p: _linear_eval(p, u, y, 0.1), Pb, opts)
    assert evb.params["b"] == pytest.approx(0.1)
    assert resb.history == sorted(resb.history, reverse=True)


def test_concealment_validates_and_hides_the_truth():
    with pytest.raises(ConcealedError):
        Concealment("friction", {"k_e": 1.0, "k_r1": 1.0, "k_r2": 1.0})
    with pytest.raises(ConcealedError):
        Concealment("self_contact", {"k_e": 1.0, "k_r1": 1.0, "k_r2": 1.0}, {"mu": 0.3})
    c = Concealment(
        "clamp_compliance",
        {"k_e": 14.0, "k_r1": 15.0, "k_r2": 22.0},
        {"k_clamp": 10.0},
        experiments=("B2",),
        samples=40,
        noise_N=0.0,
    )
    rec = make_dataset(c)["B2"]
    text = rec.provenance["source"].lower()
    assert rec.provenance["synthetic"] is True
    assert not any(w in text for w in ("clamp", "contact", "stiffen", "k_e", "exponential"))
    # post-hoc map: the force at machine u is the specimen's force at v = u − F/k
    k = slice(5, 40, 7)
    v = rec.displacement[k] - rec.force[k] / 10.0
    direct = simulate(preset("B2"), c.base, v).force
    np.testing.assert_allclose(direct, rec.force[k], atol=2e-3)
