"""Self-contact energy: exact derivatives, invariance, non-penetration, touch rules.

References: finite differences (``tests/_helpers.py``); the barrier
``-(d - t)² ln(d/t)`` of IPC (Li et al., ACM TOG 39(4), 2020) is C² at ``d = t``.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import ConvergenceError, SpringNetwork, simulate
from bipanto.constraints import Fixed, Prescribed
from bipanto.experiments import Experiment
from bipanto.physics import ContactSettings, ContactTerm, PhysicsModel, contact_potential
from bipanto.physics.contact import PairRule
from tests._helpers import assert_close, fd_jacobian, rotation


def _network(X, bars, layer=None):
    return SpringNetwork(
        X=X,
        bars=bars,
        hinges=np.zeros((0, 3), int),
        bar_family=["bar"] * len(bars),
        hinge_family=[],
        bar_layer=layer,
    )


@pytest.fixture
def pile():
    """Four bars, two close pairs within contact distance 1 mm (no crossing)."""
    X = np.array(
        [
            [0.0, 0.0],
            [6.0, 0.3],
            [1.0, 0.7],
            [5.0, 0.9],
            [7.0, -0.4],
            [9.0, 2.5],
            [6.2, 1.0],
            [7.6, 1.1],
        ]
    )
    return _network(X, [[0, 1], [2, 3], [4, 5], [6, 7]], layer=[0, 1, 0, 1])


def _assembled_force(term, q):
    v = term.evaluate(q, 1)
    return np.bincount(v.dofs.ravel(), weights=v.force.ravel(), minlength=q.size)


@pytest.mark.parametrize("potential", ["barrier", "penalty"])
def test_potential_derivatives(potential):
    t = 1.0
    d = np.linspace(0.05, 0.99, 40)
    g, g_d, g_dd = contact_potential(potential, d, t)
    h = 1e-6
    gp, gdp, _ = contact_potential(potential, d + h, t)
    gm, gdm, _ = contact_potential(potential, d - h, t)
    assert_close(g_d, (gp - gm) / (2 * h), rtol=1e-6)
    assert_close(g_dd, (gdp - gdm) / (2 * h), rtol=1e-6)
    assert np.all(g > 0) and np.all(g_d < 0)  # repulsive
    # C² onset at d = t: value, slope and curvature vanish
    g1, gd1, gdd1 = contact_potential(potential, np.array([t]), t)
    np.testing.assert_allclose([g1[0], gd1[0], gdd1[0]], 0.0, atol=1e-14)


@pytest.mark.parametrize("potential", ["barrier", "penalty"])
def test_contact_force_and_tangent_fd(pile, potential):
    term = ContactTerm.build(
        pile, ContactSettings(thickness=1.0, potential=potential), {"k_c": 7.0}
    )
    q = pile.q0
    v = term.evaluate(q, 2)
    assert len(v.energy) >= 2 and np.all(v.energy > 0)
    f = _assembled_force(term, q)
    assert_close(f, _fd_grad(term, q), rtol=1e-6, what="force")
    K = np.zeros((q.size, q.size))
    np.add.at(K, (v.dofs[:, :, None], v.dofs[:, None, :]), v.tangent)
    assert_close(K, fd_jacobian(lambda y: _assembled_force(term, y), q), rtol=1e-5, what="K")
    np.testing.assert_allclose(K, K.T, atol=1e-10)


def _fd_grad(term, q, h=1e-6):
    g = np.empty(q.size)
    for i in range(q.size):
        qp, qm = q.copy(), q.copy()
        qp[i] += h
        qm[i] -= h
        g[i] = (term.evaluate(qp, 0).energy.sum() - term.evaluate(qm, 0).energy.sum()) / (2 * h)
    return g


def test_rigid_motion_invariance(pile):
    term = ContactTerm.build(pile, ContactSettings(thickness=1.0), {"k_c": 3.0})
    q = pile.q0
    R = rotation(0.7)
    q2 = (pile.X @ R.T + np.array([12.0, -4.0])).ravel()
    E1, E2 = term.evaluate(q, 0).energy.sum(), term.evaluate(q2, 0).energy.sum()
    assert E1 > 0
    np.testing.assert_allclose(E2, E1, rtol=1e-12)
    f1 = _assembled_force(term, q).reshape(-1, 2)
    f2 = _assembled_force(term, q2).reshape(-1, 2)
    np.testing.assert_allclose(f2, f1 @ R.T, atol=1e-10 * np.abs(f1).max())
    # no net force or moment: contact forces are internal
    np.testing.assert_allclose(f1.sum(axis=0), 0.0, atol=1e-10)
    moment = (pile.X[:, 0] * f1[:, 1] - pile.X[:, 1] * f1[:, 0]).sum()
    np.testing.assert_allclose(moment, 0.0, atol=1e-9)


def test_touch_rules(pile):
    q = pile.q0
    energy = {}
    for touch in ("all", "same_layer", "different_layer"):
        term = ContactTerm.build(pile, ContactSettings(thickness=1.0, touch=touch), {"k_c": 1.0})
        energy[touch] = term.evaluate(q, 0).energy.sum()
    np.testing.assert_allclose(energy["all"], energy["same_layer"] + energy["different_layer"])
    # layer map: classes (0, 1) both on print layer 0 -> everything is "same layer"
    term = ContactTerm.build(
        pile, ContactSettings(thickness=1.0, touch="same_layer", layers=(0, 0)), {"k_c": 1.0}
    )
    np.testing.assert_allclose(term.evaluate(q, 0).energy.sum(), energy["all"])


def test_adjacent_exclusion():
    # a zig-zag of three bars: 0-1, 1-2, 2-3; bars 0-1 and 2-3 are joined by bar 1-2
    X = np.array([[0.0, 0.0], [5.0, 0.0], [0.5, 0.5], [5.0, 0.8]])
    net = _network(X, [[0, 1], [1, 2], [2, 3]])
    pairs = np.array([[0, 2], [0, 1]])
    assert PairRule.build(net, ContactSettings()).allowed(pairs).tolist() == [True, False]
    assert PairRule.build(net, ContactSettings(exclude="adjacent")).allowed(pairs).tolist() == [
        False,
        False,
    ]


def _push_experiment():
    """Bar A fixed on the x axis; bar B above it, its top driven down by u."""
    X = np.array([[0.0, 0.0], [10.0, 0.0], [5.0, 2.0], [5.0, 8.0]])
    net = _network(X, [[0, 1], [2, 3]])
    conds = (Fixed([0, 1]), Fixed([2], (0,)), Prescribed([3], (0.0, -1.0)))
    return Experiment("push", net, conds, "custom")


@pytest.mark.parametrize("kc", [0.1, 10.0, 1000.0])
def test_pushed_bars_do_not_pass_through(kc):
    exp = _push_experiment()
    settings = ContactSettings(thickness=0.5)
    params = {"k_e": 5.0, "k_c": kc}
    model = PhysicsModel(
        exp.network, params, extra_terms=[ContactTerm.build(exp.network, settings)]
    )
    u = np.linspace(0.25, 4.0, 16)  # without contact node 2 would reach y = -2
    res = simulate(exp, params, u, model=model)
    y = res.positions[:, 2, 1]
    assert np.all(y > 0.0) and np.all(np.diff(y) <= 1e-12)
    assert res.force[u < 1.49].max() < 1e-9  # free fall until d = t at u = 1.5
    # reported force (dE/du) = bar B's compression = contact force on A
    l = res.positions[:, 3, 1] - y
    np.testing.assert_allclose(res.force, 5.0 * (6.0 - l), rtol=1e-6, atol=1e-9)
    assert res.force[-1] > 5.0  # B is compressed by more than 1 mm


def test_soft_penalty_cannot_push_through_silently():
    exp = _push_experiment()
    settings = ContactSettings(thickness=0.5, potential="penalty")
    params = {"k_e": 5.0, "k_c": 0.01}  # contact force at most k_c t = 5 mN
    model = PhysicsModel(
        exp.network, params, extra_terms=[ContactTerm.build(exp.network, settings)]
    )
    with pytest.raises(ConvergenceError):
        simulate(exp, params, np.linspace(0.5, 4.0, 8), model=model)


def test_verlet_list_gives_the_pairs_of_a_fresh_search():
    """PairRule.near along a deformation: the point–edge pairs of a fresh k-d tree search.

    The list is reused while the sheet moves less than its skin (a common
    translation does not count) and rebuilt beyond.
    """
    from bipanto.experiments import preset
    from bipanto.physics.contact import point_edge_pairs
    from bipanto.physics.geometry import candidate_pairs

    net = preset("A1").network
    rule = PairRule.build(net, ContactSettings())
    assert rule.skin == pytest.approx(0.5 * 17.0 / np.sqrt(2) / np.sqrt(3), rel=0.01)
    rng = np.random.default_rng(7)
    x, t = net.q0.reshape(-1, 2), 1.0
    rule.near(x, t)
    first = rule._near[0]
    rule.near(x + [25.0, -3.0], t)  # a rigid translation: the same list
    assert rule._near[0] is first
    rebuilt, touching = 0, 0
    for k in range(120):  # flattening with a drift and noise: bars come into contact
        x = x * [1.0, 0.99] + 0.05 * np.c_[np.sin(x[:, 1] / 9.0), np.cos(x[:, 0] / 11.0)]
        x = x + rng.normal(0, 0.01 * (k % 5), x.shape)
        before = rule._near[0]
        pairs = rule.near(x, t)
        rebuilt += rule._near[0] is not before
        fresh = candidate_pairs(x, net.bars, t)
        fresh = fresh[rule.allowed(fresh)]
        got, want = point_edge_pairs(net.bars, pairs, x, t), point_edge_pairs(net.bars, fresh, x, t)
        np.testing.assert_array_equal(got, want)
        touching += len(want)
    assert touching > 0, touching  # contact did occur
    assert 0 < rebuilt < 60, rebuilt  # reused, and rebuilt as the sheet deformed
