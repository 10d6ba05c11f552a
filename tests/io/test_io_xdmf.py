"""XDMF time series: .h5 beside the .xdmf, read back with meshio and with VTK."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bipanto.io.mesh import MeshExportError, write_path, write_state
from bipanto.io.xdmf import hinge_path, read_xdmf_series

meshio = pytest.importorskip("meshio")
pytest.importorskip("h5py")
pv = pytest.importorskip("pyvista")


def _h5_refs(xdmf) -> set[str]:
    root = ET.parse(xdmf).getroot()
    return {d.text.split(":")[0].strip() for d in root.iter("DataItem") if d.get("Format") == "HDF"}


@pytest.fixture()
def series(small_path, tmp_path, monkeypatch):
    """Export from an unrelated working directory (meshio's trap writes the .h5 there)."""
    exp, res = small_path
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = tmp_path / "out"
    out.mkdir()
    files = write_path(out / "path.xdmf", exp.network, res)
    return exp, res, out, cwd, files


def test_h5_beside_xdmf_and_nothing_in_cwd(series):
    _, _, out, cwd, files = series
    assert [f.name for f in files] == ["path.xdmf", "path.h5", "path_hinges.xdmf", "path_hinges.h5"]
    assert sorted(os.listdir(out)) == [
        "path.h5",
        "path.xdmf",
        "path_hinges.h5",
        "path_hinges.xdmf",
    ]  # no temporaries left
    assert os.listdir(cwd) == []
    assert _h5_refs(out / "path.xdmf") == {"path.h5"}  # relative: beside the .xdmf
    assert _h5_refs(out / "path_hinges.xdmf") == {"path_hinges.h5"}
    info = {
        i.get("Name"): i.get("Value")
        for i in ET.parse(out / "path.xdmf").getroot().iter("Information")
    }
    assert info["family_legend"].startswith("0=bar;1=pin")


def test_meshio_reads_every_step(series):
    exp, res, out, _, _ = series
    net = exp.network
    times, points, cells, steps = read_xdmf_series(out / "path.xdmf")
    np.testing.assert_allclose(times, [0.0, *res.displacement])  # time = displacement, mm
    np.testing.assert_allclose(points[:, :2], net.X)
    assert cells[0].type == "line"
    np.testing.assert_array_equal(cells[0].data, net.bars)
    from bipanto.io.fields import spring_fields

    for k in range(res.n_steps):
        pd, cd = steps[k + 1]
        assert pd["displacement"].shape == (net.n_nodes, 3)
        np.testing.assert_allclose(pd["displacement"][:, :2], res.positions[k] - net.X)
        want = spring_fields(net, res.positions[k], params=res.params)
        np.testing.assert_allclose(cd["stretch"][0], want["stretch"][0])
        np.testing.assert_allclose(cd["energy"][0], want["energy"][0])
        assert "rotation" not in cd  # a hinge field: in the hinge series
    t, _, hcells, hsteps = read_xdmf_series(hinge_path(out / "path.xdmf"))
    assert hcells[0].type == "vertex"
    np.testing.assert_array_equal(hcells[0].data[:, 0], net.hinges[:, 1])
    want = spring_fields(net, res.positions[-1], params=res.params)
    np.testing.assert_allclose(hsteps[-1][1]["rotation"][0], want["rotation"][1])
    # energies of both series add up to the solver's total energy
    e = np.nansum(steps[-1][1]["energy"][0]) + np.nansum(hsteps[-1][1]["energy"][0])
    assert e == pytest.approx(res.energy[-1], rel=1e-10)


def test_vtk_xdmf_reader_reads_the_series(series):
    exp, res, out, _, _ = series
    net = exp.network
    reader = pv.XdmfReader(str(out / "path.xdmf"))
    assert reader.time_values == pytest.approx([0.0, *res.displacement])
    reader.set_active_time_value(float(res.displacement[-1]))
    g = reader.read()
    # one dataset per step: no second, undeformed block (ParaView would show it)
    assert isinstance(g, pv.UnstructuredGrid)
    assert "stretch" in g.cell_data
    assert g.n_points == net.n_nodes and g.n_cells == len(net.bars)
    np.testing.assert_allclose(g.point_data["displacement"][:, :2], res.positions[-1] - net.X)
    from bipanto.io.fields import spring_fields

    want = spring_fields(net, res.positions[-1], params=res.params)
    np.testing.assert_allclose(g.cell_data["stretch"], want["stretch"][0])
    h = pv.XdmfReader(str(hinge_path(out / "path.xdmf")))
    h.set_active_time_value(float(res.displacement[-1]))
    hg = h.read()
    assert isinstance(hg, pv.UnstructuredGrid)
    assert hg.n_cells == len(net.hinges)
    np.testing.assert_allclose(hg.cell_data["rotation"], want["rotation"][1])


def test_single_state_xdmf_and_errors(small_path, tmp_path):
    exp, res = small_path
    files = write_state(
        tmp_path / "one.xdmf",
        exp.network,
        res.positions[0],
        displacement=float(res.displacement[0]),
    )
    t, *_ = read_xdmf_series(files[0])
    np.testing.assert_allclose(t, [res.displacement[0]])
    with pytest.raises(MeshExportError, match="holds one state"):
        write_path(tmp_path / "p.vtu", exp.network, res)
    with pytest.raises(MeshExportError, match="shape"):
        from bipanto.io.mesh import write_series

        write_series(tmp_path / "p.xdmf", exp.network, [1.0, 2.0], res.positions[:1])
