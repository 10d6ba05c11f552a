"""The compiled (numba) kernels reproduce the numpy kinematics × law exactly.

Reference: :mod:`bipanto.elements.kinematics` (itself FD-checked in
``test_kinematics.py``). Skipped where numba is not installed.
"""

import numpy as np
import pytest

import bipanto
from bipanto.elements import Polynomial, SpringTerm, compiled
from bipanto.elements.kinematics import bar_length_derivatives, turn_angle_derivatives

pytestmark = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")


def _numpy_values(term: SpringTerm, q: np.ndarray):
    x = q.reshape(-1, 2)[term.conn]
    kin = bar_length_derivatives if term.kind == "truss" else turn_angle_derivatives
    g, g_q, g_qq = kin(x)
    psi, psi_s, psi_ss = term.law(g - term.rest, term.k)
    f = psi_s[:, None] * g_q
    K = psi_ss[:, None, None] * g_q[:, :, None] * g_q[:, None, :] + psi_s[:, None, None] * g_qq
    return psi, f, K


@pytest.mark.parametrize("law", [None, Polynomial(c2=0.3, c3=-0.2)])
def test_compiled_matches_numpy(law):
    net = bipanto.bipantographic(3, 4)
    laws = {} if law is None else {"bar": law, "pin": law}
    model = bipanto.SpringModel(net, bipanto.PAPER_PARAMS, laws=laws)
    rng = np.random.default_rng(7)
    q = net.q0 + 0.4 * rng.standard_normal(net.n_dof)
    assert len(model.terms) >= 2
    for term in model.terms:
        v = term.evaluate(q)
        psi, f, K = _numpy_values(term, q)
        scale = np.abs(K).max()
        assert np.allclose(v.energy, psi, rtol=1e-12, atol=1e-12 * np.abs(psi).max())
        assert np.allclose(v.force, f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
        assert np.allclose(v.tangent, K, rtol=1e-12, atol=1e-12 * scale)
        v1 = term.evaluate(q, order=1)
        assert v1.tangent is None and np.array_equal(v1.force, v.force)
