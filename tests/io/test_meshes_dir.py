"""The reference meshes in meshes/ match the lattice generator and the presets."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import bipanto

pytest.importorskip("meshio")
ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("make_meshes", ROOT / "scripts/make_meshes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["bipantographic_9x9.vtu", "bipantographic_7x11.vtu"])
def test_committed_mesh_matches_generator(name):
    mod = _script()
    rows, cols, _ = mod.MESHES[name]
    assert mod.differences(ROOT / "meshes" / name, rows, cols) == []


@pytest.mark.parametrize(
    "preset,name", [("A1", "bipantographic_9x9.vtu"), ("B2", "bipantographic_7x11.vtu")]
)
def test_meshes_are_the_preset_specimens(preset, name):
    import meshio

    m = meshio.read(ROOT / "meshes" / name)
    net = bipanto.preset(preset).network
    np.testing.assert_allclose(m.points[:, :2], net.X, atol=1e-12)
    np.testing.assert_array_equal(m.cells[0].data, net.bars)
    assert 2 * len(m.points) == 2 * (
        (net.vertex_ids.shape[0]) * net.vertex_ids.shape[1]
        + 9 * (net.vertex_ids.shape[0] - 1) * (net.vertex_ids.shape[1] - 1)
    )


def test_check_mode_detects_a_changed_file(tmp_path):
    mod = _script()
    assert mod.main(["--out", str(tmp_path)]) == 0
    assert mod.main(["--check", "--out", str(tmp_path)]) == 0
    import meshio

    f = tmp_path / "bipantographic_7x11.vtu"
    m = meshio.read(f)
    m.points[5, 0] += 0.01
    meshio.write(f, m)
    assert mod.main(["--check", "--out", str(tmp_path)]) == 1
