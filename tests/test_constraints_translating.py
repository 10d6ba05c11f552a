"""``Translating`` (a node set moving by one free amplitude) and ``SpringModel.with_params``.

Reference: two equal bars in series, k_e each, the middle node sliding along
the axis: the end force is k_e u / 2 and the middle node moves by u / 2
(Hooke's law for springs in series).
"""

import numpy as np
import pytest

import bipanto
from bipanto.constraints import ConstraintError, Fixed, Prescribed, Reduction, Translating
from bipanto.experiments import Experiment
from bipanto.lattice import chain


def _series(k_e: float = 7.0):
    net = chain(2, length=3.0)
    exp = Experiment(
        "series",
        net,
        (Fixed("first"), Translating([1], (1.0, 0.0)), Prescribed("last", (1.0, 0.0))),
    )
    model = bipanto.SpringModel(
        net, {"k_e": k_e, "k_b": 1.0}, family_parameters={"bar": "k_e", "bend": "k_b"}
    )
    return exp, model


def test_translating_set_gives_series_springs():
    exp, model = _series()
    u = np.array([0.1, 0.3, 0.6])
    res = bipanto.simulate(exp, model.params, u, model=model, sensitivities=True)
    np.testing.assert_allclose(res.force, 7.0 * u / 2, rtol=1e-9)
    np.testing.assert_allclose(res.extras["translations"][:, 0], u / 2, rtol=1e-9)
    # dF/dk_e = u / 2 for the series pair; the bend spring carries no load on the axis
    np.testing.assert_allclose(res.force_sensitivity["k_e"], u / 2, rtol=1e-7)
    np.testing.assert_allclose(res.force_sensitivity["k_b"], 0.0, atol=1e-9)


def test_translating_jacobian_matches_finite_differences():
    exp, _ = _series()
    red = exp.reduction()
    z = red.z0() + 0.01 * np.arange(red.nz)
    J = red.J(z).toarray()
    h = 1e-7
    fd = np.stack(
        [(red.q(z + h * e, 0.2) - red.q(z - h * e, 0.2)) / (2 * h) for e in np.eye(red.nz)], axis=1
    )
    np.testing.assert_allclose(J, fd, atol=1e-8)
    w = red.weights(z)
    v = np.arange(red.n_dof, dtype=float)
    np.testing.assert_allclose(red.JT(v, w), J.T @ v, atol=1e-12)


def test_translating_components_leave_the_others_free():
    """Only x follows the amplitude: y of the middle node stays a free dof, so a
    transverse load path is the same series pair (the y equilibrium is at y = 0)."""
    net = chain(2, length=3.0)
    exp = Experiment(
        "roller",
        net,
        (Fixed("first"), Translating([1], (1.0, 0.0), (0,)), Prescribed("last", (1.0, 0.0))),
    )
    red = exp.reduction()
    assert red.nz == 2 and 3 in red.free  # the amplitude and y of node 1
    model = bipanto.SpringModel(
        net, {"k_e": 7.0, "k_b": 1.0}, family_parameters={"bar": "k_e", "bend": "k_b"}
    )
    u = np.array([0.1, 0.3])
    res = bipanto.simulate(exp, model.params, u, model=model)
    np.testing.assert_allclose(res.force, 7.0 * u / 2, rtol=1e-9)
    np.testing.assert_allclose(res.positions[:, 1, 1], 0.0, atol=1e-12)


def test_translating_rejects_zero_direction_and_overlap():
    net = chain(2)
    with pytest.raises(ConstraintError, match="direction"):
        Reduction(net, [Translating([1], (0.0, 0.0))])
    with pytest.raises(ConstraintError, match="direction"):
        Reduction(net, [Translating([1], (0.0, 1.0), (0,))])  # zero on its only component
    with pytest.raises(ConstraintError, match="components"):
        Reduction(net, [Translating([1], (1.0, 0.0), (2,))])
    with pytest.raises(ConstraintError, match="already"):
        Reduction(net, [Fixed([1]), Translating([1])])


def test_with_params_keeps_type_pattern_and_updates_stiffness():
    class Sub(bipanto.SpringModel):
        pass

    net = bipanto.bipantographic(2, 2)
    m = Sub(net, bipanto.PAPER_PARAMS)
    _ = m.pattern
    m2 = m.with_params({"k_e": 2 * bipanto.PAPER_PARAMS["k_e"]})
    assert type(m2) is Sub and m2.pattern is m.pattern
    rng = np.random.default_rng(3)
    q = net.q0 + 0.2 * rng.standard_normal(net.n_dof)
    fresh = bipanto.SpringModel(net, {**bipanto.PAPER_PARAMS, "k_e": 2 * 15.03})
    np.testing.assert_allclose(m2.evaluate(q, 1)[1], fresh.evaluate(q, 1)[1], rtol=1e-12)
    assert m.params["k_e"] == bipanto.PAPER_PARAMS["k_e"]  # the original is unchanged
