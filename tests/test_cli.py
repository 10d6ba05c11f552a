"""The ``bipanto`` command line: ``simulate`` outputs and one-line user errors.

In-process through ``bipanto.cli.main([...])`` and once end-to-end via
``python -m bipanto.cli``. The CSV must agree with the library (``simulate``) and with
the spec's A1 reference magnitudes; bad arguments exit with status 2, print one line
to stderr and write nothing.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from bipanto import simulate
from bipanto.cli import main

PAPER = ["--k-e", "15.03", "--k-r1", "14.53", "--k-r2", "22.10"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def a1_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    code = main(
        [
            "simulate",
            "A1",
            *PAPER,
            "--max-displacement",
            "50",
            "--steps",
            "20",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    return code, out


def test_simulate_writes_csv_and_png(a1_run):
    code, out = a1_run
    assert code == 0
    header, data = read_csv(out / "force.csv")
    assert header == ["displacement_mm", "force_N"]
    assert data.shape == (20, 2)
    np.testing.assert_allclose(data[:, 0], 2.5 * np.arange(1, 21), rtol=1e-12)
    png = (out / "force.png").read_bytes()
    assert png.startswith(PNG_MAGIC) and len(png) > 1000
    summary = json.loads((out / "result.json").read_text())
    assert summary["complete"] is True and summary["steps"] == 20


def test_simulate_csv_matches_library(a1_run):
    """CSV forces = bipanto.simulate with the same inputs (10 significant digits written),
    and the spec's A1 magnitudes (≈15.3 N at 25 mm, ≈58.6 N at 50 mm) within 1 %."""
    _, out = a1_run
    _, data = read_csv(out / "force.csv")
    ref = simulate("A1", {"k_e": 15.03, "k_r1": 14.53, "k_r2": 22.10}, data[:, 0])
    np.testing.assert_allclose(data[:, 1], ref.force, rtol=1e-8)
    assert data[9, 1] == pytest.approx(15.3, rel=0.01)
    assert data[19, 1] == pytest.approx(58.6, rel=0.01)


def test_size_override_and_no_plot(tmp_path, capsys):
    out = tmp_path / "small"
    code = main(
        [
            "simulate",
            "a2",
            "--rows",
            "2",
            "--cols",
            "3",
            "--steps",
            "3",
            "--max-displacement",
            "3",
            "--no-plot",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    _, data = read_csv(out / "force.csv")
    np.testing.assert_allclose(data[:, 0], [1.0, 2.0, 3.0])
    assert not (out / "force.png").exists()
    assert "3 equilibria" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, match",
    [
        (["simulate", "C9"], "unknown experiment 'C9'"),
        (["simulate", "A1", "--k-e", "-1"], "--k-e must be a positive finite number"),
        (["simulate", "A1", "--k-r1", "0"], "--k-r1 must be a positive finite number"),
        (["simulate", "A1", "--k-r2", "nan"], "--k-r2 must be a positive finite number"),
        (["simulate", "A1", "--k-e", "soft"], "--k-e must be a number"),
        (["simulate", "A1", "--max-displacement", "inf"], "--max-displacement"),
        (["simulate", "A1", "--steps", "0"], "--steps must be >= 1"),
        (["simulate", "A1", "--steps", "2.5"], "--steps must be an integer"),
        (["simulate", "A1", "--rows", "-3"], "--rows must be >= 1"),
        (["simulate", "A1", "--frobnicate"], "unrecognized arguments"),
        (["simulate"], "experiment"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_arguments(tmp_path, capsys, args, match):
    out = tmp_path / "out"
    code = main([*args, "--out", str(out)] if args[0] == "simulate" else args)
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith("\n"), f"not one line: {err!r}"
    assert match in err
    assert not out.exists(), "nothing may be written on a user error"


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("keep me")
    assert main(["simulate", "A1", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not a directory" in err
    assert f.read_text() == "keep me"


def test_version_and_help(capsys):
    import bipanto

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"bipanto {bipanto.__version__}"
    assert main([]) == 2


def test_module_entry_point(tmp_path):
    """``python -m bipanto.cli`` end to end: same files; and a bad call exits 2, one line."""
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "bipanto.cli",
        "simulate",
        "A1",
        *PAPER,
        "--max-displacement",
        "50",
        "--steps",
        "20",
        "--out",
        str(out),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    header, data = read_csv(out / "force.csv")
    assert header == ["displacement_mm", "force_N"] and data.shape == (20, 2)
    np.testing.assert_allclose(data[:, 0], 2.5 * np.arange(1, 21))
    assert (out / "force.png").read_bytes().startswith(PNG_MAGIC)
    bad = tmp_path / "bad"
    p = subprocess.run(
        [sys.executable, "-m", "bipanto.cli", "simulate", "A1", "--steps", "0", "--out", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "--steps" in p.stderr
    assert not bad.exists()
