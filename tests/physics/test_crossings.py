"""Crossing detection and minimum gaps (``bipanto.diagnosis.crossings``).

Reference numbers: ``docs/model.rst`` ("Stress-free reference state"):
without contact, A1 extension at the paper values (k_e = 15.03, k_r1 = 14.53,
k_r2 = 22.10) closes bars of the two families to a gap of about 0.9 mm at
25 mm and 0.04 mm at 37.5 mm, and then they pass through each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringNetwork, preset, simulate
from bipanto.physics import ContactSettings
from bipanto.physics.crossings import crossings


def _net(X, bars, layer=None):
    return SpringNetwork(
        X=np.asarray(X, float),
        bars=bars,
        hinges=np.zeros((0, 3), int),
        bar_family=["bar"] * len(bars),
        hinge_family=[],
        bar_layer=layer,
    )


def test_hand_made_crossing():
    # bars 0 and 1 form an X; bar 2 is parallel to bar 0, 0.3 mm away; bar 3 shares node 0
    X = [[0, 0], [4, 4], [0, 4], [4, 0], [0.3, -0.3 * 1], [4.3, 3.7], [-3, 1]]
    net = _net(X, [[0, 1], [2, 3], [4, 5], [0, 6]], layer=[0, 1, 0, 1])
    rep = crossings(net, net.X)
    assert rep.n_crossing == 2  # 0×1 and 2×1
    assert sorted(map(tuple, rep.pairs.tolist())) == [(0, 1), (1, 2)]
    np.testing.assert_allclose(rep.min_gap, 0.3 * np.sqrt(2.0), rtol=1e-12)
    assert tuple(rep.min_gap_pair) == (0, 2)
    # only same-layer pairs may touch: the X (layers 0, 1) no longer counts
    same = crossings(net, net.X, ContactSettings(touch="same_layer"))
    assert same.n_crossing == 0 and tuple(same.min_gap_pair) == (0, 2)


def test_untouched_sheet_has_no_crossing():
    exp = preset("A1")
    rep = crossings(exp.network, exp.network.X)
    assert rep.n_crossing == 0 and rep.min_gap > 3.0


@pytest.fixture(scope="module")
def a1_path():
    u = np.array([12.5, 25.0, 30.0, 37.5])
    return preset("A1"), simulate("A1", PAPER_PARAMS, u)


def test_a1_gap_closure_matches_spec(a1_path):
    exp, res = a1_path
    reps = [crossings(exp.network, x) for x in res.positions]
    assert abs(reps[1].min_gap - 0.9) < 0.05  # spec: ≈ 0.9 mm at 25 mm
    assert reps[1].n_crossing == 0
    assert abs(reps[3].min_gap - 0.04) < 0.02  # spec: ≈ 0.04 mm at 37.5 mm
    assert reps[3].n_crossing > 0  # ... and then bars pass through each other
    # the closing pair is of different fibre direction classes
    i, j = reps[1].min_gap_pair
    assert exp.network.bar_layer[i] != exp.network.bar_layer[j]
