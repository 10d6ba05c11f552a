"""Cyclic recordings: the ``time_s`` column, turning points and branches, new bad-input rules."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bipanto.experiments.branches import reversal_tolerance, split_branches
from bipanto.experiments.recordings import RecordingError, load_recording

from .test_recordings import TOML


def _cycle_path(levels=(10.0, 20.0, 30.0), residual=0.3, n=200):
    """Displacements in time order: load to each level, unload to ``residual·level``."""
    pts = [0.0]
    for lv in levels:
        pts += [lv, residual * lv]
    legs = [np.linspace(a, b, n, endpoint=False) for a, b in zip(pts[:-1], pts[1:])]
    return np.r_[np.concatenate(legs), pts[-1]], pts


def _write(d: Path, force: str, shapes: str | None = None) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "experiment.toml").write_text(TOML)
    (d / "force.csv").write_text(force)
    if shapes is not None:
        (d / "shapes.csv").write_text(shapes)
    return d


def _csv(t, u, f, order=("time_s", "displacement_mm", "force_N")) -> str:
    cols = {"time_s": t, "displacement_mm": u, "force_N": f}
    rows = zip(*(cols[c] for c in order))
    return ",".join(order) + "\n" + "".join(",".join(f"{v:.6f}" for v in r) + "\n" for r in rows)


# -- branches ------------------------------------------------------------------
def test_turning_points_of_a_noisy_cycle_record_are_the_levels() -> None:
    rng = np.random.default_rng(0)
    u, pts = _cycle_path()
    noisy = u + rng.normal(0.0, 0.01, u.size)
    br = split_branches(noisy)
    assert len(br) == 6
    np.testing.assert_array_equal(br.direction, [1, -1, 1, -1, 1, -1])
    # each turning point lies within the noise of the programmed reversal
    np.testing.assert_allclose(u[br.turning_points], pts[1:-1], atol=0.1)
    assert 0.01 < br.tol < 0.2  # five noise deviations (σ = 0.01 mm), not a level


def test_dense_quantised_monotone_record_is_one_branch() -> None:
    """100 Hz at 0.01 mm resolution, 5001 samples to 50 mm: repeats and back-jitter."""
    rng = np.random.default_rng(1)
    t = np.arange(5001) / 100.0
    u = np.round((t * 1.0 + rng.normal(0.0, 0.004, t.size)) / 0.01) * 0.01
    u[0] = 0.0
    steps = np.diff(u)
    assert np.sum(steps <= 0) > 300  # the record had 445 such samples
    br = split_branches(u)
    assert len(br) == 1 and br.direction[0] == 1
    assert br.tol >= 0.02  # more than two quantisation steps


def test_tolerance_of_a_clean_record_is_tiny() -> None:
    u = np.linspace(0.0, 50.0, 101)
    assert reversal_tolerance(u) <= 1e-4


def test_branch_labels_cover_every_sample() -> None:
    u = np.array([0.0, 1.0, 2.0, 1.0, 0.5, 1.5, 3.0])
    br = split_branches(u, tol=0.1)
    assert br.start.tolist() == [0, 2, 4] and br.stop.tolist() == [2, 4, 6]
    assert br.label(u.size).tolist() == [0, 0, 0, 1, 1, 2, 2]


# -- reading -------------------------------------------------------------------
def test_cyclic_record_with_time_column_reads_in_any_column_order(tmp_path: Path) -> None:
    u, _ = _cycle_path(n=40)
    t = np.arange(u.size) * 0.1
    f = 0.4 * u - 3.0 * np.r_[0.0, np.cumsum(np.abs(np.diff(u)))] / 60.0
    order = ("force_N", "time_s", "displacement_mm")
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, f, order)))
    np.testing.assert_allclose(r.time, t, atol=1e-6)
    np.testing.assert_allclose(r.displacement, u, atol=1e-6)
    assert r.cyclic and len(r.branches) == 6
    assert r.u_max == pytest.approx(30.0)  # the largest, not the last sample


def test_dense_quantised_record_with_time_loads(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    t = np.arange(5001) / 100.0
    u = np.maximum(np.round((t + rng.normal(0.0, 0.004, t.size)) / 0.01) * 0.01, 0.0)
    f = 1.17 * u + rng.normal(0.0, 0.025, u.size)
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, f)))
    assert r.displacement.size == 5001  # repeated values kept, not rejected
    assert len(r.branches) == 1 and not r.cyclic


def test_without_time_a_repeated_displacement_points_to_the_time_column(tmp_path: Path) -> None:
    d = _write(tmp_path / "T1", "displacement_mm,force_N\n0,0\n1,1\n1,1.1\n2,2\n")
    with pytest.raises(RecordingError) as info:
        load_recording(d)
    assert "line 4" in str(info.value) and "needs a time_s column" in str(info.value)


def test_save_writes_the_time_column_back(tmp_path: Path) -> None:
    u, _ = _cycle_path(n=10)
    t = np.linspace(0.0, 12.0, u.size)
    r = load_recording(_write(tmp_path / "a" / "T1", _csv(t, u, u * 0.5 + 0.01)))
    r.save(tmp_path / "b" / "T1")
    back = load_recording(tmp_path / "b" / "T1")
    np.testing.assert_array_equal(back.time, r.time)
    np.testing.assert_array_equal(back.displacement, r.displacement)
    assert (tmp_path / "b" / "T1" / "force.csv").read_text().startswith("time_s,")


def test_shapes_with_time_may_repeat_a_displacement(tmp_path: Path) -> None:
    u, _ = _cycle_path(levels=(2.0,), residual=0.5, n=10)
    t = np.arange(u.size, dtype=float)
    shapes = (
        "displacement_mm,row,col,x_mm,y_mm,time_s\n"
        "1.0,0,0,0.0,0.0,5\n"
        "1.0,0,0,0.0,0.0,15\n"  # same displacement while unloading
    )
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, u + 0.1), shapes))
    assert r.shapes is not None and r.shapes.time.tolist() == [5.0, 15.0]


# -- bad input: one problem naming file, line and field ---------------------------
BAD = {
    "time not increasing": (
        "time_s,displacement_mm,force_N\n0,0,0\n1,1,1\n1,2,2\n3,3,3\n",
        "line 4",
        "column time_s: 1 s after 1 s",
    ),
    "time going back": (
        "time_s,displacement_mm,force_N\n0,0,0\n2,1,1\n1.5,2,2\n3,3,3\n",
        "line 4",
        "time must increase strictly",
    ),
    "cycle with one sample": (  # 0 .. 2 mm, one sample back at 1 mm, on to 3 mm
        "time_s,displacement_mm,force_N\n"
        + "".join(f"{k},{0.1 * k:.1f},{0.1 * k:.2f}\n" for k in range(21))
        + "21,1.0,0.5\n"
        + "".join(f"{k},{0.1 * (k - 1):.1f},{0.1 * k:.2f}\n" for k in range(22, 32)),
        "line 23",
        "a cycle with one sample",
    ),
    "time on some rows only (empty cells)": (
        "time_s,displacement_mm,force_N\n0,0,0\n1,1,1\n,2,2\n3,3,3\n",
        "line 4",
        "column time_s is empty",
    ),
    "time on some rows only (no header)": (
        "displacement_mm,force_N\n0,0\n1,1,1\n2,2\n",
        "line 3",
        "time_s column on some rows only",
    ),
    "starts by unloading": (
        "time_s,displacement_mm,force_N\n"
        + "".join(f"{k},{3 - 0.1 * k:.1f},1\n" for k in range(21))
        + "".join(f"{k},{1 + 0.1 * (k - 20):.1f},2\n" for k in range(21, 40)),
        "line 2",
        "starts by unloading",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_cyclic_force_file_is_named_with_line_and_field(tmp_path: Path, case: str) -> None:
    text, where, what = BAD[case]
    d = _write(tmp_path / "T1", text)
    with pytest.raises(RecordingError) as info:
        load_recording(d)
    first = info.value.problems[0]
    assert first.file == str(d / "force.csv")
    assert where in str(first) and what in str(first), str(first)
    assert "\n" not in info.value.one_line()


def test_shapes_time_without_force_time_is_refused(tmp_path: Path) -> None:
    shapes = "displacement_mm,row,col,x_mm,y_mm,time_s\n1.0,0,0,0.0,0.0,5\n"
    d = _write(tmp_path / "T1", "displacement_mm,force_N\n0,0\n1,1\n2,2\n", shapes)
    with pytest.raises(RecordingError) as info:
        load_recording(d)
    assert "shapes.csv" in str(info.value) and "column time_s is given" in str(info.value)


def test_shapes_time_outside_the_record_is_refused(tmp_path: Path) -> None:
    shapes = "displacement_mm,row,col,x_mm,y_mm,time_s\n1.0,0,0,0.0,0.0,50\n"
    force = "time_s,displacement_mm,force_N\n0,0,0\n1,1,1\n2,2,2\n"
    d = _write(tmp_path / "T1", force, shapes)
    with pytest.raises(RecordingError) as info:
        load_recording(d)
    assert "line 2" in str(info.value) and "outside the force record [0, 2] s" in str(info.value)


# -- what fits and diagnosis read of a record with time --------------------------


def test_loading_curve_of_a_dense_quantised_record_is_strictly_increasing(tmp_path: Path) -> None:
    """One loading branch: sorted by displacement, repeats averaged; the linear law
    f = 1.17·u it was drawn from is kept (least-squares slope within noise)."""
    rng = np.random.default_rng(3)
    t = np.arange(5001) / 100.0
    u = np.maximum(np.round((t + rng.normal(0.0, 0.004, t.size)) / 0.01) * 0.01, 0.0)
    f = 1.17 * u + rng.normal(0.0, 0.025, u.size)
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, f)))
    uc, fc = r.loading_curve()
    assert np.all(np.diff(uc) > 0)
    assert uc.size == np.unique(u).size < u.size
    slope = np.polyfit(uc, fc, 1)[0]
    assert slope == pytest.approx(1.17, abs=0.002)


def test_paper_cost_of_a_dense_quantised_record_matches_the_clean_record(tmp_path: Path) -> None:
    """The cost target interpolates the averaged loading curve: at the 20 cost points it
    equals the generating line to within the noise of a few averaged samples."""
    from bipanto.identification.cost import make_target

    rng = np.random.default_rng(4)
    t = np.arange(5001) / 100.0
    u = np.maximum(np.round((t + rng.normal(0.0, 0.004, t.size)) / 0.01) * 0.01, 0.0)
    f = 1.17 * u + rng.normal(0.0, 0.025, u.size)
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, f)))
    tg = make_target(r)
    assert np.all(np.isfinite(tg.measured))
    np.testing.assert_allclose(tg.measured, 1.17 * tg.u, atol=0.1)


def test_fits_refuse_a_loading_unloading_record(tmp_path: Path) -> None:
    u, _ = _cycle_path()
    t = np.arange(u.size) * 0.1
    r = load_recording(_write(tmp_path / "T1", _csv(t, u, 0.5 * u + 0.1)))
    assert r.cyclic
    with pytest.raises(ValueError, match="loading–unloading record .*3 branches|branches"):
        r.loading_curve()


def test_cli_fit_names_the_cyclic_file_in_one_line(capsys) -> None:
    """``data/cyclic-plastic-pins`` (scripts/make_cyclic.py) unloads between levels."""
    from bipanto.cli import main

    root = Path(__file__).resolve().parents[2]
    assert main(["fit", str(root / "data" / "cyclic-plastic-pins"), "--out", "unused"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "force.csv" in err and "loading–unloading record" in err
