"""A nonlinear law on one spring family (``bipanto.physics.spring_laws``).

References: the core model with an explicit element law on that family only
(``SpringModel(laws={family: law})``, the constitutive law of
``bipanto.elements.laws`` written out by hand here) must give the same
equilibrium forces as the spec — so the spec changes exactly that family;
``dF/dc`` by implicit differentiation must match central differences of the
simulated force in ``c``; at ``c = 0`` the spec is bit-identical to the
paper's Hookean model (``BaseSpec``).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringModel, simulate
from bipanto.elements import Exponential, Polynomial, Saturating
from bipanto.experiments import build
from bipanto.experiments.presets import EPS
from bipanto.experiments.recordings import DataSet, Recording
from bipanto.identification import fit
from bipanto.modelspec import BASE_PARAMETERS, BaseSpec
from bipanto.physics import (
    CANDIDATES,
    EXTENSIONS,
    Combined,
    NonlinearBendingSpec,
    NonlinearPinsSpec,
    SpringLawSpec,
    candidate,
)
from bipanto.physics.laws import FORMS, LawError

EXT = build("X", "extension", 3, 4, EPS, math.pi / 6, False)
U = np.array([4.0, 9.0, 15.0])
FAMILIES = {"bars": ("bar",), "pins": ("pin",), "bending": ("bend_cell", "bend_vertex")}
#: a coefficient per form that changes the force visibly and stays admissible on U
#: (hardening, except that the quadratic form hardens one sign of strain only)
C = {"cubic": 1.5, "quadratic": 0.3, "exponential": 2.0, "saturating": 0.1}


@pytest.fixture(scope="module")
def base():
    return BaseSpec().simulate(EXT, PAPER_PARAMS, U)


def _element_law(form, c, s0):
    """The form's law written with the element laws (docstring table of physics.laws)."""
    return {
        "cubic": Polynomial(c3=c / s0**2),
        "quadratic": Polynomial(c2=c / s0),
        "exponential": Exponential(s_c=s0 / abs(c)),
        "saturating": Saturating(c3=c / s0**2),
    }[form]


@pytest.mark.parametrize("springs", sorted(FAMILIES))
@pytest.mark.parametrize("form", FORMS)
def test_law_acts_on_its_family_only(springs, form, base):
    spec = SpringLawSpec(springs=springs, form=form)
    c = C[form]
    res = spec.simulate(EXT, {**PAPER_PARAMS, spec.parameter: c}, U)
    net = EXT.network
    s0 = 0.05 * float(np.median(net.l0)) if springs == "bars" else 0.5
    law = _element_law(form, c, s0)
    model = SpringModel(net, PAPER_PARAMS, laws={f: law for f in FAMILIES[springs]})
    ref = simulate(EXT, PAPER_PARAMS, U, model=model)
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-9)
    if form == "quadratic":  # asymmetric: stiffer one way, softer the other
        assert np.all(np.abs(res.force / base.force - 1) > 1e-5)
    else:  # the symmetric forms harden at the listed c
        assert np.all(res.force > base.force)
    zero = spec.simulate(EXT, {**PAPER_PARAMS, spec.parameter: 0.0}, U)
    assert np.array_equal(zero.force, base.force)


@pytest.mark.parametrize("springs", sorted(FAMILIES))
@pytest.mark.parametrize(
    "form, c",
    [("cubic", 1.5), ("cubic", -0.05), ("quadratic", -0.3), ("exponential", 2.0)]
    + [("saturating", 0.1), ("saturating", -3.0), ("cubic", 0.0), ("saturating", 0.0)],
)
def test_force_sensitivity_matches_central_differences(springs, form, c):
    spec = SpringLawSpec(springs=springs, form=form)
    p = spec.parameter
    res = spec.simulate(EXT, {**PAPER_PARAMS, p: c}, U, sensitivities=True)
    h = 1e-4
    up = spec.simulate(EXT, {**PAPER_PARAMS, p: c + h}, U).force
    dn = spec.simulate(EXT, {**PAPER_PARAMS, p: c - h}, U).force
    fd = (up - dn) / (2 * h)
    scale = max(float(np.abs(fd).max()), 1e-3 * float(np.abs(res.force).max()))
    np.testing.assert_allclose(res.force_sensitivity[p], fd, rtol=1e-5, atol=1e-6 * scale)
    if c < 0:
        assert np.all(fd > 0)  # the force grows back towards Hookean with c (softening)


def test_softening_lowers_the_force(base):
    for spec, c in ((NonlinearPinsSpec(form="saturating"), -3.0), (NonlinearBendingSpec(), -0.05)):
        soft = spec.simulate(EXT, {**PAPER_PARAMS, spec.parameter: c}, U)
        assert np.all(soft.force < base.force)


def test_pins_and_bending_combine_with_their_own_coefficients(base):
    combo = Combined((NonlinearPinsSpec(), NonlinearBendingSpec(form="saturating")))
    assert combo.parameters == (*BASE_PARAMETERS, "c_r1", "c_r2")
    params = {**PAPER_PARAMS, "c_r1": 1.0, "c_r2": -2.0}
    res = combo.simulate(EXT, params, U, sensitivities=True)
    assert {"c_r1", "c_r2"} <= set(res.force_sensitivity)
    pins = NonlinearPinsSpec().simulate(EXT, params, U)
    assert np.all(np.abs(res.force - pins.force) > 1e-6)  # the bending law acts too
    with pytest.raises(ValueError, match="two combined"):
        _ = Combined((NonlinearPinsSpec(), NonlinearPinsSpec(form="saturating"))).extra_defaults


def test_registry_and_validation():
    # the diagnosis's laws act on one family each: pins, bending, bars
    assert CANDIDATES["nonlinear_rotation"] is NonlinearPinsSpec
    assert CANDIDATES["nonlinear_bending"] is NonlinearBendingSpec
    assert set(EXTENSIONS) - set(CANDIDATES) == {"nonlinear_hinges"}
    assert candidate("nonlinear_rotation").parameter == "c_r1"
    spec = candidate("nonlinear_bending", form="saturating")
    assert spec.name == "nonlinear_bending" and spec.extra_defaults == {"c_r2": (0.0, -10.0, 0.15)}
    assert NonlinearPinsSpec().parameter == "c_r1"
    assert pickle.loads(pickle.dumps(spec)) == spec
    for s in (NonlinearPinsSpec(form=f) for f in FORMS):
        ((start, lo, hi),) = s.extra_defaults.values()
        assert lo <= start <= hi and lo < hi
    with pytest.raises(ValueError, match="springs must be one of"):
        SpringLawSpec(springs="hinges")
    with pytest.raises(LawError, match="form must be one of"):
        NonlinearPinsSpec(form="quartic")


def test_fit_recovers_a_pins_only_law():
    """identification.fit with the spec, on records of the core model with a saturating pins
    law (written with the element law, not the spec), noise-free on a dense grid."""
    truth = {"k_e": 12.0, "k_r1": 18.0, "k_r2": 30.0, "c_r1": -2.0}
    recs = []
    for name, kind in (("X", "extension"), ("P", "point")):
        exp = build(name, kind, 3, 3, EPS, math.pi / 6, False)
        u = np.linspace(0.3, 15.0, 60)
        model = SpringModel(exp.network, truth, laws={"pin": Saturating(c3=-2.0 / 0.25)})
        f = simulate(exp, truth, u, model=model).force
        recs.append(Recording(name, kind, 3, 3, EPS, np.r_[0.0, u], np.r_[0.0, f]))
    spec = NonlinearPinsSpec(form="saturating")
    res = fit(DataSet(tuple(recs)), "least-squares", {**truth, "c_r1": -0.5}, spec=spec)
    for k, v in truth.items():
        assert res.values[k] == pytest.approx(v, rel=2e-3), res.values
