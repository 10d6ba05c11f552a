"""``bipanto fit`` and ``bipanto loss-surface`` on small data sets."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

from bipanto.cli import main


def test_fit_writes_json_and_plots(tiny_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "fit"
    rc = main(
        ["fit", str(tiny_dir), "--method", "least-squares", "--out", str(out), "--quiet", "--svg"]
    )
    assert rc == 0, capsys.readouterr().err
    d = json.loads((out / "fit.json").read_text())
    assert d["method"] == "least-squares" and set(d["params"]) == {"k_e", "k_r1", "k_r2"}
    assert abs(d["params"]["k_r2"] / 30.0 - 1) < 1e-3
    assert set(d["per_experiment"]) == {"P", "S", "X"}
    assert d["evaluations"] >= 2 and d["wall_s"] > 0 and d["cost"] < 1e-4
    for f in ("fit_curves.png", "fit_curves.svg", "history.png", "checkpoint.jsonl"):
        assert (out / f).stat().st_size > 0, f
    assert "K =" in capsys.readouterr().out


def test_fit_train_test_split(tiny_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "tt"
    assert (
        main(
            [
                "fit",
                str(tiny_dir),
                "--train",
                "X,P",
                "--start",
                "k_e=15,k_r1=15,k_r2=25",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    d = json.loads((out / "fit.json").read_text())
    assert set(d["per_experiment"]) == {"X", "P"}
    assert d["test"]["experiments"] == ["S"] and d["test"]["per_experiment"]["S"]["cost"] < 1e-3
    assert d["start"] == {"k_e": 15.0, "k_r1": 15.0, "k_r2": 25.0}


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--start", "20,x,50"], "not a number"),
        (["--start", "20,10,50,7"], "more values"),
        (["--train", "X,Q"], "unknown experiment"),
        (["--fix", "k_q"], "unknown parameter"),
        (["--workers", "0"], "--workers"),
        (["--method", "bfgs"], "invalid choice"),
    ],
)
def test_fit_user_errors_exit_2_with_one_line(tiny_dir, tmp_path, capsys, args, expect) -> None:
    rc = main(["fit", str(tiny_dir), "--out", str(tmp_path / "o"), "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2 and expect in err and err.count("\n") == 1, err


def test_fit_rejects_a_bad_data_set_before_fitting(tiny_dir, tmp_path, capsys) -> None:
    bad = tmp_path / "bad"
    shutil.copytree(tiny_dir, bad)
    (bad / "S" / "force.csv").write_text("displacement_mm,force_N\n0,0\n1,oops\n")
    rc = main(["fit", str(bad), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "S/force.csv, line 3" in err and "'oops' is not a number" in err
    assert not (tmp_path / "o" / "checkpoint.jsonl").exists()


def test_dask_option_without_dask_is_a_clear_error(tiny_dir, tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    rc = main(
        [
            "fit",
            str(tiny_dir),
            "--dask",
            "tcp://127.0.0.1:1",
            "--out",
            str(tmp_path / "o"),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "pip install" in err and err.count("\n") == 1, err


def test_loss_surface_writes_json_csv_png(tiny_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "ls"
    rc = main(
        [
            "loss-surface",
            str(tiny_dir),
            "--params",
            "12,18,30",
            "--span",
            "0.2",
            "--n",
            "3",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    d = json.loads((out / "loss_surface.json").read_text())
    K = d["cost"]
    assert min(min(row) for row in K) == K[1][1] < 1e-4  # the generating β is the minimum
    assert d["line_cost"][1] == K[1][1] and d["x"][1] == 18.0 and d["y"][1] == 30.0
    rows = (out / "loss_surface.csv").read_text().splitlines()
    assert rows[0] == "kind,k_e,k_r1,k_r2,K" and len(rows) == 1 + 9 + 3
    assert (out / "loss_surface.png").stat().st_size > 0
    # a rerun replays the checkpoint
    assert (
        main(
            [
                "loss-surface",
                str(tiny_dir),
                "--params",
                "12,18,30",
                "--span",
                "0.2",
                "--n",
                "3",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    assert "12 evaluations (12 replayed)" in capsys.readouterr().out


def _wrapped_interrupt() -> None:
    """What numba's cache unpickling makes of a SIGTERM arriving inside it."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as err:
        raise SystemError("_numba_unpickle returned a result with an exception set") from err


def _plain_interrupt() -> None:
    raise KeyboardInterrupt


@pytest.mark.parametrize("body", [_wrapped_interrupt, _plain_interrupt])
def test_an_interrupt_in_any_wrapping_stops_cleanly(tmp_path: Path, capsys, body) -> None:
    """SIGTERM raises KeyboardInterrupt in the handler; wherever C code wraps it (seen in CI:
    a SystemError from numba), the command still ends as interrupted (exit 130, one line
    naming the checkpoint), not with a traceback."""
    from bipanto.cli.run import guarded as _guarded

    assert _guarded("fit", tmp_path, "checkpoint.jsonl", body) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "checkpoint.jsonl" in err and len(err.splitlines()) == 1


def test_other_errors_are_not_taken_for_interrupts(tmp_path: Path) -> None:
    from bipanto.cli.run import guarded as _guarded

    def body() -> int:
        raise SystemError("a genuine bug")

    with pytest.raises(SystemError, match="genuine bug"):
        _guarded("fit", tmp_path, "checkpoint.jsonl", body)
