"""Pieces of the forward selection that need no fit: candidates as terms, joint
specs, options, form starts, per-test tests, and the located unexplained residual.

References: the law forms' series (cubic ``k s (1 + c (s/s0)²)``, saturating
``k s (1 + c (s/s0)²/2 + …)``, exponential ``k s (1 + a² s²/6 + …)``,
:mod:`bipanto.physics.laws`); the projected least-squares gain for several
signature columns; Bonferroni bounds of white-noise steps ``N(0, 2σ²)``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from bipanto.diagnosis.models import (
    CANDIDATE_NAMES,
    DiagnosisOptions,
    candidate_terms,
    form_start,
    joint_spec,
)
from bipanto.diagnosis.residuals import events, find_unexplained
from bipanto.diagnosis.screening import score
from bipanto.diagnosis.selection import null_z
from bipanto.modelspec import BASE_PARAMETERS, BaseSpec
from bipanto.physics import Combined, NonlinearPinsSpec
from bipanto.physics.instrument import InstrumentSpec


def test_candidates_are_terms_with_forms_and_instruments():
    terms = {t.name: t for t in candidate_terms(None)}
    assert tuple(terms) == CANDIDATE_NAMES
    assert {"slack", "force_offset", "nonlinear_bending"} <= set(terms)
    rot = terms["nonlinear_rotation"]
    assert rot.spec.parameter == "c_r1" and rot.form == "cubic"
    assert {s.form for s in rot.forms} == {"quadratic", "exponential", "saturating"}
    assert terms["slack"].spec is None and terms["slack"].kind == "u_slack"
    assert terms["self_contact"].forms == () and terms["self_contact"].form == ""
    with pytest.raises(KeyError, match="unknown candidate 'friction'"):
        candidate_terms(["friction"])
    with pytest.raises(ValueError, match="given twice"):
        candidate_terms(["slack", "slack"])


def test_joint_spec_combines_physics_and_instruments():
    t = {x.name: x for x in candidate_terms(None)}
    assert isinstance(joint_spec([], ["A1"]), BaseSpec)
    assert joint_spec([t["nonlinear_rotation"]], ["A1"]) is t["nonlinear_rotation"].spec
    j = joint_spec([t["nonlinear_rotation"], t["nonlinear_bending"], t["slack"]], ["A1", "B1"])
    assert isinstance(j, InstrumentSpec) and isinstance(j.physics, Combined)
    assert j.parameters == (*BASE_PARAMETERS, "c_r1", "c_r2", "u_slack[A1]", "u_slack[B1]")
    assert j.extra_defaults["u_slack[B1]"][1] < 0  # linear scale: the null 0 is reachable
    assert j.name == "nonlinear_rotation+nonlinear_bending"


def test_options_are_validated_with_the_field_named():
    assert DiagnosisOptions().floor == 1.2
    for bad, match in (
        ({"alpha": 1.5}, "alpha"),
        ({"steps": 0}, "steps"),
        ({"refits": 2.5}, "refits"),
        ({"tail": 1.0}, "tail"),
        ({"method": "bfgs"}, "unknown method"),
        ({"floor": 0}, "floor"),
    ):
        with pytest.raises(ValueError, match=match):
            DiagnosisOptions(**bad)
    for name in ("defects", "freeform", "censor", "figures"):
        with pytest.raises(TypeError, match=f"DiagnosisOptions.{name} must be True or False"):
            DiagnosisOptions(**{name: "no"})
    d = DiagnosisOptions().to_dict()
    assert d["defects"] is True and d["freeform"] is True
    assert d["contact_gap_mm"] == 1.0 and d["settings"] == DiagnosisOptions().settings.to_dict()


def test_form_starts_match_the_secant_to_leading_order():
    spec = NonlinearPinsSpec()
    sat = NonlinearPinsSpec(form="saturating")
    exp = NonlinearPinsSpec(form="exponential")
    assert form_start(NonlinearPinsSpec(form="quadratic"), "c_r1", 0.2) == pytest.approx(0.2)
    assert form_start(sat, "c_r1", -0.5) == pytest.approx(-1.0)  # c_sat = 2 c_cubic
    assert form_start(exp, "c_r1", 0.5) == pytest.approx(math.sqrt(3.0))  # a²/6 = c
    assert form_start(exp, "c_r1", -0.5) is None  # the exponential form only hardens
    _, lo, hi = sat.extra_defaults["c_r1"]
    assert lo < form_start(sat, "c_r1", 5.0) < hi  # kept inside the bounds
    assert form_start(spec, "c_r1", 0.3) == pytest.approx(0.3)


def test_score_of_several_columns_is_the_projected_gain():
    rng = np.random.default_rng(3)
    J, G = rng.normal(size=(300, 3)), rng.normal(size=(300, 2))
    r = J @ [1.0, -2.0, 0.5] + G @ [0.4, -0.3] + rng.normal(size=300)

    def sse(A):
        x, *_ = np.linalg.lstsq(A, r, rcond=None)
        return float(np.sum((r - A @ x) ** 2))

    S, beta, _ = score(r, J, G)
    assert S == pytest.approx(sse(J) - sse(np.column_stack([J, G])), rel=1e-10)
    assert beta == pytest.approx([-0.4, 0.3], abs=0.15)


def test_null_z_of_per_test_parameters_takes_the_largest():
    p = {"u_slack[A1]": 0.5, "u_slack[B1]": -0.01, "f_offset[A1]": 0.3}
    se = {"u_slack[A1]": 0.1, "u_slack[B1]": 0.1, "f_offset[A1]": 0.1}
    assert null_z(p, se, ["u_slack[A1]", "u_slack[B1]"]) == ("u_slack[A1]", pytest.approx(5.0))
    # a negative slack is clipped by the map: its z is 0
    assert null_z(p, se, ["u_slack[B1]"])[1] == 0.0
    assert null_z({"c_r1": 0.2, **p}, {"c_r1": 0.1, **se}, ["f_offset[A1]", "c_r1"])[0] == "c_r1"


def test_events_find_a_drop_and_not_white_noise():
    rng = np.random.default_rng(5)
    u = np.sort(rng.uniform(0, 50, 60))
    e = rng.normal(0, 0.025, 60)
    assert events(u, e, 0.025, 0.01) == []
    kink = e + 0.025 * np.maximum(u - 25, 0)  # a slope change (an onset) is no event
    assert events(u, kink, 0.025, 0.01) == []
    e[u > 31.7] -= 0.4
    (found,) = events(u, e, 0.025, 0.01)
    assert found[0] < 31.7 < found[1] and found[2] == pytest.approx(-0.4, abs=0.1)


def _final(e, u, sigma):
    x = SimpleNamespace(u=u, residual=e, sigma=sigma)
    return SimpleNamespace(experiments={"B1": x})


def test_unexplained_locates_events_and_systematic_residual():
    rng = np.random.default_rng(6)
    u = np.linspace(0.5, 50, 80)
    noise = rng.normal(0, 0.025, 80)
    assert find_unexplained(_final(noise, u, 0.025)) == []
    drop = noise - 0.4 * (u > 31.7)
    (ev,) = find_unexplained(_final(drop, u, 0.025))
    assert ev["from_mm"] < 31.7 < ev["to_mm"] and "drop" in ev["signal"]
    assert ev["rms_ratio"] > 10  # the record after the drop stays off
    ramp = noise + 0.01 * np.maximum(u - 30, 0)  # a smooth departure from 30 mm
    pos = [SimpleNamespace(experiment="B1", signal="positions: rows [3]")]
    (sys_,) = find_unexplained(_final(ramp, u, 0.025), positions=pos)
    assert "systematic" in sys_["signal"] and sys_["to_mm"] == pytest.approx(50.0)
    assert 25 < sys_["from_mm"] < 45 and sys_["cells"] == "positions: rows [3]"
