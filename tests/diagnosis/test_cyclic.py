"""Diagnosis of loading–unloading records (bipanto.diagnosis.cyclic).

* cycle signatures of a hand-made bilinear loop (elastic slope 2 N/mm to 8 N,
  then 0.5 N/mm to 10 mm, elastic unloading at 2 N/mm): residual displacement
  4.5 mm, loop area 73 − 30.25 = 42.75 mJ, unloading/loading slope 4;
* plasticity on monotone records: refused with the note that they cannot tell
  plasticity from elastic softening, and the monotone report says so;
* the proof, blind: the diagnosis of ``data/cyclic-{plastic-pins,plastic-bars,
  elastic}`` (Bouc–Wen hysteresis, not the fitted return mapping;
  ``scripts/make_cyclic.py``) names the generating effect (none for the
  control) and recovers the truth of ``tests/diagnosis/truth/cyclic-*.json``:
  yield value within 15 %, hardening within 30 %, base stiffnesses within 10 %.

Under ``CI=true`` the blind diagnoses use a coarser path (35 points per
``u_max``) and A1 alone where it suffices (:data:`SUBSETS`); the full form (A1
and A2, 50 points, the defaults) is ``benchmarks/bench_cycles.py --diagnose``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from bipanto.diagnosis import diagnose
from bipanto.diagnosis.cyclic import MONOTONE_NOTE, signatures
from bipanto.diagnosis.pipeline import DiagnosisError, DiagnosisOptions
from bipanto.experiments.recordings import load_dataset
from bipanto.physics.plasticity import PLASTIC_PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
TRUTH = Path(__file__).resolve().parent / "truth"
CI = os.environ.get("CI", "").lower() == "true"
#: CI: the records a set needs (A1 alone does not separate k_r2 from yielding bars: a CI
#: run on A1 alone found k_r2 17 % low); full form: both
SUBSETS = {"plastic-pins": ("A1",), "plastic-bars": ("A1", "A2"), "elastic": ("A1",)}
STEPS = 70 if CI else 100  # diagnose(steps=...): cycle paths get steps // 2 points per u_max
FAMILY = {"plasticity": "pin", "plasticity_bars": "bar"}


def test_signatures_of_a_bilinear_loop() -> None:
    u_up = np.linspace(0, 10, 1001)
    f_up = np.where(u_up <= 4, 2 * u_up, 8 + 0.5 * (u_up - 4))
    u_dn = np.linspace(10, 4.5, 551)[1:]
    f_dn = 11 - 2 * (10 - u_dn)
    u_re = np.linspace(4.5, 12, 751)[1:]
    f_re = np.minimum(2 * (u_re - 4.5), 11 + 0.5 * (u_re - 10))
    u, f = np.r_[u_up, u_dn, u_re], np.r_[f_up, f_dn, f_re]
    (s,) = signatures(u, f)
    assert s.peak_mm == pytest.approx(10) and s.peak_N == pytest.approx(11)
    assert s.residual_mm == pytest.approx(4.5)
    assert s.loop_mJ == pytest.approx(42.75, rel=1e-9)
    assert s.slope_ratio == pytest.approx(4.0, rel=1e-9)


def test_monotone_records_cannot_tell_plasticity() -> None:
    ds = load_dataset(ROOT / "data" / "paper-synthetic").subset(["A2"])
    with pytest.raises(DiagnosisError, match="cannot tell plasticity from elastic softening"):
        diagnose(ds, candidates=["plasticity"])
    assert "without unloading" in MONOTONE_NOTE


@pytest.fixture(scope="module", params=["plastic-pins", "plastic-bars", "elastic"])
def blind(request, tmp_path_factory):
    name = request.param
    ds = load_dataset(ROOT / "data" / f"cyclic-{name}")
    ds = ds.subset(list(SUBSETS[name])) if CI else ds
    out = tmp_path_factory.mktemp(name)
    # the records unload: the cyclic diagnosis
    d = diagnose(ds, DiagnosisOptions(steps=STEPS), out=out, workers=2)
    truth = json.loads((TRUTH / f"cyclic-{name}.json").read_text("utf-8"))
    return d, truth, out


@pytest.mark.slow
def test_names_the_effect(blind) -> None:
    d, truth, _ = blind
    effect = truth["effect"]
    assert d.verdict == ([] if effect == "none" else [effect]), d.conclusion
    assert d.improved.physics == (effect if effect != "none" else "baseline")
    if effect == "none":
        assert d.fits_to_noise
        assert all(not c.accepted for c in d.candidates)


@pytest.mark.slow
def test_recovers_the_truth(blind) -> None:
    d, truth, _ = blind
    p = d.improved.params
    for k, v in truth["base"].items():
        assert p[k] == pytest.approx(v, rel=0.10), k
    if truth["effect"] != "none":
        y, h = PLASTIC_PARAMETERS[FAMILY[truth["effect"]]]
        assert p[y] == pytest.approx(truth["params"][y], rel=0.15)
        assert p[h] == pytest.approx(truth["params"][h], rel=0.30)


@pytest.mark.slow
def test_signatures_and_outputs(blind) -> None:
    d, truth, out = blind
    for e in d.experiments:
        meas = d.signatures["measured"][e]
        want = truth["cycles"][e]["residual_mm"]
        np.testing.assert_allclose([s.residual_mm for s in meas], want, atol=0.3)
        base = d.signatures["baseline"][e]
        assert max(abs(s.residual_mm) for s in base) < 0.05  # elastic: back to zero force at 0
        if truth["effect"] != "none":
            fit = d.signatures[truth["effect"]][e]
            # the fitted law reproduces the last (largest) cycle's residual displacement
            assert fit[-1].residual_mm == pytest.approx(want[-1], rel=0.15)
            assert meas[-1].slope_ratio > 1.2 and meas[-1].loop_mJ > 10
    for f in ("report.md", "diagnosis.json", "hysteresis.png", "residual_displacement.png"):
        assert (out / f).stat().st_size > 0
    assert (out / "hysteresis.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((out / "diagnosis.json").read_text("utf-8"))
    assert saved["verdict"] == d.verdict and "signatures" in saved
