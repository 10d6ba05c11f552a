"""The proof: blind diagnoses of data with one concealed effect (or none).

Reference values are the generating truths, kept out of the data directories:
``tests/diagnosis/truth/<set>.json`` written by ``scripts/make_concealed.py``
(committed sets), or the :class:`~bipanto.synthetic.concealed.Concealment` of a
test (sets generated here with other seeds, strengths, stiffnesses and
experiments). Every effect is generated differently from the candidate that is
fitted (penalty vs barrier contact with another contact distance, exponential
vs cubic bar law, post-hoc clamp map vs augmented series spring), so passing
is not reproducing the generator. Runtime: two experiments per diagnosis, the
committed sets with all four candidates, the variations with the true effect
and its most confusable rival.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bipanto.diagnosis import DiagnosisOptions, diagnose
from bipanto.experiments.recordings import load_dataset
from bipanto.synthetic.concealed import Concealment, make_dataset

ROOT = Path(__file__).resolve().parents[2]
TRUTH = Path(__file__).resolve().parent / "truth"
#: committed set -> experiments diagnosed (two, to keep the suite short)
SUBSETS = {
    "contact": ("A1", "B1"),
    "stiffening": ("A1", "A3"),
    "clamp": ("A1", "A2"),
    "none": ("B1", "A3"),
}
STEPS = 50
NOISE_FLOOR = 1.3  # RMS residual / σ of the refit
STIFFNESS_TOL = 0.04  # relative error of the recovered base stiffnesses


def _truth(name: str) -> Concealment:
    return Concealment.from_dict(json.loads((TRUTH / f"{name}.json").read_text("utf-8")))


@pytest.fixture(scope="module", params=list(SUBSETS))
def committed(request, tmp_path_factory):
    name = request.param
    ds = load_dataset(ROOT / "data" / f"concealed-{name}").subset(SUBSETS[name])
    out = tmp_path_factory.mktemp(name) if name == "contact" else None
    d = diagnose(ds, DiagnosisOptions(steps=STEPS), workers=2, out=out)
    return name, _truth(name), d, out


def _expected(effect: str) -> list[str]:
    return [] if effect == "none" else [effect]


@pytest.mark.slow
def test_names_the_concealed_effect_first(committed):
    name, truth, d, _ = committed
    if truth.effect == "none":
        assert d.verdict == [] and not d.mismatches
        assert not any(c.accepted for c in d.candidates)
        assert d.improved.physics == []
    else:
        assert d.verdict == _expected(truth.effect)  # that one, and only that
        assert d.candidates[0].physics == truth.effect  # also ranked first
        assert d.baseline.stats.rms_ratio > 3  # the effect is far beyond noise


@pytest.mark.slow
def test_refit_reaches_the_noise_floor(committed):
    _, _, d, _ = committed
    assert d.improved.stats.rms_ratio < NOISE_FLOOR
    for name, s in d.improved.stats.per_experiment.items():
        assert s["rms_ratio"] < NOISE_FLOOR, name
        assert abs(s["sigma_N"] / 0.025 - 1) < 0.12  # generated with σ = 25 mN


@pytest.mark.slow
def test_base_stiffnesses_are_recovered(committed):
    _, truth, d, _ = committed
    for k, v in truth.base.items():
        assert abs(d.improved.params[k] / v - 1) < STIFFNESS_TOL, (k, d.improved.params[k], v)
    extra = {
        "self_contact": ("t_c", "thickness", 0.1),
        "clamp_compliance": ("k_clamp", "k_clamp", 0.05),
    }
    if truth.effect in extra:
        p, s, tol = extra[truth.effect]
        assert abs(d.improved.params[p] / truth.settings[s] - 1) < tol


@pytest.mark.slow
@pytest.mark.parametrize("committed", ["contact"], indirect=True)
def test_report_files(committed):
    name, _, d, out = committed
    report = (out / "report.md").read_text(encoding="utf-8")
    for part in (
        "## Cost per experiment, before and after",
        "force_curves.png",
        "residuals.png",
        "shape_worst.png",
        "t_c",
        d.conclusion,
    ):
        assert part in report
    data = json.loads((out / "diagnosis.json").read_text(encoding="utf-8"))
    assert data["verdict"] == ["self_contact"]
    assert data["candidates"][0]["accepted"] is True
    assert data["improved"]["cost"] < data["baseline"]["cost"] / 10
    assert any(m["experiment"] == "B1" for m in data["mismatches"])


#: generated here: other seeds, strengths, base stiffnesses and experiments
VARIATIONS = {
    "thicker contact": (
        Concealment(
            "self_contact",
            {"k_e": 12.5, "k_r1": 17.5, "k_r2": 21.0},
            {"thickness": 0.9, "k_c": 100.0},
            experiments=("B1", "A3"),
            seed=7,
        ),
        ["self_contact", "nonlinear_extension"],
    ),
    "milder stiffening": (
        Concealment(
            "nonlinear_extension",
            {"k_e": 17.5, "k_r1": 12.4, "k_r2": 23.0},
            {"c_e": 1.0, "strain_scale": 0.04},
            experiments=("A1", "B1"),
            seed=8,
        ),
        ["nonlinear_extension", "clamp_compliance"],
    ),
    "stiffer, slightly nonlinear clamp": (
        Concealment(
            "clamp_compliance",
            {"k_e": 13.0, "k_r1": 16.5, "k_r2": 21.5},
            {"k_clamp": 20.0, "beta": 0.02},
            experiments=("A1", "A3"),
            seed=9,
        ),
        ["clamp_compliance", "nonlinear_extension"],
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize(
    # one diagnosis each, nothing shared: each its own work unit of the parallel suite
    "case",
    [pytest.param(c, marks=pytest.mark.xdist_group(f"variation {c}")) for c in VARIATIONS],
)
def test_variations_are_diagnosed(case):
    truth, candidates = VARIATIONS[case]
    d = diagnose(make_dataset(truth), DiagnosisOptions(steps=STEPS), candidates=candidates,
                 workers=2)  # fmt: skip
    assert d.verdict[:1] == [truth.effect]
    assert d.improved.stats.rms_ratio < NOISE_FLOOR
    for k, v in truth.base.items():
        assert abs(d.improved.params[k] / v - 1) < STIFFNESS_TOL, (k, d.improved.params[k], v)
