"""``bipanto multistart`` and ``bipanto bootstrap`` on a small data set."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from bipanto.cli import main

from ._data import TINY, make, with_noise


@pytest.fixture(scope="module")
def pair_dir(tmp_path_factory) -> Path:
    ds = with_noise(make(TINY[:2], 150, False), 0.025, 0.0, seed=3)
    return ds.save(tmp_path_factory.mktemp("pair") / "set")


def test_multistart_writes_json_csv_png_and_resumes(pair_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "ms"
    args = [
        "multistart",
        str(pair_dir),
        "--n",
        "3",
        "--seed",
        "2",
        "--box",
        "3",
        "--out",
        str(out),
        "--quiet",
        "--svg",
    ]
    assert main(args) == 0, capsys.readouterr().err
    first = capsys.readouterr().out
    assert "multi-start (least-squares, 3 starts, seed 2" in first and "minimum 0" in first
    d = json.loads((out / "multistart.json").read_text())
    assert d["n_starts"] == 3 and d["box"] == 3.0 and len(d["starts"]) == 3
    assert abs(d["best_params"]["k_r2"] / 30 - 1) < 0.02
    rows = list(csv.DictReader((out / "multistart.csv").open()))
    assert len(rows) == 3 and {"start_k_e", "k_e", "K", "minimum"} <= set(rows[0])
    for f in ("multistart.png", "multistart.svg", "multistart.checkpoint.jsonl"):
        assert (out / f).stat().st_size > 0, f
    assert main(args) == 0  # rerun: every fit replayed, the same file apart from wall times
    again = json.loads((out / "multistart.json").read_text())
    assert {k: v for k, v in again.items() if k != "wall_s"} == {
        k: v for k, v in d.items() if k != "wall_s"
    }


def test_bootstrap_fits_first_then_resamples(pair_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "bs"
    rc = main(
        [
            "bootstrap",
            str(pair_dir),
            "--n",
            "3",
            "--seed",
            "0",
            "--noise",
            "0.025",
            "--start",
            "15,15,25",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert text.startswith("fit (least-squares")
    assert "bootstrap (least-squares, 3 replicates" in text
    fit = json.loads((out / "fit.json").read_text())
    d = json.loads((out / "bootstrap.json").read_text())
    assert d["params"] == fit["params"] and d["noise_N"] == {"S": 0.025, "X": 0.025}
    assert d["used"] == 3 and set(d["std"]) == set(d["stderr_jacobian"]) == {"k_e", "k_r1", "k_r2"}
    assert (out / "bootstrap.png").stat().st_size > 0
    assert len((out / "bootstrap.csv").read_text().splitlines()) == 4


@pytest.mark.parametrize(
    "cmd, args, expect",
    [
        ("multistart", ["--box", "1"], "--box must be a finite factor > 1"),
        ("multistart", ["--n", "0"], "--n must be >= 1"),
        ("multistart", ["--seed", "-1"], "--seed must be >= 0"),
        ("multistart", ["--center", "1,x,3"], "not a number"),
        ("multistart", ["--fix", "k_q"], "unknown parameter(s) k_q"),
        ("multistart", ["--workers", "0"], "--workers must be >= 1"),
        ("bootstrap", ["--noise", "loud"], "--noise must be 'estimated'"),
        ("bootstrap", ["--noise", "-0.1"], "--noise must be 'estimated'"),
        ("bootstrap", ["--params", "12,18"], "--params lacks k_r2"),
        ("bootstrap", ["--shape-weight", "1"], "--shape-weight must be 0"),
        ("bootstrap", ["--method", "bfgs"], "invalid choice"),
    ],
)
def test_user_errors_exit_2_with_one_line_and_write_nothing(
    pair_dir, tmp_path, capsys, cmd, args, expect
) -> None:
    out = tmp_path / "o"
    rc = main([cmd, str(pair_dir), "--out", str(out), "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and err.count("\n") == 1, err
    assert not out.exists()


def test_a_checkpoint_of_another_sweep_is_a_one_line_error(pair_dir, tmp_path, capsys) -> None:
    out = tmp_path / "o"
    assert main(["multistart", str(pair_dir), "--n", "1", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    rc = main(
        [
            "multistart",
            str(pair_dir),
            "--n",
            "1",
            "--method",
            "nelder-mead",
            "--max-evaluations",
            "5",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "different multi-start sweep" in err and err.count("\n") == 1, err
