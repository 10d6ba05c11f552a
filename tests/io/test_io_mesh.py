"""VTU and VTU-series export, read back with meshio and with VTK (pyvista)."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.io.atomic import OutputError
from bipanto.io.mesh import (
    MeshExportError,
    export_result,
    format_of,
    to_meshio,
    write_state,
)

meshio = pytest.importorskip("meshio")
pv = pytest.importorskip("pyvista")


def _expected(exp, res, k):
    from bipanto.io.fields import spring_fields

    return spring_fields(exp.network, res.positions[k], params=res.params)


def test_vtu_round_trip_meshio_and_vtk(small_path, tmp_path):
    exp, res = small_path
    net, k = exp.network, res.n_steps - 1
    f = write_state(tmp_path / "s.vtu", net, res.positions[k], params=res.params)
    assert f == [tmp_path / "s.vtu"]
    want = _expected(exp, res, k)
    m = meshio.read(f[0])
    assert m.points.shape == (net.n_nodes, 3)
    assert [c.type for c in m.cells] == ["line", "vertex"]
    np.testing.assert_array_equal(m.cells[0].data, net.bars)
    np.testing.assert_array_equal(m.cells[1].data[:, 0], net.hinges[:, 1])
    disp = m.point_data["displacement"]
    assert disp.shape == (net.n_nodes, 3)  # padded for ParaView's Warp By Vector
    np.testing.assert_allclose(disp[:, :2], res.positions[k] - net.X, atol=1e-12)
    np.testing.assert_allclose(disp[:, 2], 0.0)
    for name in ("stretch", "energy", "rotation", "family"):
        np.testing.assert_allclose(m.cell_data[name][0], want[name][0], equal_nan=True)
        np.testing.assert_allclose(m.cell_data[name][1], want[name][1], equal_nan=True)
    assert m.field_data["family_bar"].tolist() == [0, 1]
    assert m.field_data["param_k_e"][0] == pytest.approx(res.params["k_e"])

    g = pv.read(f[0])  # VTK's own XML reader
    assert g.n_points == net.n_nodes
    assert g.n_cells == len(net.bars) + len(net.hinges)
    n_b = len(net.bars)
    assert set(g.celltypes[:n_b]) == {3} and set(g.celltypes[n_b:]) == {1}  # VTK_LINE, VTK_VERTEX
    np.testing.assert_allclose(g.cell_data["stretch"][:n_b], want["stretch"][0])
    np.testing.assert_allclose(g.cell_data["energy"][n_b:], want["energy"][1])
    np.testing.assert_allclose(g.point_data["displacement"][:, :2], res.positions[k] - net.X)
    assert "family_pin" in g.field_data  # the legend survives (meshio alone drops it)
    warped = g.warp_by_vector("displacement")
    np.testing.assert_allclose(warped.points[:, :2], res.positions[k], atol=1e-12)


def test_reference_and_deformed_points(small_path):
    exp, res = small_path
    ref = to_meshio(exp.network)
    np.testing.assert_allclose(ref.points[:, :2], exp.network.X)
    np.testing.assert_allclose(ref.point_data["displacement"], 0.0)
    assert "energy" not in ref.cell_data  # no stiffness given
    d = to_meshio(exp.network, res.positions[-1], deformed=True, hinges=False)
    np.testing.assert_allclose(d.points[:, :2], res.positions[-1])
    assert [c.type for c in d.cells] == ["line"]
    row = ref.point_data["vertex_row"]
    assert row[exp.network.vertex(2, 3)] == 2 and row[exp.network.node_sets["centres"][0]] == -1


def test_pvd_series_round_trip(small_path, tmp_path):
    exp, res = small_path
    files = export_result(tmp_path, exp.network, res, "vtu", stem="run", reference=True)
    names = [f.name for f in files]
    assert names[:2] == ["run_0000.vtu", "run_0001.vtu"] and "run.pvd" in names
    assert "run_reference.vtu" in names
    reader = pv.PVDReader(str(tmp_path / "run.pvd"))
    assert reader.time_values == pytest.approx([0.0, *res.displacement])
    reader.set_active_time_value(float(res.displacement[-1]))
    g = reader.read()[0]
    np.testing.assert_allclose(
        g.point_data["displacement"][:, :2], res.positions[-1] - exp.network.X, atol=1e-12
    )
    # files are readable by others (atomic temporaries start as 0600)
    assert (tmp_path / "run_0001.vtu").stat().st_mode & 0o044


def test_formats_and_errors(small_path, tmp_path):
    exp, _ = small_path
    assert format_of("a/b.XDMF") == "xdmf" and format_of("x", "VTU") == "vtu"
    with pytest.raises(MeshExportError, match="cannot tell the mesh format"):
        write_state(tmp_path / "mesh.stl", exp.network)
    with pytest.raises(MeshExportError, match="unknown mesh format 'obj'"):
        write_state(tmp_path / "mesh.vtu", exp.network, fmt="obj")
    with pytest.raises(OutputError, match="does not exist"):
        write_state(tmp_path / "missing" / "mesh.vtu", exp.network)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError):
        write_state(tmp_path / "afile" / "mesh.vtu", exp.network)
    assert not list(tmp_path.glob("*.tmp*"))
