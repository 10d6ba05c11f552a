"""Force sensitivities by the adjoint of the slope solve (``sensitivities="force"``).

The reduced tangent ``A`` is symmetric, so ``dF/dp = ∂f/∂p·q_u + b_u·A⁻¹(-J^T ∂f/∂p)``
equals ``∂f/∂p · dq/du`` with ``dq/du = q_u + J A⁻¹(-b_u)``: one solve for the load
column replaces one per parameter. Checked against the column solve (itself checked by
finite differences in ``tests/test_simulate.py``), with eliminated clamps, rigid bodies
(A3) and multipliers (``test_equilibria.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringModel, simulate
from bipanto.experiments import preset
from bipanto.solver import PathSolver

U = np.linspace(2.5, 50.0, 20)


@pytest.mark.parametrize("name", ["A1", "A3"])
def test_adjoint_force_sensitivities_equal_the_column_solve(name):
    full = simulate(name, PAPER_PARAMS, U, sensitivities=True)
    adj = simulate(name, PAPER_PARAMS, U, sensitivities="force")
    assert adj.position_sensitivity is None and full.position_sensitivity is not None
    # the same equilibria (the iterates differ only by round-off in the slope)
    np.testing.assert_allclose(adj.force, full.force, rtol=1e-12, atol=1e-12)
    assert sorted(adj.force_sensitivity) == sorted(full.force_sensitivity)
    for p, v in full.force_sensitivity.items():
        scale = np.abs(v).max()
        np.testing.assert_allclose(adj.force_sensitivity[p], v, rtol=0, atol=1e-10 * scale)


class _Assembled(SpringModel):
    """A model that overrides ``∂f/∂p`` (here: the same), so the solver assembles it."""

    def force_parameter_derivatives(self, q):
        return super().force_parameter_derivatives(q)


def test_parameter_work_from_element_forces_equals_assembled():
    exp = preset("A1")
    red = exp.reduction()
    model = SpringModel(exp.network, PAPER_PARAMS)
    fast = PathSolver(model, red)
    slow = PathSolver(_Assembled(exp.network, PAPER_PARAMS), red)
    z = red.z0() + 0.01 * np.random.default_rng(1).standard_normal(red.nz)
    dq = np.random.default_rng(2).standard_normal(red.n_dof)
    a = fast._parameter_work(fast._state(z, np.zeros(0), 7.5, order=1), dq)
    b = slow._parameter_work(slow._state(z, np.zeros(0), 7.5, order=1), dq)
    f_p = model.force_parameter_derivatives(red.q(z, 7.5))
    assert [p for p, _ in a] == [p for p, _ in b] == sorted(f_p) == ["k_e", "k_r1", "k_r2"]
    for (_, x), (_, y) in zip(a, b):
        assert x == pytest.approx(y, rel=1e-12, abs=1e-12)
