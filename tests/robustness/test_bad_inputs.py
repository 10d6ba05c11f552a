"""The bad-input corpus: the loader names file and field (or line), the CLI exits 2.

For every case of :mod:`._corpus` (a corruption of a valid two-recording data
set): :func:`load_dataset` raises :class:`RecordingError` whose first problem
names the corrupted file and its key or line; and every data command (``fit``,
``loss-surface``, ``multistart``, ``bootstrap``, ``diagnose`` when registered)
exits with code 2, one line on stderr naming the file, no traceback, and
leaves ``--out`` absent.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import pytest

from bipanto.cli import COMMANDS, build_parser, main
from bipanto.experiments.recordings import RecordingError, load_dataset

from ._corpus import CASES, SET_CASES, apply

build_parser()  # registers the plugin commands
#: the console script's entry point in a fresh interpreter (``python -m bipanto.cli``
#: would load bipanto.cli twice, as ``__main__`` too; the plugins raise the other CLIError)
BIPANTO = [sys.executable, "-c", "import sys; from bipanto.cli import main; sys.exit(main())"]
DATA_COMMANDS = [
    c for c in ("fit", "loss-surface", "multistart", "bootstrap", "diagnose") if c in COMMANDS
]


def test_the_corpus_is_large_and_the_data_commands_exist() -> None:
    assert len(CASES) >= 60 and len(SET_CASES) == 3
    assert {"fit", "loss-surface", "multistart", "bootstrap"} <= set(DATA_COMMANDS)


def test_the_valid_set_loads(valid_dir: Path) -> None:
    ds = load_dataset(valid_dir)
    assert ds.names == ["S", "X"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_loader_names_file_and_field(work_set: Path, case: str) -> None:
    path, where, text = apply(case, work_set)
    with pytest.raises(RecordingError) as info:
        load_dataset(work_set)
    first = info.value.problems[0]
    assert first.file == str(path), str(info.value)
    assert where in str(first) and text in str(first), str(first)
    if where.startswith("line"):
        assert first.line == int(where.split()[1])
    elif where.startswith("key"):
        assert first.key == where.split("'")[1]


def _cli(cmd: str, dataset: Path, out: Path, capsys) -> tuple[int, str]:
    rc = main([cmd, str(dataset), "--out", str(out), "--quiet"])
    cap = capsys.readouterr()
    assert cap.out == "", cap.out
    return rc, cap.err


def _nothing_written(out: Path) -> None:
    assert not out.exists() or not any(out.iterdir()), sorted(out.iterdir())


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_command_exits_2_with_one_line(
    work_set: Path, tmp_path: Path, case: str, capsys
) -> None:
    path, where, text = apply(case, work_set)
    for cmd in DATA_COMMANDS:
        out = tmp_path / f"out-{cmd}"
        rc, err = _cli(cmd, work_set, out, capsys)
        assert rc == 2, (cmd, err)
        assert err.count("\n") == 1 and err.endswith("\n"), (cmd, err)
        assert "Traceback" not in err and str(path) in err and text in err, (cmd, err)
        assert err.startswith(f"bipanto {cmd}: "), err
        _nothing_written(out)


@pytest.mark.parametrize("case", sorted(SET_CASES))
def test_bad_data_set_paths(work_set: Path, tmp_path: Path, case: str, capsys) -> None:
    make, text = SET_CASES[case]
    target = make(work_set)
    with pytest.raises(RecordingError, match=text):
        load_dataset(target)
    for cmd in DATA_COMMANDS:
        out = tmp_path / f"out-{cmd}"
        rc, err = _cli(cmd, target, out, capsys)
        assert rc == 2 and err.count("\n") == 1 and text in err and str(target) in err, err
        _nothing_written(out)


def test_absurd_geometry_is_refused_before_any_allocation(work_set: Path) -> None:
    """10⁶ × 10⁶ cells would need ~10¹³ nodes: the error comes from the size guard, in
    milliseconds and without allocating (tracemalloc peak well under 10 MB)."""
    apply("1e6 x 1e6 cells", work_set)
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(RecordingError, match="exceeds the limit"):
        load_dataset(work_set)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert wall < 2.0 and peak < 10e6, (wall, peak)


def test_all_problems_of_all_recordings_in_one_line(work_set: Path, tmp_path: Path, capsys) -> None:
    apply("eps in metres", work_set)
    (work_set / "S" / "force.csv").write_text("displacement_mm,force_N\n0,0\n1,x\n")
    rc, err = _cli("fit", work_set, tmp_path / "o", capsys)
    assert rc == 2 and err.count("\n") == 1
    assert "X/experiment.toml, key 'specimen.eps_mm'" in err and "S/force.csv, line 3" in err


@pytest.mark.parametrize("case", ["header in m and kN", "toml unclosed string", "1e6 x 1e6 cells"])
def test_real_process_prints_one_line_and_no_traceback(
    work_set: Path, tmp_path: Path, case: str
) -> None:
    """The console entry point in a fresh interpreter (import-time warnings included)."""
    path, _, text = apply(case, work_set)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    p = subprocess.run(
        [*BIPANTO, "loss-surface", str(work_set), "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert p.returncode == 2 and p.stdout == "", p
    assert p.stderr.count("\n") == 1 and str(path) in p.stderr and text in p.stderr, p.stderr
    _nothing_written(out)
