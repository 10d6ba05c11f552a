"""The proof, blind: diagnoses of the open-world sets (issue: open-world diagnosis I).

The data are ``data/openworld-*`` from ``scripts/make_openworld.py``: every
effect in a formulation of its own, different from the fitted candidates (a
sampled penalty contact with another distance, power-law, tanh and cosh
spring laws, a smooth toe instead of the kinked slack map, a post-hoc clamp
map, three bars broken at one displacement), with noise and irregular
sampling. The reference values are the generating truths, kept out of the
data: ``tests/diagnosis/truth/openworld-*.json`` (``expected_candidates``,
``base``, per-test ``u_slack_mm``/``f_offset_N``, the event's ``unexplained``).

Asserted, per the issue: the named effects and only those; base stiffnesses
within 5 %; RMS/σ ≤ 1.2 where the effect is modelled; the paper's cost below
the baseline's when something is named; a located ``unexplained`` entry where
it is not modelled. With ``CI=true`` the dense paths are coarser (the full
runs are ``benchmarks/bench_diagnose.py --openworld``, results in
docs/benchmarks.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bipanto.diagnosis import DiagnosisOptions, diagnose

ROOT = Path(__file__).resolve().parents[2]
TRUTH = Path(__file__).resolve().parent / "truth"
SETS = sorted(p.name.removeprefix("openworld-") for p in (ROOT / "data").glob("openworld-*"))
STEPS = 40 if os.environ.get("CI", "").lower() == "true" else 50
NOISE_FLOOR = 1.2
STIFFNESS_TOL = 0.05


@pytest.fixture(scope="module", params=SETS)
def blind(request):
    name = request.param
    truth = json.loads((TRUTH / f"openworld-{name}.json").read_text("utf-8"))
    d = diagnose(ROOT / "data" / f"openworld-{name}", DiagnosisOptions(steps=STEPS), workers=2)
    return name, truth, d


@pytest.mark.slow
def test_names_the_effects_and_only_those(blind):
    name, truth, d = blind
    assert sorted(d.verdict) == sorted(truth["expected_candidates"]), (name, d.conclusion)
    assert d.improved.physics == d.verdict
    if truth["expected_candidates"]:
        assert d.improved.cost < d.baseline.cost  # the paper's cost improves too


@pytest.mark.slow
def test_base_stiffnesses_and_noise_floor(blind):
    name, truth, d = blind
    for k, v in truth["base"].items():
        assert abs(d.improved.params[k] / v - 1) < STIFFNESS_TOL, (name, k, d.improved.params[k])
    if truth["unexplained"] is None:  # every effect is modelled
        assert d.improved.stats.rms_ratio <= NOISE_FLOOR, name
        assert d.unexplained == [] and d.partial == []


@pytest.mark.slow
def test_instrument_values_per_test(blind):
    name, truth, d = blind
    if (
        "slack" not in truth["expected_candidates"]
        and "force_offset" not in (truth["expected_candidates"])
    ):
        assert d.instrument == {}
        return
    for exp, t in truth["experiments"].items():
        got = d.instrument[exp]
        if "slack" in truth["expected_candidates"]:
            assert abs(got["u_slack"] - t["u_slack_mm"]) < 0.2, (exp, got)
        if "force_offset" in truth["expected_candidates"]:
            assert abs(got["f_offset"] - t["f_offset_N"]) < 0.03, (exp, got)


@pytest.mark.slow
def test_unmodelled_effect_is_located(blind):
    name, truth, d = blind
    where = truth["unexplained"]
    if where is None:
        return
    hits = [u for u in d.unexplained if u["experiment"] == where["experiment"]]
    assert hits, d.unexplained
    assert any(u["from_mm"] - 1.0 <= where["at_mm"] <= u["to_mm"] + 1.0 for u in hits), hits
    assert any("drop" in u["signal"] for u in hits)
    assert "not among the candidates" in d.conclusion
    assert f"{where['experiment']} " in d.conclusion
