"""The candidate ModelSpecs: names, contract, parameters, combination, pickling.

Reference: the ModelSpec contract in ``bipanto.modelspec`` (parameters base
first, extra_defaults ``(start, lo, hi)``, machine force at machine displacements).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.modelspec import BASE_PARAMETERS, BaseSpec, ModelSpec
from bipanto.physics import (
    CANDIDATES,
    ClampComplianceSpec,
    Combined,
    NonlinearExtensionSpec,
    SelfContactSpec,
    candidate,
    start_parameters,
)


def test_registry_names():
    assert set(CANDIDATES) == {
        "self_contact",
        "nonlinear_extension",
        "nonlinear_rotation",
        "nonlinear_bending",
        "clamp_compliance",
    }
    for name, cls in CANDIDATES.items():
        spec = cls()
        assert spec.name == name and isinstance(spec, ModelSpec)
        assert spec.parameters[:3] == BASE_PARAMETERS
        assert set(spec.parameters[3:]) == set(spec.extra_defaults) and spec.extra_defaults
        for start, lo, hi in spec.extra_defaults.values():
            assert lo <= start <= hi and lo < hi
        assert pickle.loads(pickle.dumps(spec)) == spec


def test_candidate_factory_and_start():
    spec = candidate("self_contact", thickness=0.8, touch="different_layer")
    assert spec.settings.thickness == 0.8
    with pytest.raises(KeyError):
        candidate("friction")
    fitted = {"k_e": 14.0, "k_r1": 15.0, "k_r2": 21.0, "K": 0.15}
    p = start_parameters(spec, fitted)
    assert p == {"k_e": 14.0, "k_r1": 15.0, "k_r2": 21.0, "k_c": 10.0}
    both = SelfContactSpec(fit_thickness=True)
    assert both.parameters == (*BASE_PARAMETERS, "k_c", "t_c")


def test_resolve_fills_and_validates():
    p = NonlinearExtensionSpec().resolve({**PAPER_PARAMS, "c_e": 100.0})  # bounds: fit aid only
    assert p["c_e"] == 100.0
    assert SelfContactSpec().resolve(PAPER_PARAMS)["k_c"] == 10.0  # start value
    with pytest.raises(ValueError, match="missing"):
        SelfContactSpec().resolve({"k_e": 1.0})
    with pytest.raises(ValueError, match="k_c"):
        SelfContactSpec().simulate(preset("A1"), {**PAPER_PARAMS, "k_c": -1.0}, [1.0])
    with pytest.raises(ValueError, match="k_clamp"):
        ClampComplianceSpec().simulate(preset("A1"), {**PAPER_PARAMS, "k_clamp": 0.0}, [1.0])


def test_combined():
    combo = Combined((SelfContactSpec(), ClampComplianceSpec()))
    assert combo.name == "self_contact+clamp_compliance"
    assert combo.parameters == (*BASE_PARAMETERS, "k_c", "k_clamp")
    assert pickle.loads(pickle.dumps(combo)) == combo
    with pytest.raises(ValueError, match="two combined"):
        _ = Combined((SelfContactSpec(), SelfContactSpec())).extra_defaults
    u = np.array([10.0, 30.0])
    res = combo.simulate(
        preset("B1"), {**PAPER_PARAMS, "k_c": 10.0, "k_clamp": 1e3}, u, sensitivities=True
    )
    assert {"k_c", "k_clamp", "k_e"} <= set(res.force_sensitivity)
    base = BaseSpec().simulate(preset("B1"), PAPER_PARAMS, u)
    assert res.force[0] < base.force[0]  # before contact, only the clamp acts (softer)
