"""FitResult: every field survives the JSON round trip; the report names the numbers."""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

import pytest

from bipanto.identification import FitResult, fit


@pytest.fixture(scope="module")
def result(tiny) -> FitResult:
    return fit(tiny, "least-squares", train=["X", "S"])


def test_json_round_trip_keeps_every_field(result: FitResult, tmp_path: Path) -> None:
    p = tmp_path / "fit.json"
    result.save(p)
    back = FitResult.load(p)
    for f in fields(FitResult):
        assert getattr(back, f.name) == getattr(result, f.name), f.name
    assert back.to_dict() == result.to_dict()
    assert not list(tmp_path.glob(".*tmp*"))  # atomic write left no temporary file


def test_required_json_keys(result: FitResult, tmp_path: Path) -> None:
    result.save(tmp_path / "fit.json")
    d = json.loads((tmp_path / "fit.json").read_text())
    assert set(d["params"]) == {"k_e", "k_r1", "k_r2"}
    for key in (
        "cost",
        "method",
        "evaluations",
        "wall_s",
        "solves",
        "history",
        "stderr",
        "correlation",
        "noise_N",
    ):
        assert key in d
    assert set(d["per_experiment"]) == {"X", "S"} and "cost" in d["per_experiment"]["X"]
    assert d["test"]["experiments"] == ["P"] and d["test"]["cost"] < 1e-3
    assert len(d["per_experiment"]["X"]["residuals"]) == 20


def test_non_finite_values_round_trip(result: FitResult, tmp_path: Path) -> None:
    d = result.to_dict()
    d["residual_ratio"] = "nan"
    d["stderr"]["k_e"] = "inf"
    r = FitResult.from_dict(d)
    assert math.isnan(r.residual_ratio) and r.stderr["k_e"] == math.inf
    r.save(tmp_path / "x.json")
    json.loads((tmp_path / "x.json").read_text())  # strict JSON (no bare NaN)
    with pytest.raises(ValueError, match="not a bipanto fit result"):
        (tmp_path / "y.json").write_text("{}")
        FitResult.load(tmp_path / "y.json")


def test_report(result: FitResult) -> None:
    text = result.report()
    assert f"{result.values['k_e']:.6g}" in text and "test prediction on P" in text
    assert "correlation" in text and "evaluations" in text
