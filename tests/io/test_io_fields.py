"""Per-spring fields: stretch, strain, rotation, energy; checked against the model."""

from __future__ import annotations

import numpy as np
import pytest

import bipanto
from bipanto.io.fields import FieldError, bar_field, family_codes, spring_energies, spring_fields
from bipanto.lattice import chain


def test_reference_state_is_unstretched_and_energy_free(small_path):
    exp, res = small_path
    f = spring_fields(exp.network, params=res.params)
    b_stretch, h_stretch = f["stretch"]
    np.testing.assert_allclose(b_stretch, 1.0, atol=1e-12)
    assert np.all(np.isnan(h_stretch))
    np.testing.assert_allclose(f["rotation"][1], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.concatenate(f["energy"]), 0.0, atol=1e-20)


def test_energies_sum_to_the_path_energy(small_path):
    exp, res = small_path
    for k in range(res.n_steps):
        eb, eh = spring_energies(exp.network, res.positions[k], res.params)
        assert np.all(np.isfinite(eb)) and np.all(np.isfinite(eh))
        assert eb.sum() + eh.sum() == pytest.approx(res.energy[k], rel=1e-10)


def test_hand_checked_chain():
    net = chain(2, length=2.0)
    x = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])  # first bar stretched 1.5x, right turn
    f = spring_fields(net, x, gap=np.array([0.5, 0.25]))
    np.testing.assert_allclose(f["stretch"][0], [1.5, 0.5])
    np.testing.assert_allclose(f["strain"][0], [0.5, -0.5])
    np.testing.assert_allclose(f["rotation"][1], [np.pi / 2])  # counter-clockwise turn at node 1
    # 1/2 k_e (l - l0)^2 = 1/2 * 2 * 1^2 per bar; 1/2 k (pi/2)^2 at the hinge
    model = bipanto.SpringModel(
        net, {"k_e": 2.0, "k_r2": 1.0}, family_parameters={"bar": "k_e", "bend": "k_r2"}
    )
    eb, eh = spring_energies(net, x, model=model)
    np.testing.assert_allclose(eb, [1.0, 1.0])
    np.testing.assert_allclose(eh, [0.5 * (np.pi / 2) ** 2])
    np.testing.assert_allclose(f["gap"][0], [0.5, 0.25])
    assert family_codes(net) == {"bar": 0, "bend": 1}


def test_bad_shapes_and_unknown_fields_raise():
    net = chain(3)
    with pytest.raises(FieldError, match="positions must have shape"):
        spring_fields(net, np.zeros((2, 2)))
    with pytest.raises(FieldError, match="one value per bar"):
        spring_fields(net, gap=np.zeros(5))
    with pytest.raises(FieldError, match="params"):
        bar_field(net, None, "energy")
    with pytest.raises(FieldError, match="lives on hinges"):
        bar_field(net, None, "rotation")
    with pytest.raises(FieldError, match="unknown or unavailable"):
        bar_field(net, None, "nonsense")
