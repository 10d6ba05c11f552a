"""Blind diagnoses of print defects and a free-form law through :func:`diagnose`.

The data are ``data/defect-*`` and ``data/freeform-saturating`` from
``scripts/make_defects.py``: defects made by a geometry of their own (struts across
fused rhombi, bars split in two with a reduced section), not by the per-cell
factors the search fits, and a pin law ``k (1 + a tanh²(s/s1))`` that no
parametric form has; the truths are ``tests/diagnosis/truth/defect-*.json`` and
``freeform-saturating.json``. Asserted, per the issue: the specimen and the cell
(± 1) and the factor's direction, no defect claimed in clean specimens, base
stiffnesses within 5 %, RMS/σ ≤ 1.2 after the refit, the free-form curve within
its band of the generating law; a specimen without DIC is named as one the
force cannot locate to a cell; DIC vertices lost from ``shapes.csv`` are named
in the diagnosis' warnings. With ``CI=true`` the dense paths are coarser and
four sets run (fused pins, the force-only specimen, the control with vertices
removed, the free form); otherwise all.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from bipanto.diagnosis import Diagnosis, DiagnosisOptions, diagnose

ROOT = Path(__file__).resolve().parents[2]
TRUTH = Path(__file__).resolve().parent / "truth"
CI = os.environ.get("CI", "").lower() == "true"
STEPS = 40 if CI else 60
SETS = ["fused", "forceonly", "none-lost"] + ([] if CI else ["weak", "broken", "clamp", "none"])
#: vertices removed from A1's shapes.csv of the control at 28 mm (``none-lost``)
LOST = [(4, 7), (0, 3)]


def _lose_vertices(src: Path, dst: Path) -> Path:
    """A copy of ``src`` whose A1 shapes.csv lacks the vertices :data:`LOST` at 28 mm."""
    shutil.copytree(src, dst)
    path = dst / "A1" / "shapes.csv"
    lines = path.read_text("utf-8").splitlines()
    head = lines[0].split(",")
    u, i, j = (head.index(k) for k in ("displacement_mm", "row", "col"))

    def lost(line: str) -> bool:
        f = line.split(",")
        return float(f[u]) == 28.0 and (int(f[i]), int(f[j])) in LOST

    path.write_text("\n".join(ln for ln in lines if ln[:1].isalpha() or not lost(ln)) + "\n")
    return dst


@pytest.fixture(scope="module", params=SETS)
def blind(request, tmp_path_factory):
    name = request.param
    truth = json.loads((TRUTH / f"defect-{name.removesuffix('-lost')}.json").read_text("utf-8"))
    data = ROOT / "data" / f"defect-{name.removesuffix('-lost')}"
    if name.endswith("-lost"):
        data = _lose_vertices(data, tmp_path_factory.mktemp("lost") / "defect-none")
    out = tmp_path_factory.mktemp(name) if name in ("fused", "forceonly") else None
    d = diagnose(data, DiagnosisOptions(steps=STEPS), workers=2, out=out)
    return name, truth, d, out


@pytest.mark.slow
def test_defect_located_to_the_cell_with_its_direction(blind):
    name, truth, d, _ = blind
    located = [t for t in truth["defects"] if t["dic"]]
    if not truth["defects"]:
        assert "local_defect" not in d.verdict and d.defects == [], (name, d.defects)
        return
    assert "local_defect" in d.verdict, (name, d.conclusion)
    # the generator has no global effect: a defect must not pass for a law as well
    assert d.verdict == ["local_defect"], (name, d.verdict)
    assert d.improved.physics == d.verdict
    for t in located:
        near = [
            x
            for x in d.defects
            if x["experiment"] == t["experiment"]
            and max(abs(a - b) for a, b in zip(x["cell"], t["cell"])) <= 1
        ]
        assert near, (name, d.defects, t)
        best = max(near, key=lambda x: abs(x["factor"] - 1) / x["stderr"])
        if t["kind"] == "fused":
            assert best["family"] == "pin" and best["factor"] > 1, best
        else:  # a weak or broken bar
            assert best["family"] == "bar" and best["factor"] < 1, best
        assert f"row {t['cell'][0] + 1} of " in best["where"] or best["cell"] != t["cell"]
    # no defect claimed in a clean specimen
    assert {x["experiment"] for x in d.defects} <= {t["experiment"] for t in truth["defects"]}


@pytest.mark.slow
def test_base_stiffnesses_and_noise_floor_after_the_refit(blind):
    name, truth, d, _ = blind
    for k, v in truth["base"].items():
        assert abs(d.improved.params[k] / v - 1) < 0.05, (name, k, d.improved.params[k], v)
    assert d.improved.stats.rms_ratio <= 1.2, (name, d.improved.stats.rms_ratio)


@pytest.mark.slow
def test_force_only_specimen_cannot_be_located(blind):
    name, truth, d, out = blind
    blind_exps = {t["experiment"] for t in truth["defects"] if not t["dic"]}
    findings = d.defect_search["findings"]
    assert {f["experiment"] for f in findings} == blind_exps
    if not blind_exps:
        return
    assert all("cannot locate a defect to a cell" in f["message"] for f in findings)
    assert d.defects == [] and all(x["experiment"] not in blind_exps for x in d.defects)
    report = (out / "report.md").read_text("utf-8")
    assert "cannot locate a defect to a cell" in report and "cannot locate" in d.conclusion


@pytest.mark.slow
def test_outputs_name_the_cell_and_round_trip(blind):
    name, truth, d, out = blind
    if name != "fused":
        return
    (t,) = truth["defects"]
    saved = json.loads((out / "diagnosis.json").read_text("utf-8"))
    (x,) = [x for x in saved["defects"] if x["cell"] == t["cell"]]
    assert set(x) >= {"experiment", "cell", "family", "factor", "stderr"}
    assert isinstance(saved["laws"], list) and isinstance(saved["warnings"], list)
    back = Diagnosis.load(out / "diagnosis.json")
    assert back.defects == d.defects and back.verdict == d.verdict
    assert back.defect_search["accepted"] is True
    report = (out / "report.md").read_text("utf-8")
    rows, cols = (9, 9) if t["experiment"] == "A1" else (7, 11)
    words = (
        f"row {t['cell'][0] + 1} of {rows} counted from the bottom edge, column "
        f"{t['cell'][1] + 1} of {cols} counted from the fixed (left) clamp"
    )
    assert words in report and words in d.conclusion
    fig = f"defects_{t['experiment']}.png"
    assert (out / fig).stat().st_size > 0 and f"]({fig})" in report


@pytest.mark.slow
def test_lost_dic_vertices_are_named_in_the_diagnosis(blind):
    name, truth, d, _ = blind
    lost = {e: t["missing_vertices_at_mm"] for e, t in truth["experiments"].items()
            if t.get("missing_vertices_at_mm")}  # fmt: skip
    if name.endswith("-lost"):
        lost = {"A1": {"28": [list(v) for v in sorted(LOST)]}}
    for exp, frames in lost.items():
        for u, vs in frames.items():
            (line,) = [w for w in d.warnings if w.startswith(f"{exp} shapes.csv")]
            assert f"{len(vs)} of 100 vertices missing at {u} mm" in line, line
            assert f"({vs[0][0]}, {vs[0][1]})" in line
    if not lost:
        assert d.warnings == []


@pytest.fixture(scope="module")
def saturating(tmp_path_factory):
    truth = json.loads((TRUTH / "freeform-saturating.json").read_text("utf-8"))
    out = tmp_path_factory.mktemp("freeform")
    d = diagnose(ROOT / "data" / "freeform-saturating", DiagnosisOptions(steps=STEPS), workers=2,
                 out=out)  # fmt: skip
    return truth, d, out


@pytest.mark.slow
def test_free_form_law_within_its_band_of_the_generating_law(saturating):
    truth, d, out = saturating
    assert "local_defect" not in d.verdict
    (law,) = [x for x in d.laws if x["family"] == "pins"]
    s, k, band = (np.asarray(law[f]) for f in ("strain", "stiffness", "band"))
    t = truth["law"]
    generating = truth["base"]["k_r1"] * (1 + t["a"] * np.tanh(s / t["s1"]) ** 2)
    assert np.all(np.abs(k - generating) <= band), np.abs(k - generating) / band
    inner = s <= 0.8 * s[-1]
    assert np.all(band[inner] <= 0.35 * k[inner])  # not vacuous
    assert np.all(np.diff(k) >= 0)
    assert law["rms_ratio"] <= 1.2
    for kname, v in truth["base"].items():  # the free form's own fit
        assert abs(law["params"][kname] / v - 1) < 0.05, (kname, law["params"][kname])
    report = (out / "report.md").read_text("utf-8")
    assert "## Free-form laws" in report and "](law_pins.png)" in report
    assert (out / "law_pins.png").stat().st_size > 0
