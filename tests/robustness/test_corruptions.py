"""Generated corruptions of a valid recording (hypothesis).

Random edits of ``force.csv`` (a cell replaced by junk, a line deleted,
duplicated, swapped, inserted, the file truncated at a random byte) and of
``experiment.toml`` (a key line removed, a value replaced by junk, a key
misspelled, a line duplicated, truncation). The loader must either accept the
file, and then the recording satisfies every invariant of the format, or
raise :class:`RecordingError` whose problems all name a file of that
recording; never any other exception. Examples are derandomized (the same in
every run, no example database) so CI is reproducible.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bipanto.experiments.recordings import (
    EPS_RANGE_MM,
    MAX_CELLS,
    RecordingError,
    load_dataset,
    load_recording,
)

from .conftest import make_valid

VALID = make_valid()
with tempfile.TemporaryDirectory() as _d:
    VALID.save(_d)
    TOML = (Path(_d) / "X" / "experiment.toml").read_text()
    FORCE = (Path(_d) / "X" / "force.csv").read_text()

JUNK = st.one_of(
    st.sampled_from(
        [
            "",
            " ",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "1e999",
            "-1e999",
            "abc",
            "0x1F",
            "1_0",
            "+5",
            "--1",
            '"',
            '"1',
            "1,5",
            "١٢٣",
            "1e-400",
            "0",
            "-0.0",
            "1e308",
            "9" * 400,
            "\t",
            "None",
            "true",
        ]
    ),
    st.text(max_size=6),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
TOML_JUNK = st.sampled_from(
    [
        "0",
        "-1",
        "1",
        "3",
        "1000000",
        "2000000",
        "2.5",
        "0.0",
        "-12.0",
        "0.012",
        "12020.8",
        "90",
        "89.9",
        "0.1",
        "nan",
        "inf",
        "-inf",
        '"x"',
        '""',
        '"point"',
        '"shear"',
        "true",
        "false",
        "[1, 2]",
        "[]",
        '["a", 1]',
        "{}",
        "= =",
        "",
        "1e400",
        "[[1]]",
        "'single'",
        '"""',
        "9223372036854775808",
    ]
)
SETTINGS = settings(
    max_examples=150,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


@st.composite
def csv_edit(draw, text: str) -> str:
    lines = text.splitlines()
    if not lines:
        return text + draw(JUNK)
    kind = draw(
        st.sampled_from(["cell", "delete", "duplicate", "swap", "insert", "truncate", "bytes"])
    )
    k = draw(st.integers(0, len(lines) - 1))
    if kind == "cell":
        cells = lines[k].split(",")
        cells[draw(st.integers(0, len(cells) - 1))] = draw(JUNK)
        lines[k] = ",".join(cells)
    elif kind == "delete":
        del lines[k]
    elif kind == "duplicate":
        lines.insert(k, lines[k])
    elif kind == "swap" and k + 1 < len(lines):
        lines[k], lines[k + 1] = lines[k + 1], lines[k]
    elif kind == "insert":
        lines.insert(k, draw(JUNK) + draw(st.sampled_from(["", ",", ",1", ",1,2"])))
    elif kind == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    elif kind == "bytes":
        return text + draw(st.text(max_size=20))
    return "\n".join(lines) + "\n"


@st.composite
def toml_edit(draw, text: str) -> str:
    lines = text.splitlines()
    keyed = [i for i, ln in enumerate(lines) if "=" in ln]
    if not keyed:
        return text + "\n" + draw(TOML_JUNK)
    kind = draw(st.sampled_from(["remove", "value", "misspell", "duplicate", "truncate", "table"]))
    k = draw(st.sampled_from(keyed))
    key, _, _ = lines[k].partition("=")
    if kind == "remove":
        del lines[k]
    elif kind == "value":
        lines[k] = f"{key}= {draw(TOML_JUNK)}"
    elif kind == "misspell":
        name = key.strip() or "x"
        j = draw(st.integers(0, len(name) - 1))
        lines[k] = name[:j] + name[j + 1 :] + " =" + lines[k].partition("=")[2]
    elif kind == "duplicate":
        lines.insert(k, lines[k])
    elif kind == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    elif kind == "table":
        tables = [i for i, ln in enumerate(lines) if ln.startswith("[")]
        if tables:
            del lines[draw(st.sampled_from(tables))]
    return "\n".join(lines) + "\n"


def _check(d: Path) -> None:
    """Accepted: every format invariant holds. Refused: RecordingError naming files of ``d``."""
    try:
        r = load_recording(d)
    except RecordingError as err:
        assert err.problems
        for p in err.problems:
            assert p.file.startswith(str(d)), str(p)
            assert p.line is None or p.line >= 1
        return
    u, f = r.displacement, r.force
    assert u.ndim == 1 and u.size == f.size >= 2
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(f)) and np.any(f != 0)
    assert u[0] >= 0 and np.all(np.diff(u) > 0)
    assert r.name.strip() and r.kind in ("extension", "shear", "point")
    assert 1 <= r.rows and 1 <= r.columns and r.rows * r.columns <= MAX_CELLS
    assert EPS_RANGE_MM[0] <= r.eps_mm <= EPS_RANGE_MM[1] and 0 < r.beta_deg < 90
    assert all(math.isfinite(v) for v in r.pivot_mm)


def _write(d: Path, toml: str, force: str) -> None:
    d.mkdir(parents=True)
    (d / "experiment.toml").write_text(toml, encoding="utf-8")
    (d / "force.csv").write_text(force, encoding="utf-8")


@SETTINGS
@given(st.data())
def test_corrupted_force_csv_is_accepted_valid_or_refused_naming_the_file(data) -> None:
    text = FORCE
    for _ in range(data.draw(st.integers(1, 3))):
        text = data.draw(csv_edit(text))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "X"
        _write(d, TOML, text)
        _check(d)


@SETTINGS
@given(st.data())
def test_corrupted_experiment_toml_is_accepted_valid_or_refused_naming_the_file(data) -> None:
    text = TOML
    for _ in range(data.draw(st.integers(1, 3))):
        text = data.draw(toml_edit(text))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "X"
        _write(d, text, FORCE)
        _check(d)


@settings(max_examples=40, deadline=None, database=None, derandomize=True)
@given(st.data())
def test_corrupted_data_set_error_names_only_the_corrupted_recording(data) -> None:
    """Both recordings corrupted or not: every problem names its own recording's file."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        VALID.save(root)
        bad = data.draw(st.sampled_from(["X", "S"]))
        p = root / bad / "force.csv"
        p.write_text(data.draw(csv_edit(p.read_text())))
        try:
            ds = load_dataset(root)
        except RecordingError as err:
            assert all(pr.file.startswith(str(root / bad)) for pr in err.problems), str(err)
        else:
            assert ds.names == ["S", "X"]
