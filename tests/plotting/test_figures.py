"""Matplotlib figures: files written (PNG + SVG), residual arithmetic, spring maps."""

from __future__ import annotations

import numpy as np
import pytest

import bipanto
from bipanto.experiments import build
from bipanto.plotting import figures as F


@pytest.fixture(scope="module")
def path():
    exp = build("S22", "extension", 2, 2)
    return exp, bipanto.simulate(exp, bipanto.PAPER_PARAMS, np.linspace(1.0, 6.0, 6))


def _png_size(p):
    from bipanto.io.shapes import image_size

    return image_size(p)


def test_force_displacement_png_and_svg(path, tmp_path):
    exp, res = path
    um = np.linspace(0, 6, 50)
    meas = (um, 1.1 * np.interp(um, np.r_[0, res.displacement], np.r_[0, res.force]))
    files = F.force_displacement(
        {"S22": res, "toy": (res.displacement, 2 * res.force)},
        tmp_path / "fd.png",
        {"S22": meas},
        title="t",
    )
    assert [f.name for f in files] == ["fd.png", "fd.svg"]
    w, h = _png_size(files[0])
    assert w > 400 and h > 200
    svg = files[1].read_text()
    assert "displacement u [mm]" in svg and "force F [N]" in svg  # units on the axes


def test_residuals_match_the_paper_cost(path, tmp_path):
    _, res = path
    um = np.linspace(0, 6, 61)
    fm = np.interp(um, np.r_[0, res.displacement], np.r_[0, res.force])
    # a record 10 % above the simulation: δ_j = -0.1 f_j / (1.1 f_max)
    files, deltas, K = F.residuals({"S22": res}, {"S22": (um, 1.1 * fm)}, tmp_path / "r")
    assert [f.suffix for f in files] == [".png", ".svg"]
    want = -0.1 * res.force / (1.1 * fm.max())
    np.testing.assert_allclose(deltas["S22"], want, rtol=1e-3, atol=1e-4)
    assert K == pytest.approx(0.5 * np.sqrt(np.sum(want**2)), rel=1e-3)
    assert F.paper_cost({"a": np.ones(4), "b": np.zeros(4)}) == pytest.approx(0.5 * np.sqrt(2))


def test_residuals_drop_states_beyond_the_record():
    u, d = F.normalised_residuals(([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]), ([0.0, 2.0], [0.0, 4.0]))
    np.testing.assert_allclose(u, [1.0, 2.0])
    np.testing.assert_allclose(d, [(1 - 2) / 4, (2 - 4) / 4])
    with pytest.raises(ValueError, match="zero everywhere"):
        F.normalised_residuals(([1.0], [1.0]), ([0.0, 1.0], [0.0, 0.0]))


def test_spring_maps_colour_by_stretch_and_energy(path, tmp_path):
    exp, res = path
    net = exp.network
    files = F.spring_maps(
        [(net, res.positions[0], "u=1"), (net, res.positions[-1], "u=6")],
        tmp_path / "maps",
        field="energy",
        params=res.params,
    )
    assert files[0].exists() and files[1].exists()
    svg = files[1].read_text()
    assert "energy [N·mm]" in svg and "x [mm]" in svg
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    v = np.linspace(0.9, 1.1, len(net.bars))
    lc = F.draw_springs(ax, net, res.positions[-1], v, clim=(0.9, 1.1))
    assert len(lc.get_segments()) == len(net.bars)
    np.testing.assert_allclose(lc.get_array(), v)
    np.testing.assert_allclose(lc.get_segments()[0], res.positions[-1][net.bars[0]])
    plt.close(fig)
    with pytest.raises(ValueError, match="params"):
        F.spring_map(net, res.positions[-1], tmp_path / "e", field="energy")


def test_save_is_atomic_on_failure(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    good = tmp_path / "f.png"
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    F.save(fig, good, formats=("png",))
    before = good.read_bytes()
    fig, ax = plt.subplots()

    def boom(*a, **k):
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(fig, "savefig", boom)
    with pytest.raises(RuntimeError):
        F.save(fig, good, formats=("png",))
    assert good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]
