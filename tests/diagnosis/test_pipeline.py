"""The diagnosis pipeline on data the baseline explains: failures, CLI, JSON schema.

``data/paper-synthetic`` was made with the baseline model itself (its README),
so a diagnosis of it must accept nothing and say that no physics is missing.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bipanto.cli import main
from bipanto.diagnosis import NO_PHYSICS_NEEDED, Diagnosis, diagnose
from bipanto.experiments.recordings import load_dataset

DATA = Path(__file__).resolve().parents[2] / "data" / "paper-synthetic"


@dataclass(frozen=True)
class BrokenSpec:
    """A candidate whose model raises (stands in for any broken extension)."""

    name: str = "broken_physics"

    @property
    def parameters(self) -> tuple[str, ...]:
        return ("k_e", "k_r1", "k_r2", "c_x")

    @property
    def extra_defaults(self) -> dict[str, tuple[float, float, float]]:
        return {"c_x": (1.0, 0.0, 10.0)}

    def simulate(self, experiment, params, displacements, sensitivities=False, options=None):
        raise RuntimeError("extension not implemented for this specimen")


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """Two cheap tests of the baseline's own data (B2, A2)."""
    root = tmp_path_factory.mktemp("ps") / "paper-small"
    for name in ("A2", "B2"):
        shutil.copytree(DATA / name, root / name)
    return root


def test_failed_candidate_is_reported_and_the_others_run(small):
    d = diagnose(load_dataset(small), candidates=[BrokenSpec(), "nonlinear_rotation"], workers=1)
    broken = d.candidate("broken_physics")
    assert not broken.ok and "not implemented" in broken.failure
    assert d.candidates[-1].physics == "broken_physics"  # failed ones last
    # the rotation law is refitted only if its score is significant at α; either way
    # it is not accepted on data of the baseline model itself
    scr = {s.physics: s for s in d.screening}
    refitted = [c for c in d.candidates if c.physics == "nonlinear_rotation"]
    assert refitted or scr["nonlinear_rotation"].p_value >= 0.01
    assert all(c.ok and not c.accepted for c in refitted)
    assert d.verdict == [] and d.improved.physics == []
    assert d.unexplained == [] and d.instrument == {}
    assert [s["step"] for s in d.steps] == [0]  # nothing added
    assert "broken_physics" in d.conclusion
    assert "not implemented" in scr["broken_physics"].failure
    # the baseline is the generating model: residuals at the noise floor
    assert 0.85 < d.baseline.stats.rms_ratio < 1.15


def test_cli_says_the_baseline_fits_to_noise(small, tmp_path, capsys):
    out = tmp_path / "diag"
    code = main(
        [
            "diagnose",
            str(small),
            "--out",
            str(out),
            "--candidates",
            "nonlinear_extension,clamp_compliance",
            "--quiet",
        ]
    )
    cap = capsys.readouterr()
    assert code == 0
    assert NO_PHYSICS_NEEDED in cap.out
    d = json.loads((out / "diagnosis.json").read_text(encoding="utf-8"))
    # schema of the issue: baseline, mismatches, candidates (best first), verdict, improved
    assert set(d["baseline"]["params"]) == {"k_e", "k_r1", "k_r2"}
    assert np.isfinite(d["baseline"]["cost"])
    assert d["verdict"] == [] and d["mismatches"] == []
    assert d["improved"]["params"] == d["baseline"]["params"]
    # both candidates screened at the baseline; refitted only where the score is
    # significant at α, and never accepted on the baseline's own data
    assert {s["physics"] for s in d["screening"]} == {"nonlinear_extension", "clamp_compliance"}
    for c in d["candidates"]:
        assert {"physics", "cost", "criterion", "accepted", "params", "step"} <= set(c)
        assert not c["accepted"]
    refitted = {c["physics"] for c in d["candidates"]}
    assert all(s["p_value"] >= 0.01 for s in d["screening"] if s["physics"] not in refitted)
    assert d["steps"][0]["added"] == "" and len(d["steps"]) == 1
    assert d["instrument"] == {} and d["unexplained"] == [] and d["improved"]["physics"] == []
    # the defect search ran on the final model and found nothing (the baseline's data)
    assert d["defects"] == [] and d["defect_search"]["accepted"] is False
    assert d["defect_search"]["findings"] == [] and d["warnings"] == [] and d["laws"] == []
    report = (out / "report.md").read_text(encoding="utf-8")
    assert NO_PHYSICS_NEEDED in report and "force_curves.png" in report
    assert (out / "force_curves.png").stat().st_size > 1000
    assert (out / "residuals.png").stat().st_size > 1000
    # round trip
    back = Diagnosis.load(out / "diagnosis.json")
    assert back.to_dict() == d


def test_cli_user_errors_are_one_line(small, tmp_path, capsys):
    code = main(["diagnose", str(small), "--out", str(tmp_path / "x"), "--candidates", "friction"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown candidate" in err and err.count("\n") == 1
    code = main(["diagnose", str(tmp_path / "missing"), "--out", str(tmp_path / "y")])
    err = capsys.readouterr().err
    assert code == 2 and "does not exist" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_cli_switches_the_defect_search_and_free_forms_off(small, tmp_path, capsys):
    out = tmp_path / "off"
    args = ["diagnose", str(small), "--out", str(out), "--candidates", "force_offset"]
    code = main([*args, "--no-defects", "--no-freeform", "--no-figures", "--quiet"])
    assert code == 0
    d = json.loads((out / "diagnosis.json").read_text(encoding="utf-8"))
    assert d["settings"]["defects"] is False and d["settings"]["freeform"] is False
    assert d["defect_search"] == {} and d["defects"] == [] and d["laws"] == []
    assert "defect search" not in d["stages"] and "## Local defects" not in capsys.readouterr().out
