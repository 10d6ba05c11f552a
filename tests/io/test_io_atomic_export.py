"""A failing export never replaces a good file; no temporaries are left behind."""

from __future__ import annotations

import os
import stat

import pytest

from bipanto.io.atomic import OutputError
from bipanto.io.mesh import write_path, write_state

meshio = pytest.importorskip("meshio")


def _snapshot(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def test_failing_vtu_writer_keeps_the_good_file(small_path, tmp_path, monkeypatch):
    exp, res = small_path
    target = tmp_path / "s.vtu"
    write_state(target, exp.network, res.positions[0])
    before = _snapshot(tmp_path)

    def broken(path, mesh, file_format=None, **kw):
        with open(path, "w") as fh:  # half a file, then a crash
            fh.write("<?xml version=")
        raise RuntimeError("disk full")

    monkeypatch.setattr(meshio, "write", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_state(target, exp.network, res.positions[-1])
    assert _snapshot(tmp_path) == before
    assert meshio.read(target).points.shape[0] == exp.network.n_nodes


def test_failing_xdmf_writer_keeps_the_good_pair(small_path, tmp_path, monkeypatch):
    exp, res = small_path
    target = tmp_path / "p.xdmf"
    write_path(target, exp.network, res)
    before = _snapshot(tmp_path)
    calls = {"n": 0}
    original = meshio.xdmf.TimeSeriesWriter.write_data

    def broken(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("killed mid-series")
        return original(self, *a, **kw)

    monkeypatch.setattr(meshio.xdmf.TimeSeriesWriter, "write_data", broken)
    with pytest.raises(RuntimeError, match="killed mid-series"):
        write_path(target, exp.network, res, include_reference=False)
    assert _snapshot(tmp_path) == before  # .xdmf and .h5 untouched, temp dir removed


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only directories")
def test_read_only_directory_is_a_clear_error(small_path, tmp_path):
    exp, _ = small_path
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        for name in ("m.vtu", "m.xdmf"):
            with pytest.raises(OutputError, match="not writable"):
                write_state(ro / name, exp.network)
    finally:
        ro.chmod(stat.S_IRWXU)


def test_missing_directory_for_xdmf(small_path, tmp_path):
    exp, res = small_path
    with pytest.raises(OutputError, match="does not exist"):
        write_path(tmp_path / "nope" / "p.xdmf", exp.network, res)
