"""A bi-pantographic sheet that loses stability: bias compression of a narrow 9×3-cell sheet.

Why this case. Sheared sheets stayed stable in every variant tried (A2 to 200 mm,
strips of 15×3, 11×5 and 9×3 cells to 150 mm: no negative tangent eigenvalue on the
path). Compressed, the pantographic mechanism closes until the fibres carry the load
axially, and the sheet buckles in plane — the case the issue names "fibres in
compression". The 9×3-cell sheet (paper stiffnesses and cell size, 51 mm wide, the
clamps' gap closed by ``u < 0``) reaches its largest compressive force near
u = -22 mm and bifurcates at u ≈ -27.5 mm.

What is checked, and why it must hold:

* Sheet and clamps are mirror-symmetric about the vertical mid-line (left clamp fixed,
  right clamp moved: mirrored, the same up to a rigid translation), so the
  fundamental path is symmetric, the reduced tangent commutes with the mirror and its
  eigenvectors are symmetric or antisymmetric. A *bifurcation* is a zero eigenvalue
  whose vector is orthogonal to the load vector ``r_u``; an antisymmetric mode is,
  as ``r_u`` is symmetric (Thompson & Hunt, *A General Theory of Elastic Stability*,
  1973, ch. 2: symmetric point of bifurcation). The test requires the located point's
  mode to be antisymmetric, its load alignment to vanish and the path to be
  mirror-symmetric up to it.
* Sylvester's law of inertia: the negative-pivot count of the LDLᵀ factorisation is
  the number of negative eigenvalues, so stability is lost where it goes 0 → 1, and
  only there; the located eigenvalue must be zero to the tangent's round-off.
* The critical point is a property of the equilibrium path, not of the continuation:
  located from two different arc-length step sizes it must agree to the location
  tolerance.
* Branch switching along the mode leaves the symmetric path. The branch it finds is
  unstable and runs back in |u| (one negative eigenvalue), to a limit point where it
  restabilises (1 → 0): an unstable-symmetric (subcritical) bifurcation in Thompson &
  Hunt's classification, i.e. under the clamps' displacement the sheet snaps to the
  buckled branch, whose force is a fraction of the fundamental one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

import bipanto
from bipanto.experiments import build
from bipanto.solver import ArcLengthOptions, NewtonOptions

#: solved well below the location tolerance compared here
TIGHT = NewtonOptions(rtol=1e-11, atol=1e-11)
U_END = -30.0  # mm: past the first bifurcation (≈ -27.5), before the second (≈ -30.2)


@pytest.fixture(scope="module")
def sheet():
    return build("C", "extension", 9, 3)


def _mirror(X: np.ndarray) -> np.ndarray:
    """Node permutation of the mirror x ↦ 2 x_c - x about the sheet's vertical mid-line."""
    c = X.mean(axis=0)
    d, perm = cKDTree(X).query((X - c) * np.array([-1.0, 1.0]) + c)
    assert d.max() < 1e-9 and len(set(perm.tolist())) == len(perm)
    return perm


def _path(exp, ds: float, switch: bool = False, u_end: float = U_END):
    opt = ArcLengthOptions(ds=ds, max_steps=200, switch_branch=switch)
    return bipanto.simulate(
        exp, bipanto.PAPER_PARAMS, [u_end], TIGHT, control="arc-length", arc_length=opt
    )


@pytest.fixture(scope="module")
def paths(sheet):
    return _path(sheet, 2.0), _path(sheet, 1.3)


def _first_bifurcation(r):
    bif = [c for c in r.critical_points if c.kind == "bifurcation"]
    assert len(bif) == 1, [c.kind for c in r.critical_points]
    return bif[0]


def test_compressed_sheet_loses_stability_at_a_symmetry_breaking_bifurcation(sheet, paths):
    r, _ = paths
    assert r.complete and r.displacement[-1] == pytest.approx(U_END)
    c = _first_bifurcation(r)
    assert -29.0 < c.displacement < -26.0
    assert (c.negative_before, c.negative_after) == (0, 1)
    # stable before the located load, one negative eigenvalue after it, nowhere else
    np.testing.assert_array_equal(r.negative_eigenvalues, (r.displacement < c.displacement) * 1)
    # the located tangent is singular: its smallest eigenvalue (N/mm) is round-off of
    # a tangent whose entries are O(10-100 N/mm)
    assert abs(c.eigenvalue) < 1e-7
    # the force peaked before: a compressive maximum that is not a loss of stability
    # under displacement control
    peak = [p for p in r.critical_points if p.kind.startswith("force")]
    assert len(peak) == 1 and peak[0].displacement > c.displacement
    assert peak[0].negative_before == peak[0].negative_after == 0
    assert abs(peak[0].force) > abs(c.force)
    # symmetric path, antisymmetric mode, orthogonal to the load vector
    perm = _mirror(sheet.network.X)
    M = np.array([-1.0, 1.0])
    before = r.displacement > c.displacement
    for x in r.positions[before]:
        xc = x.mean(axis=0)
        np.testing.assert_allclose((x[perm] - xc) * M + xc, x, atol=1e-9)
    phi = c.mode
    assert np.abs(phi).max() == pytest.approx(1.0)
    np.testing.assert_allclose(phi[perm] * M, -phi, atol=1e-6)
    assert c.load_alignment < 1e-6


def test_located_load_does_not_depend_on_the_step_length(paths):
    a, b = (_first_bifurcation(r) for r in paths)
    # different steps bracket the point differently; both locate it to the tolerance
    assert a.step != b.step or a.arc_length != b.arc_length
    assert a.displacement == pytest.approx(b.displacement, rel=1e-6)
    assert a.force == pytest.approx(b.force, rel=1e-6)


def test_buckling_mode_is_exported(sheet, paths, tmp_path):
    meshio = pytest.importorskip("meshio")
    from bipanto.solver.stability import export_mode

    c = _first_bifurcation(paths[0])
    (vtu,) = export_mode(tmp_path / "mode.vtu", sheet.network, c, scale=3.0)
    m = meshio.read(vtu)
    # the state at the critical point (reference points + displacement) and its mode
    np.testing.assert_allclose(m.points[:, :2] + m.point_data["displacement"][:, :2], c.positions)
    np.testing.assert_allclose(m.point_data["mode"][:, :2], 3.0 * c.mode)


def test_branch_switching_follows_the_buckled_branch(sheet, paths):
    fundamental = _first_bifurcation(paths[0])
    b = _path(sheet, 2.0, switch=True)
    assert b.complete and b.displacement[-1] == pytest.approx(U_END)
    c = _first_bifurcation(b)
    assert c.displacement == pytest.approx(fundamental.displacement, rel=1e-6)
    after = b.arc_length > c.arc_length + 1e-9
    assert after.sum() >= 5
    # the branch leaves the mirror-symmetric path
    perm = _mirror(sheet.network.X)
    M = np.array([-1.0, 1.0])
    x = b.positions[-1]
    xc = x.mean(axis=0)
    assert np.abs((x[perm] - xc) * M + xc - x).max() > 1.0  # mm
    # unstable and running back in |u| at first, then a limit point restabilises it
    u, neg = b.displacement[after], b.negative_eigenvalues[after]
    assert neg[0] == 1 and u[1] > u[0]
    limits = [p for p in b.critical_points if p.kind == "limit point"]
    assert len(limits) == 1
    lp = limits[0]
    assert (lp.negative_before, lp.negative_after) == (1, 0)
    assert c.displacement < lp.displacement < 0
    np.testing.assert_array_equal(neg, (b.arc_length[after] < lp.arc_length) * 1)
    # past the snap the buckled sheet carries a fraction of the fundamental force
    assert abs(b.force[-1]) < 0.25 * abs(paths[0].force[-1])
