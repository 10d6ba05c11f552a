"""Elastoplastic springs (bipanto.physics.plasticity): return mapping and element kernels.

* 1-D law against the closed-form bilinear response with linear kinematic
  hardening (yield at ``σ_y``, post-yield slope ``kH/(k+H)``, elastic unloading,
  reverse yield at ``σ - H s_p = -σ_y``; the loop area of a closed strain cycle
  is the dissipation ``σ_y Σ|Δs_p|``);
* pin and bar kernels (SpringTerm with the law) against central finite
  differences of the energy (force) and of the force (tangent) at elastic and
  plastic states, tangent symmetry, rigid-motion invariance;
* commit / restore round trip and the model's parameters.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto import PAPER_PARAMS
from bipanto.elements import SpringTerm, bar_length, turn_angle
from bipanto.experiments import build, preset
from bipanto.physics.plasticity import PlasticitySpec, PlasticLaw, PlasticModel, plastic_model
from tests._helpers import assert_close, perturbed, rotation
from tests.elements.test_springs import _fd_elementwise

K, SY, H = 4.0, 1.0, 2.0  # stiffness, yield, hardening of the 1-D checks


def _drive(law: PlasticLaw, strains) -> np.ndarray:
    """σ after committing each strain of ``strains`` in turn (one spring)."""
    out = []
    k = np.array([K])
    for s in strains:
        sa = np.array([s])
        out.append(law(sa, k)[1][0])
        law.commit(sa, k)
    return np.array(out)


def test_bilinear_loading_unloading_and_reverse_yield() -> None:
    law = PlasticLaw(SY, H, 1)
    s_y = SY / K
    et = K * H / (K + H)
    s = np.array([0.1, 0.2, 0.5, 0.8, 0.6, 0.35, 0.0, -0.3])
    sig = _drive(law, s)
    # loading: elastic to s_y, then σ = σ_y + E_t (s - s_y)
    np.testing.assert_allclose(sig[:4], np.where(s[:4] <= s_y, K * s[:4], SY + et * (s[:4] - s_y)))
    # unloading from s = 0.8 is elastic with slope K until σ - H s_p = -σ_y
    sp = (SY + et * (0.8 - s_y) - SY) / H  # back stress H s_p = σ - σ_y on the yield surface
    peak = SY + et * (0.8 - s_y)
    np.testing.assert_allclose(sig[4], peak - K * 0.2)
    s_rev = 0.8 - (peak - (H * sp - SY)) / K  # reverse yield strain (Bauschinger)
    assert s[5] > s_rev > s[7]
    expect_last = H * sp - SY + et * (-0.3 - s_rev)
    np.testing.assert_allclose(sig[7], expect_last, rtol=1e-12)


def test_dissipation_of_a_closed_cycle_is_the_loop_area() -> None:
    law = PlasticLaw(SY, H, 1)
    s = np.r_[
        np.linspace(0, 0.8, 161), np.linspace(0.8, -0.8, 321)[1:], np.linspace(-0.8, 0, 161)[1:]
    ]
    sig = _drive(law, s)
    area = float(np.sum(0.5 * (sig[1:] + sig[:-1]) * np.diff(s)))  # ∮ σ ds
    stored = float(law.stored(np.array([0.0]), np.array([K]))[0])
    # work = stored + dissipated exactly up to the trapezoidal rule's error
    assert area == pytest.approx(stored + law.dissipated[0], rel=1e-4)
    # closed form: s_p = (K s ∓ σ_y)/(K + H) on the yield surface ξ = ±σ_y, so the
    # plastic strain goes 0 → 2.2/6 (at 0.8) → -2.2/6 (at -0.8) → -1/6 (yielding
    # again before 0 because K·0.8 > 2σ_y): Σ|Δs_p| = 7.8/6, dissipation σ_y · 1.3
    assert law.dissipated[0] == pytest.approx(SY * 7.8 / 6.0, rel=1e-12)


def _term(kind: str, committed: float, seed: int):
    rng = np.random.default_rng(seed)
    X = np.stack(np.meshgrid(np.arange(4.0), np.arange(3.0)), -1).reshape(-1, 2)
    X += rng.uniform(-0.2, 0.2, X.shape)
    nn = 2 if kind == "truss" else 3
    conn = np.array([rng.choice(12, size=nn, replace=False) for _ in range(15)])
    rest = bar_length(X[conn]) if kind == "truss" else turn_angle(X[conn])
    k = rng.uniform(0.5, 3.0, size=15)
    law = PlasticLaw(0.02, 0.7, 15)
    law.plastic_strain = rng.uniform(-committed, committed, 15)
    return SpringTerm(kind, conn, rest, k, law=law), X.ravel()


@pytest.mark.parametrize("kind", ["truss", "rotation"])
@pytest.mark.parametrize("state", ["elastic", "plastic"])
def test_kernel_force_and_tangent_vs_fd(kind: str, state: str) -> None:
    term, q0 = _term(kind, 0.05 if state == "plastic" else 0.0, seed=3)
    amp = 0.15 if state == "plastic" else 0.002
    q = perturbed(q0, amp, seed=4)
    s = term.strain(q)
    sp, _, plastic = term.law.return_map(s, term.k)
    xi = term.k * (s - term.law.plastic_strain) - term.law.hardening * term.law.plastic_strain
    # keep off the yield surface, where the law is not differentiable
    assert np.min(np.abs(np.abs(xi) - term.law.yield_value)) > 1e-4
    assert plastic.sum() >= 5 if state == "plastic" else not plastic.any()
    v = term.evaluate(q)
    fd_f = _fd_elementwise(lambda y: term.evaluate(y, 0).energy, q, v.dofs, h=1e-7)
    assert_close(v.force, fd_f, rtol=1e-5, what=f"{kind} {state} force")
    fd_K = _fd_elementwise(lambda y: term.evaluate(y, 1).force, q, v.dofs, h=1e-7)
    assert_close(v.tangent, fd_K, rtol=1e-5, atol_frac=1e-6, what=f"{kind} {state} tangent")
    np.testing.assert_allclose(v.tangent, np.swapaxes(v.tangent, 1, 2), atol=1e-10)


@pytest.mark.parametrize("kind", ["truss", "rotation"])
def test_kernel_rigid_motion_invariance(kind: str) -> None:
    term, q0 = _term(kind, 0.05, seed=5)
    q = perturbed(q0, 0.15, seed=6)
    v = term.evaluate(q)
    for theta, t in [(0.4, (3.0, -1.0)), (math.pi, (-4.0, 2.0))]:
        y = (q.reshape(-1, 2) @ rotation(theta).T + t).ravel()
        w = term.evaluate(y)
        np.testing.assert_allclose(w.energy, v.energy, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(
            w.force.reshape(-1, 2), v.force.reshape(-1, 2) @ rotation(theta).T, atol=1e-10
        )


def test_commit_restore_round_trip_and_reset() -> None:
    law = PlasticLaw(SY, H, 2)
    k = np.array([K, K])
    law.commit(np.array([0.5, -0.1]), k)
    st = law.state()
    law.commit(np.array([1.0, -1.0]), k)
    assert law.dissipated.sum() > 0
    law.restore(st)
    np.testing.assert_array_equal(law.state()[0], st[0])
    assert law.plastic_strain[1] == 0.0 and law.plastic_strain[0] > 0
    law.reset()
    assert not law.plastic_strain.any() and not law.dissipated.any()


def test_model_families_parameters_and_errors() -> None:
    exp = build("T", "extension", 2, 2)
    p = {**PAPER_PARAMS, "M_y": 2.0, "H_p": 3.0, "N_y": 5.0, "H_e": 1.0}
    m = plastic_model(exp.network, p, plastic=("pin", "bar"))
    names = {t.name for t in m.terms if isinstance(t.law, PlasticLaw)}
    assert names == {"pin", "bar"}
    m2 = m.with_params({"M_y": 4.0})
    law = next(t.law for t in m2.terms if t.name == "pin")
    assert law.yield_value == 4.0 and isinstance(m2, PlasticModel)
    with pytest.raises(ValueError, match="missing"):
        plastic_model(exp.network, PAPER_PARAMS)
    with pytest.raises(ValueError, match="positive"):
        plastic_model(exp.network, {**p, "M_y": 0.0})
    with pytest.raises(ValueError, match="plastic family"):
        plastic_model(exp.network, p, plastic=("bend_cell",))
    assert set(m.force_parameter_derivatives(exp.network.X.ravel())) == {
        "k_e", "k_r1", "k_r2", "M_y", "H_p", "N_y", "H_e"
    }  # fmt: skip


# a history that yields, unloads (elastic, then reverse yield at A1's pins) and reloads
_HISTORY = np.r_[np.arange(1, 13.1, 1.0), np.arange(12, 4.9, -1.0), np.arange(6, 16.1, 1.0)]


@pytest.mark.parametrize(
    "family, extra", [("pin", {"M_y": 2.0, "H_p": 3.0}), ("bar", {"N_y": 1.0, "H_e": 5.0})]
)
def test_path_sensitivities_match_finite_differences(family: str, extra: dict) -> None:
    """dF/dp along a loading–unloading history (implicit differentiation of every
    step, the plastic strains' d s_p/d p carried along) against central differences
    of whole-path solves (step 1e-5 relative)."""
    spec = PlasticitySpec(family)
    exp = preset("A1")
    p = {**PAPER_PARAMS, **extra}
    res = spec.simulate(exp, p, _HISTORY, sensitivities=True)
    plastic = res.dissipated_energy[-1] > 0
    assert plastic and set(res.force_sensitivity) == set(spec.parameters)
    for name in spec.parameters:
        h = 1e-5 * p[name]
        up = spec.simulate(exp, {**p, name: p[name] + h}, _HISTORY).force
        down = spec.simulate(exp, {**p, name: p[name] - h}, _HISTORY).force
        fd = (up - down) / (2 * h)
        err = np.abs(res.force_sensitivity[name] - fd).max() / np.abs(fd).max()
        assert err < 1e-5, (name, err)


def test_plasticity_spec_names_and_parameters() -> None:
    pins, bars = PlasticitySpec("pin"), PlasticitySpec("bar")
    assert (pins.name, bars.name) == ("plasticity", "plasticity_bars")
    assert pins.parameters == ("k_e", "k_r1", "k_r2", "M_y", "H_p")
    assert bars.parameters[3:] == ("N_y", "H_e") and set(bars.extra_defaults) == {"N_y", "H_e"}
    with pytest.raises(ValueError, match="family"):
        PlasticitySpec("bend_cell")
