"""Blind free-form law on ``data/freeform-saturating`` (generator: ``scripts/make_defects.py``).

The pins there stiffen and saturate, tangent stiffness ``k (1 + a tanh²(s/s1))``
(``tests/diagnosis/truth/freeform-saturating.json``), a shape none of the
parametric forms has; the free form is a monotone cubic spline. With ``CI=true``
the reduced form solves on coarser paths (20 increments) and chooses between 1 and
2 intervals (3 otherwise).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from bipanto import PAPER_PARAMS
from bipanto.diagnosis.defects import fit_freeform
from bipanto.experiments.recordings import load_dataset
from bipanto.identification.cost import DenseSettings
from bipanto.identification.optimize import fit
from bipanto.identification.stats import estimate_noise

ROOT = Path(__file__).resolve().parents[2]
CI = os.environ.get("CI") == "true"


@pytest.fixture(scope="module")
def law():
    ds = load_dataset(ROOT / "data" / "freeform-saturating")
    steps = 20 if CI else 40
    truth = json.loads((ROOT / "tests/diagnosis/truth/freeform-saturating.json").read_text())
    sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
    settings = DenseSettings(sigma, steps=steps)
    base = fit(ds, "levenberg-marquardt", dict(PAPER_PARAMS), settings=settings)
    intervals = (1, 2) if CI else (1, 2, 3)
    ff = fit_freeform(ds, "pins", sigma, base, intervals=intervals, steps=steps)
    return truth, base, ff


def test_baseline_misses_and_free_form_reaches_the_noise(law):
    truth, base, ff = law
    assert base.statistics.rms_ratio > 2.0  # the Hookean model cannot follow the law
    assert ff.fit.statistics.rms_ratio <= 1.2
    assert ff.intervals in ff.cv and min(ff.cv, key=ff.cv.get) == ff.intervals
    for k, v in truth["base"].items():
        assert abs(ff.fit.values[k] / v - 1) < 0.05, (k, ff.fit.values[k], v)


def test_curve_within_its_band_of_the_generating_law(law):
    truth, _, ff = law
    rec = ff.record
    assert rec["family"] == "pins"
    s, k, band = (np.asarray(rec[f]) for f in ("strain", "stiffness", "band"))
    t = truth["law"]
    generating = truth["base"]["k_r1"] * (1 + t["a"] * np.tanh(s / t["s1"]) ** 2)
    assert np.all(np.abs(k - generating) <= band)
    # not vacuous: the band is narrow where most springs are
    inner = s <= 0.8 * s[-1]
    assert np.all(band[inner] <= 0.35 * k[inner])
    assert np.all(np.diff(k) >= 0)  # monotone
