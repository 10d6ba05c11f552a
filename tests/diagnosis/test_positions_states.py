"""Node-wise position residuals and unphysical-state flags.

References: ``docs/model.rst`` — without contact A1 bars pass through
each other after the gap closes (≈ 0.04 mm at 37.5 mm); our crossing scan
finds the first crossing pairs between 30 and 32.5 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset, simulate
from bipanto.diagnosis import cell_index, flag_states, position_residuals
from bipanto.physics import SelfContactSpec


@pytest.fixture(scope="module")
def a1():
    exp = preset("A1")
    u = np.array([10.0, 25.0, 30.0, 32.5, 37.5])
    return exp, simulate(exp, PAPER_PARAMS, u)


def test_cell_index_counts():
    net = preset("B1").network  # 7 rows × 11 columns
    row, col = cell_index(net)
    assert row.max() == 6 and col.max() == 10
    # 9 own nodes per cell; shared vertices go to the upper / right cell
    counts = np.bincount(row * 11 + col, minlength=77)
    assert counts.min() >= 9 + 1 and counts.sum() == net.n_nodes


def test_position_residuals_find_the_perturbed_region(a1):
    exp, res = a1
    net = exp.network
    row, col = cell_index(net)
    meas = res.positions.copy()
    rng = np.random.default_rng(0)
    meas += rng.normal(0, 0.01, meas.shape)
    sel = (row == 6) & (col == 2)
    meas[:, sel, 1] += 0.3  # a bulge the model misses in cell (6, 2)
    meas[0, :5] = np.nan  # nodes lost by DIC in the first image
    pm = position_residuals(net, meas, res.positions, res.displacement, "A1", sigma=0.01)
    assert pm.worst_rows[0] == 6 and pm.worst_cols[0] == 2
    assert set(pm.worst_nodes.tolist()) <= set(np.flatnonzero(sel).tolist())
    assert pm.record.p_value < 1e-6 and pm.record.from_mm == 10.0
    clean = position_residuals(
        net, res.positions + rng.normal(0, 0.01, meas.shape), res.positions, sigma=0.01
    )
    assert clean.record.p_value > 1e-3


def test_flags_crossing_and_near_contact_in_a1(a1):
    exp, res = a1
    flags = {f.kind: f for f in flag_states(exp.network, res, gap_tol=1.0)}
    assert set(flags) == {"near_contact", "crossing"}
    assert flags["near_contact"].from_mm == 25.0  # gap ≈ 0.9 mm < 1 mm (spec)
    assert flags["crossing"].from_mm == 32.5 and flags["crossing"].elements.shape[1] == 2


def test_contact_model_has_no_crossing_flag():
    exp = preset("A1")
    spec = SelfContactSpec()
    res = spec.simulate(exp, {**PAPER_PARAMS, "k_c": 10.0}, np.array([30.0, 37.5]))
    kinds = {f.kind for f in flag_states(exp.network, res, contact=spec.settings)}
    assert "crossing" not in kinds


def test_strain_and_rotation_flags(a1):
    exp, res = a1
    net = exp.network
    pos = res.positions.copy()
    # stretch one bar by 30 % in the last two states: move its free end node outward
    b = 40
    a, c = net.bars[b]
    pos[3:, c] = pos[3:, a] + 1.3 * (pos[3:, c] - pos[3:, a])
    fake = type(res)(**{**res.__dict__, "positions": pos})
    flags = {f.kind: f for f in flag_states(net, fake, gap_tol=0.0)}
    assert flags["strain"].from_mm == 32.5 and b in flags["strain"].elements
    assert flags["strain"].value > 0.29
    # fold a pin back on itself: put its third node onto the first
    h = 0
    p, s, q = net.hinges[h]
    pos2 = res.positions.copy()
    pos2[-1, q] = pos2[-1, s] + 0.999 * (pos2[-1, p] - pos2[-1, s])
    pos2[-1, q] += 1e-3 * np.array([1.0, 0.0])
    fake2 = type(res)(**{**res.__dict__, "positions": pos2})
    rot = [f for f in flag_states(net, fake2, gap_tol=0.0) if f.kind == "rotation"]
    assert rot and rot[0].from_mm == 37.5 and h in rot[0].elements
