"""DIC exports (genuine excerpts and rebuilt layouts), registration and frame timing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bipanto.experiments import build
from bipanto.importers import ImportFormatError, match_frames, read_dic, register
from bipanto.importers.tracks import Tracks

from . import fixtures as fx

LAB = Path(__file__).resolve().parents[1] / "data" / "lab"


def test_genuine_dice_point_tracking_file():
    t = read_dic(LAB / "dice_mechanism")
    assert t.layout == "DICe" and t.unit == "px" and t.y_down
    assert t.n_points == 1 and t.frames[0] == 4837 and t.frames.size == 94
    # first rows: FRAME 4837 at (319, 278) + (0, 0); 4838 displaced by (-3.7025e-3, 5.3465e-4)
    assert t.reference[0].tolist() == [319.0, 278.0]
    assert np.allclose(t.xy[1, 0], [319.0 - 3.7025e-03, 278.0 + 5.3465e-04])


def test_genuine_dice_subset_file():
    t = read_dic(LAB / "dice_challenge" / "DICe_solution_01.txt")
    assert t.n_points == 31 and t.frames.tolist() == [1]  # frame number from the file
    # first row 6.1000E+01,9.7100E+02,-4.8353E-02,-4.1987E-01
    assert np.allclose(t.xy[0, 0], [61.0 - 4.8353e-02, 971.0 - 4.1987e-01])


def test_genuine_vic3d_invalid_rows():
    t = read_dic(LAB / "vic3d" / "def_final_vic3d.csv")
    assert t.unit == "mm" and not t.y_down
    assert t.n_points == 15
    rows = (LAB / "vic3d" / "def_final_vic3d.csv").read_text().splitlines()[1:]
    invalid = [r.split(",")[19] == "-1" for r in rows]  # the sigma column
    assert t.lost()[0].tolist() == invalid and sum(invalid) >= 3  # all-zero rows
    assert not np.isfinite(t.reference[np.array(invalid)]).any()


def test_genuine_aramis_stage_table():
    t = read_dic(LAB / "aramis")
    assert t.layout.startswith("GOM/ZEISS ARAMIS") and t.frames.tolist() == [52]
    assert t.force.tolist() == [14985.6119156] and t.time.tolist() == [98166.9076195]
    assert np.allclose(t.xy[0, 0], [-80.0564567626 + 0.003655774286017,
                                    84.9779203814 + 0.059203740209341])  # fmt: skip


@pytest.mark.parametrize("current", [False, True])
def test_gom_point_table_reference_or_current(tmp_path, current):
    data, ref, disp = fx.gom_point_table(current)
    (tmp_path / "points.csv").write_bytes(data)
    t = read_dic(tmp_path / "points.csv")
    assert np.allclose(t.reference, ref)
    assert np.allclose(t.xy, ref + disp)


def _camera(X, s=0.08, deg=-7.0, origin=(900.0, 1200.0)):
    a = math.radians(deg)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    Y = X @ R.T / s
    return np.column_stack([origin[0] + Y[:, 0], origin[1] - Y[:, 1]])


def _tracks(ref_mm, frames_mm, **kw):
    ref = _camera(ref_mm, **kw)
    xy = np.array([_camera(F, **kw) for F in frames_mm])
    ids = tuple(range(len(ref)))
    return Tracks("test", "px", True, ids, ref, np.arange(len(frames_mm)), xy)


def _net(rows=7, cols=11):
    return build("x", "extension", rows, cols).network


def test_register_recovers_similarity_and_orientation():
    net = _net()
    V = net.X[net.vertex_ids.ravel()]
    stretch = V + np.column_stack([0.05 * V[:, 0], 0 * V[:, 0]])  # right side moves +x
    reg = register(_tracks(V, [V, stretch]), net)
    assert reg.scale == pytest.approx(0.08, rel=1e-9)
    assert reg.rotation_deg == pytest.approx(7.0, abs=1e-7)
    assert reg.mirror
    assert np.allclose(reg.apply(_camera(V)), V, atol=1e-8)
    assert reg.matched == V.shape[0] and reg.rms < 1e-8
    assert not reg.missing and not reg.ambiguous


def test_register_square_specimen_orientation_from_motion():
    net = _net(9, 9)
    V = net.X[net.vertex_ids.ravel()]
    # camera turned by 90 + 2 degrees: four candidates fit the square, the motion picks one
    moved = V + np.column_stack([0.04 * V[:, 0], 0 * V[:, 0]])
    reg = register(_tracks(V, [V, moved], deg=92.0), net)
    assert np.allclose(reg.apply(_camera(V, deg=92.0)), V, atol=1e-7)
    with pytest.raises(ImportFormatError, match="--rotation"):
        register(_tracks(V, [V], deg=92.0), net)  # no deformed frame: name the option
    reg = register(_tracks(V, [V], deg=92.0), net, rotation=-92.0)
    assert np.allclose(reg.apply(_camera(V, deg=92.0)), V, atol=1e-7)


def test_register_names_missing_and_ambiguous_vertices():
    net = _net()
    V = net.X[net.vertex_ids.ravel()]
    n1, m1 = net.vertex_ids.shape
    pts = np.vstack([np.delete(V, [3, 40], axis=0), V[10] + [0.5, 0.3]])  # 3, 40 gone; 10 twice
    reg = register(_tracks(pts, [pts, pts * [1.03, 1]]), net, tolerance=1.0)
    assert set(reg.missing) == {(3 // m1, 3 % m1), (40 // m1, 40 % m1)}
    assert reg.ambiguous == ((10 // m1, 10 % m1),)
    assert "missing vertices" in reg.report() and "ambiguous" in reg.report()


def test_register_residual_above_tolerance_names_scale(tmp_path):
    net = _net()
    V = net.X[net.vertex_ids.ravel()]
    t = _tracks(V, [V, V * [1.05, 1]])
    with pytest.raises(ImportFormatError, match="--scale"):
        register(t, net, scale=0.079)  # a wrong calibration by 1.3 %


def test_match_frames_estimates_offset():
    tm = np.arange(0, 100, 0.01)
    um = np.clip(0.2 * (tm - 4.0), 0, None)
    ft = np.arange(0, 90, 2.0)
    true = 3.3
    dic_u = np.clip(0.2 * (ft + true - 4.0), 0, None) + np.random.default_rng(1).normal(
        0, 0.005, ft.size
    )
    m = match_frames(ft, tm, um, dic_u=dic_u)
    assert m.estimated and m.offset == pytest.approx(true, abs=0.05)
    assert m.matched.all()


def test_match_frames_outside_record_warns_then_fails():
    tm = np.linspace(0, 50, 5001)
    um = 0.1 * tm
    ft = np.arange(0, 60, 2.0)
    from bipanto.importers import ImportFormatWarning

    with pytest.warns(ImportFormatWarning, match="--time-offset"):
        m = match_frames(ft, tm, um, offset=0.0)
    assert (~m.matched).sum() == 4  # frames at 52, 54, 56, 58 s
    with pytest.raises(ImportFormatError, match="--time-offset"):
        match_frames(ft, tm, um, offset=500.0)


@pytest.mark.parametrize("kind", ["shear", "point"])
def test_register_orientation_from_shear_and_point_motion(kind):
    net = build("x", kind, 9, 9).network
    V = net.X[net.vertex_ids.ravel()]
    xi, eta = (V / V.max(0)).T
    lift = xi if kind == "shear" else xi * eta  # driven side / corner moves up
    moved = V + np.column_stack([0 * xi, 3.0 * lift])
    reg = register(_tracks(V, [V, moved], deg=183.0), net, kind=kind)
    assert np.allclose(reg.apply(_camera(V, deg=183.0)), V, atol=1e-7)
