"""The least-squares Jacobian (exact implicit-differentiation sensitivities) against FD."""

from __future__ import annotations

import numpy as np

from bipanto.identification.cost import CostSettings
from bipanto.identification.evaluator import Evaluator
from bipanto.solver import NewtonOptions

from ._data import NAMES, ScaledSpec

TIGHT = NewtonOptions(rtol=1e-12, atol=1e-12)
P0 = {"k_e": 14.0, "k_r1": 16.0, "k_r2": 35.0}  # away from the optimum (12, 18, 30)


def _fd_gradient(ev: Evaluator, p0: dict, names, h: float = 1e-5) -> np.ndarray:
    g = []
    for n in names:
        up = ev.evaluate({**p0, n: p0[n] * (1 + h)}).cost
        dn = ev.evaluate({**p0, n: p0[n] * (1 - h)}).cost
        g.append((up - dn) / (2 * h * p0[n]))
    return np.array(g)


def test_cost_gradient_matches_central_fd_to_1e6(clean_small) -> None:
    ev = Evaluator(clean_small, settings=CostSettings(options=TIGHT))
    e = ev.evaluate(P0, NAMES)
    g = e.gradient(NAMES)
    fd = _fd_gradient(ev, P0, NAMES)
    rel = np.abs(g - fd) / np.abs(fd)
    assert np.all(rel < 1e-6), rel
    assert np.all(np.abs(g) > 1e-3)  # a non-trivial gradient


def test_full_field_jacobian_matches_fd(clean_small) -> None:
    ev = Evaluator(clean_small, settings=CostSettings(options=TIGHT, shape_weight=1.0))
    assert all(t.n_residuals == 20 + 2 * t.shape_nodes.size for t in ev.targets)
    e = ev.evaluate(P0, NAMES)
    J = e.matrix(NAMES)
    for k, n in enumerate(NAMES):
        h = 1e-5 * P0[n]
        col = (
            ev.evaluate({**P0, n: P0[n] + h}).vector() - ev.evaluate({**P0, n: P0[n] - h}).vector()
        ) / (2 * h)
        assert np.linalg.norm(J[:, k] - col) < 1e-6 * np.linalg.norm(col), n
    fd = _fd_gradient(ev, P0, NAMES)
    assert np.all(np.abs(e.gradient(NAMES) - fd) < 1e-6 * np.abs(fd))


def test_finite_difference_fallback_for_parameters_without_sensitivities(tiny) -> None:
    spec = ScaledSpec()
    ev = Evaluator(tiny, spec, CostSettings(options=TIGHT))
    p0 = {**P0, "scale": 1.2}
    e = ev.evaluate(p0, ("k_e", "scale"))
    n_base = len(tiny)
    assert e.solves == n_base + 2 * n_base  # base solves + central FD for 'scale' only
    fd = _fd_gradient(ev, p0, ("k_e", "scale"))
    assert np.all(np.abs(e.gradient(("k_e", "scale")) - fd) < 1e-6 * np.abs(fd))
