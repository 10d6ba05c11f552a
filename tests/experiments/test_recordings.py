"""Recording format (docs/recordings.rst): reading, writing and the bad-input corpus."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from bipanto.experiments import PRESETS
from bipanto.experiments.recordings import (
    DataSet,
    Recording,
    RecordingError,
    Shapes,
    load_dataset,
    load_recording,
    read_shapes,
)

REPO = Path(__file__).resolve().parents[2]
BUNDLED = REPO / "data" / "paper-synthetic"

TOML = """name = "T1"
[specimen]
rows = 2
columns = 3
eps_mm = 12.020815280171307
beta_deg = 30.0
[test]
kind = "extension"
reinforced = false
[provenance]
source = "hand-written test fixture"
synthetic = true
"""
FORCE = "displacement_mm,force_N\n0,0\n0.5,0.21\n1.0,0.43\n1.6,0.70\n2.0,0.91\n"
SHAPES = "displacement_mm,row,col,x_mm,y_mm\n1.0,0,0,0.0,0.0\n2.0,2,3,53.1,34.0\n"


@pytest.fixture
def good(tmp_path: Path) -> Path:
    d = tmp_path / "set" / "T1"
    d.mkdir(parents=True)
    (d / "experiment.toml").write_text(TOML)
    (d / "force.csv").write_text(FORCE)
    (d / "shapes.csv").write_text(SHAPES)
    return d


def test_good_recording_reads_every_field(good: Path) -> None:
    r = load_recording(good)
    assert (r.name, r.kind, r.rows, r.columns, r.reinforced) == ("T1", "extension", 2, 3, False)
    assert r.eps_mm == pytest.approx(17 / math.sqrt(2))
    np.testing.assert_array_equal(r.displacement, [0, 0.5, 1.0, 1.6, 2.0])
    np.testing.assert_array_equal(r.force, [0, 0.21, 0.43, 0.70, 0.91])
    assert r.u_max == 2.0 and r.f_max == 0.91
    assert r.provenance == {"source": "hand-written test fixture", "synthetic": True}
    assert r.shapes is not None and r.shapes.row.tolist() == [0, 2]
    exp = r.experiment()
    assert exp.kind == "extension" and exp.network.n_dof == 2 * (3 * 4 + 9 * 6)


def test_unknown_keys_are_kept_and_ignored(good: Path) -> None:
    text = TOML.replace("[specimen]", 'operator = "jh"\n[specimen]\nprinter = "EOS P396"')
    (good / "experiment.toml").write_text(text + '\n[machine]\ncell = "250 N"\n')
    r = load_recording(good)
    assert r.extra == {
        "operator": "jh",
        "machine": {"cell": "250 N"},
        "specimen": {"printer": "EOS P396"},
    }
    assert r.rows == 2  # the known keys are unaffected


def test_optional_keys_default(good: Path) -> None:
    text = TOML.replace("beta_deg = 30.0\n", "").replace("reinforced = false\n", "")
    (good / "experiment.toml").write_text(text)
    r = load_recording(good)
    assert r.beta_deg == 30.0 and r.reinforced is False


def test_point_test_keys(good: Path) -> None:
    text = TOML.replace(
        'kind = "extension"', 'kind = "point"\npivot_mm = [-5.1, -4.35]\nload_vertex = [2, 2]'
    )
    (good / "experiment.toml").write_text(text)
    r = load_recording(good)
    assert r.pivot_mm == (-5.1, -4.35) and r.load_vertex == (2, 2)
    assert r.experiment().settings["load_vertex"] == [2, 2]


def test_save_load_round_trip(tmp_path: Path) -> None:
    sh = Shapes(
        np.array([1.0, 1.0]),
        np.array([0, 1]),
        np.array([2, 0]),
        np.array([[1.5, 2.5], [3.25, -0.125]]),
    )
    r = Recording(
        "R",
        "point",
        2,
        2,
        12.0,
        np.array([0.0, 0.3, 1.0]),
        np.array([0.01, 0.2, 0.7]),
        28.0,
        True,
        (-4.0, -3.0),
        (2, 1),
        sh,
        provenance={"source": 'a "quoted" text', "synthetic": True},
    )
    r.save(tmp_path / "R")
    back = load_recording(tmp_path / "R")
    for attr in (
        "name",
        "kind",
        "rows",
        "columns",
        "eps_mm",
        "beta_deg",
        "reinforced",
        "pivot_mm",
        "load_vertex",
        "provenance",
    ):
        assert getattr(back, attr) == getattr(r, attr), attr
    np.testing.assert_array_equal(back.displacement, r.displacement)
    np.testing.assert_array_equal(back.force, r.force)
    np.testing.assert_array_equal(back.shapes.xy, sh.xy)


def test_bundled_paper_synthetic_set() -> None:
    ds = load_dataset(BUNDLED)
    assert sorted(ds.names) == sorted(PRESETS)
    for r in ds:
        kind, rows, cols, reinforced = PRESETS[r.name]
        assert (r.kind, r.rows, r.columns, r.reinforced) == (kind, rows, cols, reinforced)
        assert r.provenance["synthetic"] is True and "synthetic" in r.provenance["source"]
        assert 200 <= r.displacement.size <= 300 and r.displacement[0] == 0.0
        steps = np.diff(r.displacement)
        assert steps.std() > 0.1 * steps.mean()  # jittered, not a uniform grid
        assert r.shapes is not None and np.unique(r.shapes.displacement).size >= 3


# -- bad-input corpus: (file to change, new text, expected file, expected "line N"/"key") ------
def _toml(old: str, new: str) -> tuple[str, str]:
    return "experiment.toml", TOML.replace(old, new)


CORPUS = {
    "missing column": ("force.csv", "displacement_mm\n0\n1\n", "force.csv", "line 1"),
    "extra column": (
        "force.csv",
        "displacement_mm,force_N,t_s\n0,0,0\n1,1,1\n",
        "force.csv",
        "line 1",
    ),
    "renamed column": ("force.csv", "u,force_N\n0,0\n1,1\n", "force.csv", "line 1"),
    "non-numeric cell": (
        "force.csv",
        "displacement_mm,force_N\n0,0\n1,abc\n2,3\n",
        "force.csv",
        "line 3",
    ),
    "NaN": ("force.csv", "displacement_mm,force_N\n0,0\n1,1\n2,nan\n", "force.csv", "line 4"),
    "infinite": ("force.csv", "displacement_mm,force_N\n0,0\ninf,1\n", "force.csv", "line 3"),
    "decreasing displacement": (
        "force.csv",
        "displacement_mm,force_N\n0,0\n2,1\n1.5,2\n3,3\n",
        "force.csv",
        "line 4",
    ),
    "duplicate displacement": (
        "force.csv",
        "displacement_mm,force_N\n0,0\n1,1\n1,1.1\n2,2\n",
        "force.csv",
        "line 4",
    ),
    "negative start": ("force.csv", "displacement_mm,force_N\n-1,0\n1,1\n", "force.csv", "line 2"),
    "ragged row": ("force.csv", "displacement_mm,force_N\n0,0\n1,1,7\n", "force.csv", "line 3"),
    "empty file": ("force.csv", "", "force.csv", "line 1"),
    "header only": ("force.csv", "displacement_mm,force_N\n", "force.csv", "line 1"),
    "unknown kind": (*_toml('"extension"', '"torsion"'), "experiment.toml", "'test.kind'"),
    "missing name": (*_toml('name = "T1"\n', ""), "experiment.toml", "'name'"),
    "missing rows": (*_toml("rows = 2\n", ""), "experiment.toml", "'specimen.rows'"),
    "missing kind": (*_toml('kind = "extension"\n', ""), "experiment.toml", "'test.kind'"),
    "rows not integer": (*_toml("rows = 2", 'rows = "two"'), "experiment.toml", "'specimen.rows'"),
    "rows zero": (*_toml("rows = 2", "rows = 0"), "experiment.toml", "'specimen.rows'"),
    "negative eps": (
        *_toml("eps_mm = 12.020815280171307", "eps_mm = -1.0"),
        "experiment.toml",
        "'specimen.eps_mm'",
    ),
    "beta out of range": (
        *_toml("beta_deg = 30.0", "beta_deg = 95.0"),
        "experiment.toml",
        "'specimen.beta_deg'",
    ),
    "reinforced not bool": (
        *_toml("reinforced = false", 'reinforced = "no"'),
        "experiment.toml",
        "'test.reinforced'",
    ),
    "bad pivot": (
        *_toml('kind = "extension"', 'kind = "point"\npivot_mm = [1.0]'),
        "experiment.toml",
        "'test.pivot_mm'",
    ),
    "load vertex outside": (
        *_toml('kind = "extension"', 'kind = "point"\nload_vertex = [5, 1]'),
        "experiment.toml",
        "'test.load_vertex'",
    ),
    "specimen cannot be built": (
        *_toml('kind = "extension"', 'kind = "point"\nload_vertex = [0, 0]'),
        "experiment.toml",
        "'test.load_vertex'",
    ),
    "invalid toml": (
        "experiment.toml",
        TOML.replace("rows = 2", "rows = = 2"),
        "experiment.toml",
        "line 3",
    ),
    "shape vertex outside": (
        "shapes.csv",
        "displacement_mm,row,col,x_mm,y_mm\n1,0,0,0,0\n1,3,0,0,0\n",
        "shapes.csv",
        "line 3",
    ),
    "shape beyond record": (
        "shapes.csv",
        "displacement_mm,row,col,x_mm,y_mm\n9,0,0,0,0\n",
        "shapes.csv",
        "line 2",
    ),
    "shape non-integer row": (
        "shapes.csv",
        "displacement_mm,row,col,x_mm,y_mm\n1,0.5,0,0,0\n",
        "shapes.csv",
        "line 2",
    ),
    "shape missing column": (
        "shapes.csv",
        "displacement_mm,row,col,x_mm\n1,0,0,0\n",
        "shapes.csv",
        "line 1",
    ),
}


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_bad_input_names_file_and_line_or_key(good: Path, case: str) -> None:
    fname, text, expect_file, expect_where = CORPUS[case]
    (good / fname).write_text(text)
    with pytest.raises(RecordingError) as info:
        load_recording(good)
    msg = str(info.value)
    first = info.value.problems[0]
    assert expect_file in first.file and str(good) in first.file, msg
    assert expect_where in str(first), msg
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("missing", ["experiment.toml", "force.csv"])
def test_missing_required_file(good: Path, missing: str) -> None:
    (good / missing).unlink()
    with pytest.raises(RecordingError, match=missing):
        load_recording(good)


def test_dataset_reports_problems_of_all_recordings_before_fitting(good: Path) -> None:
    root = good.parent
    shutil.copytree(good, root / "T2")
    shutil.copytree(good, root / "T3")
    (root / "T2" / "experiment.toml").write_text(
        TOML.replace('"T1"', '"T2"').replace('"extension"', '"bend"')
    )
    (root / "T3" / "experiment.toml").write_text(TOML.replace('"T1"', '"T3"'))
    (root / "T3" / "force.csv").write_text("displacement_mm,force_N\n0,0\n1,x\n")
    (root / "README.md").write_text("not a recording")  # ignored
    with pytest.raises(RecordingError) as info:
        load_dataset(root)
    where = [str(p) for p in info.value.problems]
    assert len(where) == 2
    assert any("T2" in w and "experiment.toml" in w and "'test.kind'" in w for w in where)
    assert any("T3" in w and "force.csv" in w and "line 3" in w for w in where)
    assert "T2" in info.value.one_line() and "T3" in info.value.one_line()


def test_dataset_rejects_duplicate_names_and_empty_sets(good: Path, tmp_path: Path) -> None:
    shutil.copytree(good, good.parent / "copy")
    with pytest.raises(RecordingError, match="'name'.*also used"):
        load_dataset(good.parent)
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="no recordings"):
        load_dataset(tmp_path / "empty")
    with pytest.raises(RecordingError, match="does not exist"):
        load_dataset(tmp_path / "nowhere")


def test_dataset_subset_and_lookup(good: Path) -> None:
    shutil.copytree(good, good.parent / "T9")
    (good.parent / "T9" / "experiment.toml").write_text(TOML.replace('"T1"', '"T9"'))
    ds = load_dataset(good.parent)
    assert ds.names == ["T1", "T9"] and len(ds) == 2
    assert ds.subset(["T9"]).names == ["T9"]
    with pytest.raises(KeyError, match="no experiment 'X'"):
        ds["X"]
    assert isinstance(ds, DataSet)


def test_one_shapes_reader_with_the_vertex_map(good: Path) -> None:
    """``read_shapes`` alone gives what ``load_recording`` reads; ``nodes`` is the
    network's ``(row, col) → node`` map (``SpringNetwork.vertex``)."""
    alone = read_shapes(good / "shapes.csv")
    rec = load_recording(good)
    for a in ("displacement", "row", "col", "xy"):
        np.testing.assert_array_equal(getattr(alone, a), getattr(rec.shapes, a))
    net = rec.experiment().network
    want = [net.vertex(int(i), int(j)) for i, j in zip(alone.row, alone.col)]
    assert alone.nodes(net).tolist() == want
    at2 = alone.at(2.0)
    assert at2 is not None and at2.row.tolist() == [2] and alone.at(1.5) is None
    np.testing.assert_array_equal(at2.position(2, 3), [53.1, 34.0])
    with pytest.raises(KeyError, match="not tracked"):
        at2.position(0, 0)
    bad = good / "shapes.csv"
    bad.write_text("displacement_mm,row,col,x_mm,y_mm\n1.0,-1,0,0.0,0.0\n")
    with pytest.raises(RecordingError, match="shapes.csv.*line 2.*>= 0"):
        read_shapes(bad)
