"""``bipanto simulate --cycles`` / ``--history``: outputs and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bipanto.cli import main
from bipanto.experiments.validation import read_force

SMALL = ["--rows", "2", "--cols", "3", "--no-plot", "--quiet"]


def test_cycles_write_a_valid_cyclic_force_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    args = ["simulate", "A1", "--cycles", "4,8", "--plastic-pins", "1,3", "--out", str(out)]
    rc = main(args + SMALL)
    text = capsys.readouterr().out
    assert rc == 0 and "cycle 2: peak 8 mm" in text
    P: list = []
    u, f, t = read_force(out / "force.csv", P)
    assert not P and t is not None
    summary = json.loads((out / "result.json").read_text())
    assert len(summary["cycles"]) == 2 and summary["cycles"][1]["dissipated_mJ"] > 0
    assert np.isclose(summary["cycles"][1]["residual_mm"], u[-1])
    assert abs(f[-1]) < 1e-5 * np.abs(f).max()  # ends unloaded at zero force


def test_history_file_is_followed(tmp_path: Path, capsys) -> None:
    h = tmp_path / "h.csv"
    h.write_text("displacement_mm\n1\n2\n3\n2\n1\n2\n4\n")
    out = tmp_path / "out"
    rc = main(["simulate", "A1", "--history", str(h), "--out", str(out)] + SMALL)
    capsys.readouterr()
    assert rc == 0
    P: list = []
    u, _, _ = read_force(out / "force.csv", P)
    np.testing.assert_allclose(u, [1, 2, 3, 2, 1, 2, 4])


def test_bad_cycle_options_exit_2_with_one_line(tmp_path: Path, capsys) -> None:
    h = tmp_path / "h.csv"
    h.write_text("displacement_mm\n1\nabc\n")
    cases = [
        (["--cycles", "10,5"], "strictly increasing"),
        (["--cycles", "10,x"], "--cycles"),
        (["--plastic-pins", "1", "--cycles", "4"], "--plastic-pins must be YIELD,HARDENING"),
        (["--history", str(h)], f"{h}, line 3"),
        (["--history", str(tmp_path / "none.csv")], "file is missing"),
    ]
    for extra, text in cases:
        rc = main(["simulate", "A1", "--out", str(tmp_path / "o")] + SMALL + extra)
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and text in err, (extra, err)
