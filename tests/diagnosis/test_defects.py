"""Blind defect search on ``data/defect-*`` (generator: ``scripts/make_defects.py``).

The defects there are made by a geometry of their own (struts across fused rhombi,
bars split in two with a reduced section), not by the per-cell factors the search
fits; the truth is in ``tests/diagnosis/truth/defect-*.json``. Each set is run
blind from a baseline fit on the dense force records, as the diagnosis would.
With ``CI=true`` only three sets run (a defect, a force-only specimen, the control).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bipanto import PAPER_PARAMS
from bipanto.diagnosis.defects import find_defects
from bipanto.experiments.recordings import load_dataset
from bipanto.identification.cost import DenseSettings
from bipanto.identification.optimize import fit
from bipanto.identification.stats import estimate_noise
from bipanto.physics import PhysicsSpec

ROOT = Path(__file__).resolve().parents[2]
SETS = ["fused", "forceonly", "none"]
if os.environ.get("CI") != "true":
    SETS += ["weak", "broken", "clamp"]


@pytest.fixture(scope="module", params=SETS)
def searched(request):
    name = f"defect-{request.param}"
    ds = load_dataset(ROOT / "data" / name)
    truth = json.loads((ROOT / "tests" / "diagnosis" / "truth" / f"{name}.json").read_text())
    sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
    base = fit(
        ds, "levenberg-marquardt", dict(PAPER_PARAMS), settings=DenseSettings(sigma, steps=40)
    )
    with pytest.warns() if request.param == "broken" else _nothing():
        search = find_defects(ds, base, sigma)
    return request.param, truth, search


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_located_cell_family_direction(searched):
    name, truth, s = searched
    located = [d for d in truth["defects"] if d["dic"]]
    if not located:  # nothing to locate: at most specimen-wide factors (no DIC)
        assert s.defects == [] and all(d.cell == (-1, -1) for d in s.flagged)
        return
    assert s.accepted
    (true,) = located
    near = [
        d
        for d in s.defects
        if d.experiment == true["experiment"]
        and abs(d.cell[0] - true["cell"][0]) <= 1
        and abs(d.cell[1] - true["cell"][1]) <= 1
    ]
    assert near, f"{name}: found {s.defects}, truth {true}"
    best = max(near, key=lambda d: abs(d.factor - 1) / d.stderr)
    if true["kind"] == "fused":
        assert best.family == "pin" and best.factor > 2
    else:  # weak or broken bar
        assert best.family == "bar" and best.factor < 0.9


def test_no_defect_claimed_in_clean_specimens(searched):
    _, truth, s = searched
    defective = {d["experiment"] for d in truth["defects"]}
    assert all(d.experiment in defective for d in s.defects + s.flagged)


def test_base_stiffnesses_and_noise_floor_after_refit(searched):
    _, truth, s = searched
    if s.refit is None:
        return
    for k, v in truth["base"].items():
        assert abs(s.refit.values[k] / v - 1) < 0.05, (k, s.refit.values[k], v)
    assert s.refit.statistics.rms_ratio <= 1.2


def test_force_only_specimen_is_not_located(searched):
    name, truth, s = searched
    blind = {d["experiment"] for d in truth["defects"] if not d["dic"]}
    found = {f.experiment for f in s.findings}
    assert found == blind
    for f in s.findings:
        assert "cannot locate" in f.message and "shapes.csv" in f.message
        # the specimen-wide factor keeps it from biasing the shared stiffnesses (checked
        # by the base-stiffness test); fused pins there stiffen it
        assert f.family in ("bar", "pin", "bend") and f.factor > 1
        assert f.factor - 1 > 3 * f.stderr


def test_missing_dic_vertices_are_named(searched):
    name, truth, s = searched
    for exp, t in truth["experiments"].items():
        for u, lost in t.get("missing_vertices_at_mm", {}).items():
            (line,) = [w for w in s.warnings if w.startswith(f"{exp} shapes.csv")]
            assert f"{len(lost)} of " in line and f"at {u} mm" in line
            assert f"({lost[0][0]}, {lost[0][1]})" in line


def test_shape_warnings_name_missing_vertices_and_frames():
    from dataclasses import replace

    import numpy as np

    from bipanto.diagnosis.defects import shape_warnings
    from bipanto.experiments.recordings import Shapes

    rec = load_dataset(ROOT / "data" / "defect-none")["A1"]
    sh = rec.shapes
    drop = (sh.displacement == 28.0) & (sh.row == 4) & (sh.col == 7)
    keep = ~drop & (sh.displacement != 40.0)
    thin = replace(
        rec, shapes=Shapes(sh.displacement[keep], sh.row[keep], sh.col[keep], sh.xy[keep])
    )
    (line,) = shape_warnings(thin)
    assert line == (
        "A1 shapes.csv: 1 of 100 vertices missing at 28 mm: (4, 7); the search uses the others"
    )
    assert shape_warnings(rec) == [] and np.sum(keep) == 199


def test_field_residual_jacobian_matches_finite_differences():
    import numpy as np

    from bipanto.diagnosis.defects import FieldSettings
    from bipanto.identification.evaluator import Evaluator
    from bipanto.physics.defects import DefectSpec

    ds = load_dataset(ROOT / "data" / "defect-fused").subset(["A1"])
    n = "f_pin@A1[5,3]"
    ev = Evaluator(ds, DefectSpec(factors=(n,)), FieldSettings({"A1": 0.025}, {"A1": 0.02}, 12))
    p = {**PAPER_PARAMS, n: 3.0}
    e = ev.evaluate(p, jacobian=["k_r1", n])
    J = e.matrix(["k_r1", n])
    assert J.shape == (600 + ds["A1"].displacement.size, 2)
    for c, name in enumerate(["k_r1", n]):
        h = 1e-4 * p[name]
        a, b = ev.evaluate({**p, name: p[name] + h}), ev.evaluate({**p, name: p[name] - h})
        fd = (a.vector() - b.vector()) / (2 * h)
        np.testing.assert_allclose(J[:, c], fd, atol=1e-4 * np.abs(fd).max())


def test_instrument_spec_composed_with_defect_spec():
    """Instrument (slack, offset) behind per-cell factors on forces and DIC positions.

    The offset shifts the whitened force residuals by ``f_offset/σ`` and leaves the
    positions alone; a slack with its DIC frames shifted by the same slack
    (``FieldSettings.shift``) reproduces the positions of the record without it;
    every Jacobian column matches central finite differences.
    """
    from dataclasses import replace

    import numpy as np

    from bipanto.diagnosis.defects import FieldSettings, with_factors
    from bipanto.identification.evaluator import Evaluator
    from bipanto.physics.defects import DefectSpec
    from bipanto.physics.instrument import InstrumentSpec

    ds = load_dataset(ROOT / "data" / "defect-fused").subset(["A1"])
    n, sig = "f_pin@A1[5,3]", {"A1": 0.025}
    inst = InstrumentSpec(PhysicsSpec(), ("A1",), ("u_slack", "f_offset"))
    spec = with_factors(inst, [n])
    assert isinstance(spec, InstrumentSpec) and spec.physics.factors == (n,)
    settings = FieldSettings(sig, {"A1": 0.02}, 12)
    p = {**PAPER_PARAMS, n: 3.0, "u_slack[A1]": 0.0, "f_offset[A1]": 0.0}
    plain = Evaluator(ds, DefectSpec(factors=(n,)), settings).evaluate(p).vector()
    ev = Evaluator(ds, spec, settings)
    np.testing.assert_allclose(ev.evaluate(p).vector(), plain, rtol=1e-12, atol=1e-12)
    off = ev.evaluate({**p, "f_offset[A1]": 0.05}).vector()
    nx = 600  # 100 vertices × 2 coordinates × 3 frames, first
    np.testing.assert_allclose(off[:nx], plain[:nx], atol=1e-12)
    np.testing.assert_allclose(off[nx:] - plain[nx:], 0.05 / 0.025, rtol=1e-9)
    # slack: the same DIC frames recorded 0.7 mm later are the same specimen states
    rec = ds["A1"]
    sh = rec.shapes
    late = replace(sh, displacement=np.where(sh.displacement > 0, sh.displacement + 0.7, 0.0))
    moved = type(ds)((replace(rec, shapes=late),))
    pos = Evaluator(moved, spec, replace(settings, shift={"A1": 0.7}))
    got = pos.evaluate({**p, "u_slack[A1]": 0.7}).vector()
    np.testing.assert_allclose(got[:nx], plain[:nx], atol=1e-6)
    q = {**p, "u_slack[A1]": 0.4, "f_offset[A1]": 0.02}
    names = ["k_e", n, "u_slack[A1]", "f_offset[A1]"]
    J = ev.evaluate(q, jacobian=names).matrix(names)
    for c, name in enumerate(names):
        h = 1e-4 * max(abs(q[name]), 1.0)
        a, b = ev.evaluate({**q, name: q[name] + h}), ev.evaluate({**q, name: q[name] - h})
        fd = (a.vector() - b.vector()) / (2 * h)
        np.testing.assert_allclose(J[:, c], fd, atol=2e-4 * np.abs(fd).max(), err_msg=name)
