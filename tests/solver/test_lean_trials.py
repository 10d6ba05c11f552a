"""Force-only line-search trials (used on large sheets) give the same path."""

import numpy as np

import bipanto
from bipanto.solver import newton


def test_force_only_trial_states_give_the_same_curve(monkeypatch):
    u = np.linspace(2.5, 50, 20)
    ref = bipanto.simulate("A2", bipanto.PAPER_PARAMS, u)
    monkeypatch.setattr(newton, "LEAN_TRIALS", 0)
    lean = bipanto.simulate("A2", bipanto.PAPER_PARAMS, u)
    np.testing.assert_allclose(lean.force, ref.force, rtol=1e-10)
    np.testing.assert_array_equal(lean.iterations, ref.iterations)
