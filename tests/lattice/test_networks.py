"""SpringNetwork validation and the small generators (chain, plain pantographic sheet).

The expected counts and angles are derived by hand from the generators' documented
geometry (docstrings of ``bipanto.lattice.pantographic``), not read from the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto import SpringModel, SpringNetwork
from bipanto.lattice import NetworkError, chain, pantographic


def _two_bars(**kw) -> dict:
    base = dict(
        X=[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
        bars=[[0, 1], [1, 2]],
        hinges=[[0, 1, 2]],
        bar_family=["bar", "bar"],
        hinge_family=["bend"],
    )
    base.update(kw)
    return base


def test_rest_values_derived_from_reference():
    """Without explicit l0 / phi0 the network is stress-free: rest = reference values."""
    net = SpringNetwork(**_two_bars())
    np.testing.assert_allclose(net.l0, [1.0, 1.0])
    # (0,0) → (1,0) → (1,1) turns left by 90°: +π/2 (spec's counter-clockwise sign)
    np.testing.assert_allclose(net.phi0, [math.pi / 2])
    assert net.n_nodes == 3 and net.n_dof == 6
    np.testing.assert_array_equal(net.q0, [0, 0, 1, 0, 1, 1])


def test_explicit_rest_values_override():
    """Given l0 / phi0 define a pre-stressed network (non-zero reference energy)."""
    net = SpringNetwork(**_two_bars(l0=[0.5, 1.0], phi0=[0.0]))
    model = SpringModel(
        net, {"k_e": 2.0, "k_r": 3.0}, family_parameters={"bar": "k_e", "bend": "k_r"}
    )
    # ½·2·0.5² + ½·3·(π/2)²
    assert model.energy(net.q0) == pytest.approx(0.25 + 1.5 * (math.pi / 2) ** 2, rel=1e-13)


def test_families_and_counts():
    net = SpringNetwork(**_two_bars(bar_family=["a", "b"], hinge_family=["a"]))
    assert net.families() == ["a", "b"]
    assert net.count("a") == 2 and net.count("b") == 1 and net.count("zzz") == 0


def test_node_sets_and_lookup():
    net = SpringNetwork(**_two_bars(node_sets={"ends": [0, 2]}))
    np.testing.assert_array_equal(net.nodes("ends"), [0, 2])
    np.testing.assert_array_equal(net.nodes([1]), [1])
    with pytest.raises(KeyError, match="'tip'.*known sets: ends"):
        net.nodes("tip")
    with pytest.raises(NetworkError, match="outside"):
        net.nodes([3])
    net2 = net.with_node_sets(tip=[2])
    np.testing.assert_array_equal(net2.nodes("tip"), [2])
    assert "tip" not in net.node_sets  # the original is unchanged
    with pytest.raises(NetworkError, match="vertex map"):
        net.vertex(0, 0)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"X": [[0.0, 0.0, 0.0]]}, r"shape \(n_nodes, 2\)"),
        ({"X": [[0.0, 0.0], [np.nan, 0.0], [1.0, 1.0]]}, "NaN or inf"),
        ({"bars": [[0, 3], [1, 2]]}, "bars reference node ids"),
        ({"hinges": [[0, 1, -1]]}, "hinges reference node ids"),
        ({"bars": [[0, 1], [1, 1]]}, "zero length"),
        ({"bar_family": ["bar"]}, "bar_family"),
        ({"hinge_family": []}, "hinge_family"),
        ({"l0": [1.0]}, "l0"),
        ({"phi0": [0.0, 0.0]}, "phi0"),
        ({"node_sets": {"s": [5]}}, "node set 's'"),
        ({"bar_layer": [0]}, "bar_layer"),
    ],
)
def test_network_validation(kw, match):
    """Inconsistent networks raise NetworkError (a ValueError) saying what is wrong."""
    with pytest.raises(NetworkError, match=match):
        SpringNetwork(**_two_bars(**kw))


@pytest.mark.parametrize("n", [1, 2, 5])
def test_chain(n):
    """chain(n): n bars of the given length, a bend hinge (rest 0) at each interior node."""
    L, ang = 2.5, 0.3
    net = chain(n, length=L, angle=ang)
    assert net.n_nodes == n + 1
    assert net.count("bar") == n and net.count("bend") == n - 1
    np.testing.assert_allclose(net.l0, L)
    np.testing.assert_allclose(net.phi0, 0.0, atol=1e-14)
    np.testing.assert_allclose(net.X[-1], n * L * np.array([math.cos(ang), math.sin(ang)]))
    np.testing.assert_array_equal(net.nodes("first"), [0])
    np.testing.assert_array_equal(net.nodes("last"), [n])
    with pytest.raises(NetworkError, match="n must be"):
        chain(0)


@pytest.mark.parametrize("rows, cols", [(1, 1), (1, 2), (2, 1), (2, 3), (4, 2)])
def test_pantographic_sheet(rows, cols):
    """Plain pantographic sheet: counts, ±45° fibres, stress-free reference.

    Grid of (rows+1)(cols+1) pivots; bars along each fibre: (rows+1)·cols +
    rows·(cols+1); bends at interior fibre nodes: (rows+1)(cols-1) + (rows-1)(cols+1);
    one pin per node with a neighbour along both fibres, (i-1, j) and (i, j+1)
    (generator comment): rows·cols, with rest angle +π/2 (fibre at -45° then +45°:
    a left turn by a right angle).
    """
    s = 1.7
    net = pantographic(rows, cols, spacing=s)
    assert net.n_nodes == (rows + 1) * (cols + 1)
    assert net.count("bar") == (rows + 1) * cols + rows * (cols + 1)
    assert net.count("bend") == (rows + 1) * (cols - 1) + (rows - 1) * (cols + 1)
    assert net.count("pin") == rows * cols
    np.testing.assert_allclose(net.l0, s)
    d = net.X[net.bars[:, 1]] - net.X[net.bars[:, 0]]
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    assert set(np.round(ang, 9)) <= {45.0, -45.0}
    np.testing.assert_allclose(net.phi0[net.hinge_family == "pin"], math.pi / 2)
    np.testing.assert_allclose(net.phi0[net.hinge_family == "bend"], 0.0, atol=1e-14)
    model = SpringModel(
        net,
        {"k_e": 1.0, "k_b": 1.0, "k_p": 1.0},
        family_parameters={"bar": "k_e", "bend": "k_b", "pin": "k_p"},
    )
    E, f, _ = model.evaluate(net.q0, order=1)
    assert abs(E) < 1e-20 and np.abs(f).max() < 1e-12
    assert net.bar_layer is not None and net.bar_layer.shape == (len(net.bars),)
    # the layer separates the two fibre directions
    for layer in (0, 1):
        assert np.ptp(ang[net.bar_layer == layer]) < 1e-9
