"""SpringModel: global energy, force and tangent; parameter derivatives; validation.

On a 2×2 sheet (90 dofs) at a seeded deformed state (perturbation 0.4 mm on 17 mm
cells, strains up to a few %, hinge angles up to ~0.1 rad): global force vs central FD
of the global energy, global tangent vs central FD of the global force, and
∂f/∂k vs FD in each stiffness parameter.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringModel, bipantographic
from bipanto.assembly import assemble_vector
from bipanto.elements import ElementValues, Exponential, Polynomial
from tests._helpers import assert_close, fd_gradient, fd_jacobian, perturbed


@pytest.fixture(scope="module")
def sheet():
    return bipantographic(2, 2)


@pytest.mark.parametrize("laws", ["hookean", "nonlinear"])
def test_global_force_and_tangent_vs_fd(sheet, laws):
    law_map = (
        {}
        if laws == "hookean"
        else {
            "bar": Polynomial(c2=0.5, c3=1.0),
            "pin": Exponential(s_c=0.05),
            "bend_vertex": Polynomial(c2=-0.3),
        }
    )
    model = SpringModel(sheet, PAPER_PARAMS, laws=law_map)
    q = perturbed(sheet.q0, 0.4, seed=100)
    E, f, K = model.evaluate(q)
    assert E > 0
    assert E == pytest.approx(model.energy(q), rel=1e-14)
    assert_close(f, fd_gradient(model.energy, q), what="global force")
    Kd = K.toarray()
    assert_close(Kd, fd_jacobian(lambda y: model.evaluate(y, 1)[1], q), what="global tangent")
    np.testing.assert_allclose(Kd, Kd.T, rtol=0, atol=1e-11 * np.abs(Kd).max())
    # order=1 skips the tangent
    E1, f1, K1 = model.evaluate(q, order=1)
    assert K1 is None and E1 == E
    np.testing.assert_array_equal(f1, f)


def test_energy_is_sum_over_families(sheet):
    """Spec, "Total energy": Σ_bars ½ k_e (l - l0)² + Σ_pins ½ k_r1 (Δφ - φ0)² +
    Σ_bends ½ k_r2 Δφ², computed here directly from the network arrays."""
    q = perturbed(sheet.q0, 0.4, seed=102)
    x = q.reshape(-1, 2)
    l = np.linalg.norm(x[sheet.bars[:, 1]] - x[sheet.bars[:, 0]], axis=1)
    p, s, t = (x[sheet.hinges[:, i]] for i in range(3))
    r1, r2 = s - p, t - s
    dphi = np.arctan2(r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0], np.sum(r1 * r2, axis=1))
    k_h = np.where(sheet.hinge_family == "pin", PAPER_PARAMS["k_r1"], PAPER_PARAMS["k_r2"])
    E = 0.5 * PAPER_PARAMS["k_e"] * np.sum((l - sheet.l0) ** 2) + 0.5 * np.sum(
        k_h * (dphi - sheet.phi0) ** 2
    )
    assert SpringModel(sheet, PAPER_PARAMS).energy(q) == pytest.approx(E, rel=1e-12)


def test_force_parameter_derivatives_vs_fd(sheet):
    model = SpringModel(sheet, PAPER_PARAMS)
    q = perturbed(sheet.q0, 0.4, seed=101)
    d = model.force_parameter_derivatives(q)
    assert set(d) == {"k_e", "k_r1", "k_r2"}
    for p, v in PAPER_PARAMS.items():
        h = 1e-4 * v

        def f_at(k, p=p):
            return model.with_params({**PAPER_PARAMS, p: k}).evaluate(q, 1)[1]

        fd = (f_at(v + h) - f_at(v - h)) / (2 * h)
        assert_close(d[p], fd, rtol=1e-7, what=f"df/d{p}")
    # the three contributions add up to f (every law is linear in k)
    _, f, _ = model.evaluate(q, 1)
    np.testing.assert_allclose(sum(PAPER_PARAMS[p] * d[p] for p in d), f, rtol=1e-10, atol=1e-12)


def test_family_parameters_mapping(sheet):
    """A custom family→parameter map: one stiffness scaling all hinges together."""
    fam = {"bar": "a", "pin": "b", "bend_cell": "b", "bend_vertex": "b"}
    model = SpringModel(sheet, {"a": 2.0, "b": 3.0}, family_parameters=fam)
    q = perturbed(sheet.q0, 0.3, seed=7)
    ref = SpringModel(sheet, {"k_e": 2.0, "k_r1": 3.0, "k_r2": 3.0})
    assert model.energy(q) == pytest.approx(ref.energy(q), rel=1e-14)


def test_with_params_reuses_pattern(sheet):
    model = SpringModel(sheet, PAPER_PARAMS)
    q = perturbed(sheet.q0, 0.3, seed=8)
    _ = model.pattern
    m2 = model.with_params({**PAPER_PARAMS, "k_e": 2 * PAPER_PARAMS["k_e"]})
    assert m2.pattern is model.pattern
    assert model.params["k_e"] == PAPER_PARAMS["k_e"]  # original unchanged
    # doubling k_e adds the bar energy ½ k_e Σ (l - l0)² once more
    x = q.reshape(-1, 2)
    l = np.linalg.norm(x[sheet.bars[:, 1]] - x[sheet.bars[:, 0]], axis=1)
    e_bar = 0.5 * PAPER_PARAMS["k_e"] * np.sum((l - sheet.l0) ** 2)
    assert m2.energy(q) == pytest.approx(model.energy(q) + e_bar, rel=1e-12)


class _Tether:
    """An extra energy term: node 0 tied to a point by a zero-length spring, ½ c |x0 - p|²."""

    def __init__(self, c, p):
        self.c, self.p = c, np.asarray(p, float)

    def evaluate(self, q, order=2):
        d = q[:2] - self.p
        K = np.broadcast_to(self.c * np.eye(2), (1, 2, 2)) if order >= 2 else None
        return ElementValues(
            np.array([0.5 * self.c * d @ d]), (self.c * d)[None], K, np.array([[0, 1]])
        )


def test_extra_terms_are_added(sheet):
    """Extra terms enter energy, force and (through skfem COOData) the tangent."""
    base = SpringModel(sheet, PAPER_PARAMS)
    model = SpringModel(sheet, PAPER_PARAMS, extra_terms=[_Tether(5.0, [1.0, -2.0])])
    q = perturbed(sheet.q0, 0.3, seed=9)
    E0, f0, K0 = base.evaluate(q)
    E, f, K = model.evaluate(q)
    d = q[:2] - [1.0, -2.0]
    assert E == pytest.approx(E0 + 2.5 * d @ d, rel=1e-13)
    np.testing.assert_allclose(f[:2] - f0[:2], 5.0 * d, rtol=1e-12)
    np.testing.assert_array_equal(f[2:], f0[2:])
    dK = (K - K0).toarray()
    np.testing.assert_allclose(dK[:2, :2], 5.0 * np.eye(2), atol=1e-12)
    dK[:2, :2] = 0
    np.testing.assert_allclose(dK, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "params, match",
    [
        ({"k_e": 15.0, "k_r1": 14.0}, "missing 'k_r2'"),
        ({"k_e": -1.0, "k_r1": 14.0, "k_r2": 22.0}, r"params\['k_e'\].*positive"),
        ({"k_e": 15.0, "k_r1": 0.0, "k_r2": 22.0}, r"params\['k_r1'\].*positive"),
        ({"k_e": 15.0, "k_r1": 14.0, "k_r2": float("nan")}, r"params\['k_r2'\]"),
        ({"k_e": 15.0, "k_r1": 14.0, "k_r2": float("inf")}, r"params\['k_r2'\]"),
        ({"k_e": "stiff", "k_r1": 14.0, "k_r2": 22.0}, r"params\['k_e'\] must be a number"),
    ],
)
def test_bad_parameters(sheet, params, match):
    with pytest.raises(ValueError, match=match):
        SpringModel(sheet, params)


def test_family_without_parameter(sheet):
    with pytest.raises(ValueError, match="bend_vertex"):
        SpringModel(
            sheet,
            PAPER_PARAMS,
            family_parameters={"bar": "k_e", "pin": "k_r1", "bend_cell": "k_r2"},
        )
    with pytest.raises(TypeError, match="params must be a mapping"):
        SpringModel(sheet, [15.0, 14.0, 22.0])


@pytest.mark.parametrize("laws", ["hookean", "mixed"])
@pytest.mark.parametrize("order", [1, 2])
def test_values_and_force_match_the_terms_bit_for_bit(sheet, laws, order):
    """:meth:`SpringModel.values_and_force` (Hookean terms evaluated and assembled in one
    compiled call each) gives the numbers of the terms' own ``evaluate`` and of
    :func:`~bipanto.assembly.assemble_vector`, compared as bytes: the path solver's
    iterates, and the bundled data sets made from them, do not move."""
    law_map = {} if laws == "hookean" else {"pin": Exponential(s_c=0.05)}
    model = SpringModel(sheet, PAPER_PARAMS, laws=law_map, extra_terms=[_Tether(5.0, [1.0, -2.0])])
    q = perturbed(sheet.q0, 0.4, seed=101)
    ref = [t.evaluate(q, order) for t in model.terms]
    ref_x = [t.evaluate(q, order) for t in model.extra_terms]
    allv = ref + ref_x
    f_ref = assemble_vector([v.dofs for v in allv], [v.force for v in allv], model.n_dof)
    vals, extra, f = model.values_and_force(q, order)
    assert f.tobytes() == f_ref.tobytes()
    for a, b in zip(vals + extra, allv):
        assert a.energy.tobytes() == b.energy.tobytes()
        assert a.force.tobytes() == b.force.tobytes()
        np.testing.assert_array_equal(a.dofs, b.dofs)
        if order >= 2:
            assert a.tangent.tobytes() == b.tangent.tobytes()
        else:
            assert a.tangent is None
    vals2, extra2 = model.element_values(q, order)
    assert [v.force.tobytes() for v in vals2 + extra2] == [v.force.tobytes() for v in allv]
    assert model.values_and_force(q, order, force=False)[2] is None
