"""Off-screen renders, run in subprocesses: a missing GL fails a test, not the run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests._system import needs_offscreen_gl, offscreen_env, offscreen_gl

pytest.importorskip("pyvista")
HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _png(path):
    import matplotlib.image as mpimg

    return mpimg.imread(path)[..., :3]  # floats in [0, 1]


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    ok, why = offscreen_gl()
    if not ok:
        pytest.skip(why)
    out = tmp_path_factory.mktemp("render")
    p = subprocess.run(
        [sys.executable, str(HERE / "render_job.py"), str(out)],
        env=offscreen_env(),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert p.returncode == 0, f"render process died ({p.returncode}): {p.stderr[-2000:]}"
    return json.loads(p.stdout.strip().splitlines()[-1])


def _near(img, px, r=3):
    c, row = int(round(px[0])), int(round(px[1]))
    h, w = img.shape[:2]
    return img[max(row - r, 0) : min(row + r + 1, h), max(c - r, 0) : min(c + r + 1, w)]


def test_overlay_has_exact_size_and_is_not_blank(job):
    img = _png(job["overlay"])
    assert img.shape[:2] == (480, 640)  # (rows, cols) = (height, width)
    background = np.array([1.0, 1.0, 1.0])
    drawn = np.any(np.abs(img - background) > 0.1, axis=2)
    assert 0.03 < drawn.mean() < 0.9


def test_lines_and_markers_are_where_the_geometry_is(job):
    img = _png(job["overlay"])
    white = np.array([1.0, 1.0, 1.0])
    # most bar midpoints are covered by a coloured (non-white) line
    hits = [np.any(np.abs(_near(img, p, 2) - white).max(axis=2) > 0.2) for p in job["bar_pixels"]]
    assert np.mean(hits) > 0.9
    # tracked points are crimson markers
    red = [
        np.any((_near(img, p, 2)[..., 0] > 0.6) & (_near(img, p, 2)[..., 1] < 0.3))
        for p in job["dic_pixels"]
        if 3 < p[0] < 637 and 3 < p[1] < 477
    ]
    assert len(red) >= 6 and np.mean(red) > 0.8
    assert job["rms_mm"] == pytest.approx(np.hypot(0.2, 0.1), rel=1e-6)


def test_photograph_is_placed_upright_by_its_extent(job):
    img = _png(job["overlay"])
    green = _near(img, job["green_pixel"], 4)
    is_green = (green[..., 1] > 0.6) & (green[..., 0] < 0.3) & (green[..., 2] < 0.3)
    assert is_green.mean() > 0.5
    mirror = _near(img, job["mirror_pixel"], 4)
    assert not np.any((mirror[..., 1] > 0.6) & (mirror[..., 0] < 0.3))


def test_fig10_grid(job):
    img = _png(job["grid"])
    assert img.shape[:2] == (240, 640)  # 1 row × 2 panels of 320 × 240
    left, right = img[:, :320], img[:, 320:]
    for half in (left, right):
        assert np.any(np.abs(half - 1.0) > 0.1, axis=2).mean() > 0.02
    p4, p8 = job["grid_panels"]
    assert p4["points"] == 12 and p4["image"] is None  # image_4.png has no sidecar ...
    assert any("image_4.png" in w and "no pixel->mm mapping" in w for w in job["warnings"])
    assert p8["image"].endswith("image_8.png")
    assert p8["force_N"] > p4["force_N"] > 0


@needs_offscreen_gl
def test_cli_render_runs_headless(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "bipanto.cli",
            "render",
            "A1",
            "--at",
            "25",
            "--panel-size",
            "400x300",
            "--out",
            str(tmp_path),
            "--steps",
            "10",
        ],
        env=offscreen_env(),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert "A1  u = 25 mm: F = 15.2" in p.stdout  # model.md: about 15.3 N at 25 mm
    img = _png(tmp_path / "deformed_shapes.png")
    assert img.shape[:2] == (300, 400)
    assert np.any(np.abs(img - 1.0) > 0.1, axis=2).mean() > 0.03


def test_cli_render_user_errors(tmp_path):
    from bipanto.cli import main

    assert main(["render", "A1", "--at", "25", "--data", str(tmp_path / "none")]) == 2
    assert main(["render", "Q7", "--at", "25"]) == 2
    assert main(["render", "A1", "--at", "-3"]) == 2
    assert main(["render", "A1", "--at", "5", "--panel-size", "big"]) == 2
    assert main(["render", "A1", "--at", "5", "--name", "../x.png"]) == 2
