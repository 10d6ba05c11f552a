"""The paper's presets (spec Table 1) and the load-case builders.

Expected sizes, clamps and driven nodes follow the spec's "Conventions fixed for this
project"; the reduced sizes are counted by hand from those clamp sets.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import preset
from bipanto.constraints import Fixed, PivotedRigidBody, Prescribed
from bipanto.experiments import PAPER_PARAMS, PAPER_START, Experiment, build, point_force
from bipanto.lattice import chain

# spec Table 1: name -> (test kind, N, M, reinforced)
TABLE1 = {
    "A1": ("extension", 9, 9, False),
    "B1": ("extension", 7, 11, True),
    "A2": ("shear", 9, 9, True),
    "B2": ("shear", 7, 11, True),
    "A3": ("point", 9, 9, False),
}


@pytest.mark.parametrize("name", sorted(TABLE1))
def test_preset_matches_table1(name):
    kind, N, M, reinforced = TABLE1[name]
    exp = preset(name)
    assert isinstance(exp, Experiment)
    assert exp.name == name and exp.kind == kind
    assert exp.network.vertex_ids.shape == (N + 1, M + 1)
    assert exp.network.n_dof == 2 * ((N + 1) * (M + 1) + 9 * N * M)
    assert exp.settings["reinforced"] is reinforced


@pytest.mark.parametrize("name", ["A1", "B1", "A2", "B2"])
def test_clamps(name):
    """Left clamp fixed; right clamp driven by (u, 0) (extension) or (0, u) (shear);
    reinforced clamps also hold the centre nodes of the boundary columns."""
    kind, N, M, reinforced = TABLE1[name]
    exp = preset(name)
    net = exp.network
    fixed = np.concatenate([net.nodes(c.nodes) for c in exp.conditions if isinstance(c, Fixed)])
    driven = [c for c in exp.conditions if isinstance(c, Prescribed)]
    left = set(net.vertex_ids[:, 0].tolist())
    right = set(net.vertex_ids[:, M].tolist())
    if reinforced:
        left |= set(net.nodes("centre_left").tolist())
        right |= set(net.nodes("centre_right").tolist())
    assert set(fixed.tolist()) == left
    assert set(np.concatenate([net.nodes(c.nodes) for c in driven]).tolist()) == right
    d = (1.0, 0.0) if kind == "extension" else (0.0, 1.0)
    for c in driven:
        assert tuple(c.direction) == d and tuple(c.components) == (0, 1)
    red = exp.reduction()
    assert red.nz == net.n_dof - 2 * (len(left) + len(right))
    if name == "A1":
        assert red.nz == 1658 - 40  # 1618 unknowns
    # q_u moves exactly the driven dofs along the driving direction
    qu = red.q_u.reshape(-1, 2)
    ids = sorted(right)
    np.testing.assert_array_equal(qu[ids], np.broadcast_to(d, (len(ids), 2)))
    assert np.abs(qu).sum() == len(ids)


def test_point_force_preset():
    """A3: left vertices on a rigid body pivoting at (-5.1, -4.35) mm from vertex (0, 0);
    vertex (N, M) driven by (0, u) with x held."""
    exp = preset("A3")
    net = exp.network
    body = [c for c in exp.conditions if isinstance(c, PivotedRigidBody)]
    driven = [c for c in exp.conditions if isinstance(c, Prescribed)]
    assert len(body) == 1 and len(driven) == 1
    np.testing.assert_array_equal(np.sort(net.nodes(body[0].nodes)), np.sort(net.vertex_ids[:, 0]))
    np.testing.assert_allclose(body[0].pivot, net.X[net.vertex(0, 0)] + [-5.1, -4.35])
    np.testing.assert_array_equal(net.nodes(driven[0].nodes), [net.vertex(9, 9)])
    assert tuple(driven[0].direction) == (0.0, 1.0)
    red = exp.reduction()
    # 10 body vertices (20 dofs) + 2 dofs of the driven vertex eliminated, one angle added
    assert red.nz == 1658 - 22 + 1
    assert len(red.rigid) == 1


def test_point_force_options():
    net = build("x", "extension", 3, 4).network
    exp = point_force(net, pivot=(0.0, 0.0), load_vertex=(3, 2), reinforced=True)
    body = exp.conditions[0]
    assert set(net.nodes(body.nodes).tolist()) == set(net.vertex_ids[:, 0].tolist()) | set(
        net.nodes("centre_left").tolist()
    )
    np.testing.assert_array_equal(net.nodes(exp.conditions[1].nodes), [net.vertex(3, 2)])
    with pytest.raises(ValueError, match=r"load vertex \(2, 0\) is on the rigid body"):
        point_force(net, load_vertex=(2, 0))
    with pytest.raises(ValueError, match="pivot must be two finite numbers"):
        point_force(net, pivot=(float("nan"), 0.0))
    with pytest.raises(ValueError, match="vertex map"):
        point_force(chain(2))


def test_preset_names_case_insensitive_and_unknown():
    assert preset("a1").name == "A1"
    with pytest.raises(ValueError, match=r"unknown experiment preset 'C7'; known: A1"):
        preset("C7")


def test_build_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown test kind 'torsion'"):
        build("x", "torsion", 3, 3)
    with pytest.raises(ValueError, match="rows"):
        build("x", "extension", 0, 3)
    with pytest.raises(ValueError, match="cols"):
        build("x", "shear", 3, -2)


def test_experiment_needs_a_driven_condition():
    net = chain(2)
    with pytest.raises(ValueError, match="has no Prescribed"):
        Experiment("bad", net, (Fixed("first"),))


def test_paper_parameter_sets():
    """Spec (Identification): Nelder–Mead start (20, 10, 50), optimum (15.03, 14.53, 22.10)."""
    assert PAPER_PARAMS == {"k_e": 15.03, "k_r1": 14.53, "k_r2": 22.10}
    assert PAPER_START == {"k_e": 20.0, "k_r1": 10.0, "k_r2": 50.0}
