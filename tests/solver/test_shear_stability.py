"""A sheared bi-pantographic sheet that loses stability: A2 with slender fibres.

Why this case. At the paper's stiffnesses the sheared sheet (A2, 9×9 cells, reinforced)
stays stable to 150 mm and beyond (no negative eigenvalue of the reduced tangent on the
path; checked below to 100 mm). Shear stretches one fibre family and compresses the
other; the compressed fibres are held straight only by the fibre-bending springs
``k_r2`` at the pins, as an Euler column of springs is held by its rotational springs
(critical load ∝ k_r/ℓ; the closed form is checked in ``test_analytic.py``). With fibres
much more slender than the paper's (``k_r2`` = 0.5 and 2 N·mm/rad instead of 22.1) the
compressed family buckles in plane while the force still rises: a bifurcation, not a
limit point.

What is checked, and why it must hold:

* Sylvester's law of inertia: the negative-pivot count of the factorisation is the
  number of negative eigenvalues, so stability is lost where it goes 0 → 1 and only
  there; the located eigenvalue is zero to round-off and its mode is orthogonal to the
  load vector ``r_u`` (a bifurcation; at a limit point it is not).
* The located point is a property of the equilibrium path: two arc-length step sizes
  give the same load to the location tolerance.
* The mode is the buckling of the compressed fibres: their ends move sideways relative
  to each other (transverse to the bar) far more than along it.
* Stiffer fibre bending delays the loss of stability (``k_r2`` = 2 bifurcates later than
  0.5), and the paper's sheet does not lose it on the same stroke.
"""

from __future__ import annotations

import numpy as np
import pytest

import bipanto
from bipanto.experiments import preset
from bipanto.solver import ArcLengthOptions, NewtonOptions

#: solved well below the location tolerance compared here
TIGHT = NewtonOptions(rtol=1e-11, atol=1e-11)
SLENDER = 0.5  # N·mm/rad: fibre bending 44× softer than the paper's 22.10


@pytest.fixture(scope="module")
def sheet():
    return preset("A2")


def _path(exp, k_r2: float, u_end: float, ds: float):
    p = {**bipanto.PAPER_PARAMS, "k_r2": k_r2}
    opt = ArcLengthOptions(ds=ds, max_steps=300)
    return bipanto.simulate(exp, p, [u_end], TIGHT, control="arc-length", arc_length=opt)


def _bifurcations(r):
    return [c for c in r.critical_points if c.kind == "bifurcation"]


@pytest.fixture(scope="module")
def paths(sheet):
    return _path(sheet, SLENDER, 45.0, 1.0), _path(sheet, SLENDER, 45.0, 0.7)


def test_sheared_sheet_with_slender_fibres_bifurcates_under_rising_force(paths):
    r, _ = paths
    assert r.complete and r.displacement[-1] == pytest.approx(45.0)
    (c,) = _bifurcations(r)
    assert 38.0 < c.displacement < 44.0
    assert (c.negative_before, c.negative_after) == (0, 1)
    # stable before the located load, one negative eigenvalue after it, nowhere else
    np.testing.assert_array_equal(r.negative_eigenvalues, (r.displacement > c.displacement) * 1)
    # singular tangent (entries O(10-100 N/mm)); mode orthogonal to the load vector
    assert abs(c.eigenvalue) < 1e-7
    assert c.load_alignment < 1e-6
    # no limit point or force extremum on the way: the force still rises through it
    assert [p.kind for p in r.critical_points] == ["bifurcation"]
    i = c.step
    assert (r.force[i + 1] - r.force[i]) / (r.displacement[i + 1] - r.displacement[i]) > 0


def test_the_mode_buckles_the_compressed_fibres_sideways(sheet, paths):
    (c,) = _bifurcations(paths[0])
    net = sheet.network
    a, b = net.bars[:, 0], net.bars[:, 1]
    x = c.positions
    d = x[b] - x[a]
    length = np.linalg.norm(d, axis=1)
    strain = length / np.linalg.norm(net.X[b] - net.X[a], axis=1) - 1.0
    compressed = strain < -1e-3
    assert compressed.sum() > 100  # a whole fibre family is in compression
    t = d / length[:, None]
    rel = c.mode[b] - c.mode[a]
    axial = np.abs(np.sum(rel * t, axis=1))
    transverse = np.abs(rel[:, 0] * t[:, 1] - rel[:, 1] * t[:, 0])
    assert transverse[compressed].mean() > 20.0 * axial[compressed].mean()


def test_located_load_does_not_depend_on_the_step_length(paths):
    (a,), (b,) = (_bifurcations(r) for r in paths)
    assert a.step != b.step or a.arc_length != b.arc_length
    assert a.displacement == pytest.approx(b.displacement, rel=1e-6)
    assert a.force == pytest.approx(b.force, rel=1e-6)


def test_stiffer_fibre_bending_delays_the_loss_of_stability(sheet, paths):
    (slender,) = _bifurcations(paths[0])
    r = _path(sheet, 4.0 * SLENDER, 70.0, 1.0)
    (stiffer,) = _bifurcations(r)
    assert (stiffer.negative_before, stiffer.negative_after) == (0, 1)
    assert stiffer.displacement > slender.displacement + 10.0
    assert stiffer.force > slender.force
    paper = _path(sheet, bipanto.PAPER_PARAMS["k_r2"], 100.0, 2.0)
    assert paper.complete and not np.any(paper.negative_eigenvalues)
    assert paper.critical_points == []
