"""Self-contact on the paper's specimens (A1, B1).

References: ``docs/model.rst`` — without contact bars pass through
each other in A1 beyond ~32 mm; the paper (Harsch et al. 2022, "What the paper
says its model misses") reports the same in B1 and that the model
*underestimates* the force there: contact must raise the B1 force once bars meet.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset
from bipanto.modelspec import BaseSpec
from bipanto.physics import SelfContactSpec
from bipanto.physics.crossings import crossings

U = np.arange(5.0, 50.1, 5.0)


@pytest.fixture(scope="module")
def b1():
    exp = preset("B1")
    spec = SelfContactSpec(thickness=1.0)
    base = BaseSpec().simulate(exp, PAPER_PARAMS, U)
    cont = spec.simulate(exp, {**PAPER_PARAMS, "k_c": 10.0}, U, sensitivities=True)
    return exp, spec, base, cont


def test_b1_contact_prevents_crossing_and_raises_force(b1):
    exp, spec, base, cont = b1
    assert cont.complete
    nb = [crossings(exp.network, x).n_crossing for x in base.positions]
    nc = [crossings(exp.network, x, spec.settings).n_crossing for x in cont.positions]
    assert max(nb) > 0 and max(nc) == 0
    gaps = [crossings(exp.network, x, spec.settings).min_gap for x in cont.positions]
    assert min(gaps) > 0.5  # centre lines stay well apart (barrier, thickness 1 mm)
    # identical until the gap first drops below the thickness (≈ 20 mm in B1) ...
    np.testing.assert_allclose(cont.force[U <= 15], base.force[U <= 15], rtol=1e-9)
    # ... then contact adds force: > 20 % more at 40 mm and beyond
    assert np.all(cont.force[U >= 40] > 1.2 * base.force[U >= 40])


def test_b1_contact_stiffness_sensitivity(b1):
    exp, spec, base, cont = b1
    h = 1e-3
    plus = spec.simulate(exp, {**PAPER_PARAMS, "k_c": 10.0 + h}, U[-3:])
    fd = (plus.force - cont.force[-3:]) / h
    an = cont.force_sensitivity["k_c"][-3:]
    assert np.all(an > 0)
    np.testing.assert_allclose(an, fd, rtol=2e-2)


def test_a1_contact_keeps_bars_apart():
    exp = preset("A1")
    spec = SelfContactSpec()
    res = spec.simulate(exp, {**PAPER_PARAMS, "k_c": 10.0}, np.array([25.0, 37.5, 45.0]))
    reps = [crossings(exp.network, x, spec.settings) for x in res.positions]
    assert all(r.n_crossing == 0 for r in reps)
    assert min(r.min_gap for r in reps) > 0.5
