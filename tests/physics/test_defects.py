"""Per-cell stiffness factors (bipanto.physics.defects): identity, locality, derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.lattice import bipantographic
from bipanto.physics import NonlinearPinsSpec, PhysicsSpec
from bipanto.physics.defects import (
    DefectError,
    DefectModel,
    DefectSpec,
    all_factor_names,
    factor_name,
    parse_factor_name,
)

U = np.linspace(2.0, 16.0, 5)


def test_names_round_trip_and_reject_bad_input():
    n = factor_name("pin", "B1", 3, 4)
    assert n == "f_pin@B1[3,4]"
    assert parse_factor_name(n) == ("pin", "B1", 3, 4)
    with pytest.raises(DefectError, match="f_<family>"):
        parse_factor_name("f_hinge@B1[3,4]")
    with pytest.raises(DefectError, match="outside"):
        DefectSpec(factors=("f_bar@A1[9,0]",)).simulate(preset("A1"), PAPER_PARAMS, U)
    assert len(all_factor_names("A1", 9, 9)) == 243


def test_factor_one_is_the_base_model_exactly():
    exp = preset("A1")
    base = PhysicsSpec().simulate(exp, PAPER_PARAMS, U, sensitivities=True)
    names = tuple(all_factor_names("A1", 9, 9))
    res = DefectSpec(factors=names).simulate(exp, PAPER_PARAMS, U, sensitivities=True)
    np.testing.assert_array_equal(res.force, base.force)
    np.testing.assert_array_equal(res.positions, base.positions)
    for k in ("k_e", "k_r1", "k_r2"):
        np.testing.assert_allclose(res.force_sensitivity[k], base.force_sensitivity[k], rtol=1e-12)


def test_multipliers_are_local_and_vertex_bends_take_the_mean():
    net = bipantographic(3, 3)
    names = (factor_name("bar", "X", 1, 1), factor_name("bend", "X", 1, 1))
    m = DefectModel(net, {**PAPER_PARAMS, names[0]: 3.0, names[1]: 5.0}, factors=names)
    bars = m.multipliers("truss")
    # 16 bars per cell, stored cell by cell (row-major): cell (1, 1) is cell 4
    assert np.flatnonzero(bars != 1.0).tolist() == list(range(64, 80))
    assert np.all(bars[64:80] == 3.0)
    hinges = m.multipliers("rotation")
    fam = net.hinge_family
    assert np.all(hinges[fam == "pin"] == 1.0)
    cell = hinges[fam == "bend_cell"]
    assert np.flatnonzero(cell != 1.0).tolist() == [16, 17, 18, 19] and np.all(cell[16:20] == 5.0)
    # at each of the 4 (interior) corners of cell (1, 1) its two bars continue straight
    # into the diagonally opposite cell: 8 bending springs with the mean (5 + 1)/2
    vert = hinges[fam == "bend_vertex"]
    assert sorted(vert[vert != 1.0].tolist()) == [3.0] * 8


@pytest.mark.parametrize("family", ["bar", "pin", "bend"])
def test_sensitivities_match_finite_differences(family):
    exp = preset("B1")
    n = factor_name(family, "B1", 3, 5)
    spec = DefectSpec(factors=(n,))
    p = {**PAPER_PARAMS, n: 4.0}
    res = spec.simulate(exp, p, U, sensitivities=True)
    for k in ("k_e", "k_r1", n):
        h = 1e-3 * p[k]
        a = spec.simulate(exp, {**p, k: p[k] + h}, U)
        b = spec.simulate(exp, {**p, k: p[k] - h}, U)
        dF, dx = (a.force - b.force) / (2 * h), (a.positions - b.positions) / (2 * h)
        # central differences of converged paths: O(h²) plus solver tolerance / h
        np.testing.assert_allclose(
            res.force_sensitivity[k], dF, rtol=2e-5, atol=1e-6 * abs(dF).max()
        )
        np.testing.assert_allclose(res.position_sensitivity[k], dx, atol=2e-5 * abs(dx).max())


def test_defect_stiffens_its_specimen_only_and_composes_with_a_law():
    n = factor_name("pin", "A1", 4, 4)
    spec = DefectSpec(factors=(n,), base=NonlinearPinsSpec())
    p = {**PAPER_PARAMS, "c_r1": 0.5, n: 20.0}
    law = NonlinearPinsSpec().simulate(preset("A1"), p, U)
    fused = spec.simulate(preset("A1"), p, U, sensitivities=True)
    assert np.all(fused.force > law.force)  # fused pins carry more
    other = spec.simulate(preset("B1"), p, U)
    np.testing.assert_array_equal(
        other.force, NonlinearPinsSpec().simulate(preset("B1"), p, U).force
    )
    h = 1e-5
    a = spec.simulate(preset("A1"), {**p, "c_r1": 0.5 + h}, U)
    b = spec.simulate(preset("A1"), {**p, "c_r1": 0.5 - h}, U)
    dF = (a.force - b.force) / (2 * h)
    np.testing.assert_allclose(fused.force_sensitivity["c_r1"], dF, rtol=1e-5, atol=1e-4 * dF.max())


def test_specimen_wide_factor_is_the_family_stiffness_scaled():
    n = "f_pin@A1[*]"
    assert parse_factor_name(n) == ("pin", "A1", -1, -1) and factor_name("pin", "A1", -1, -1) == n
    p = {**PAPER_PARAMS, n: 1.5}
    res = DefectSpec(factors=(n,)).simulate(preset("A1"), p, U, sensitivities=True)
    ref = PhysicsSpec().simulate(
        preset("A1"), {**PAPER_PARAMS, "k_r1": 1.5 * PAPER_PARAMS["k_r1"]}, U, sensitivities=True
    )
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-12)
    # d/df (f k_r1) = k_r1 d/dk_r1
    dk = ref.force_sensitivity["k_r1"] * PAPER_PARAMS["k_r1"]
    np.testing.assert_allclose(res.force_sensitivity[n], dk, rtol=1e-9)
