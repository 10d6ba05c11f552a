"""Levenberg–Marquardt on the dense records, with a bounded step.

The candidate refits minimise ``χ² = Σ ((F_sim − F_meas)/σ)²`` over every
recorded sample directly (the maximum-likelihood fit for Gaussian load-cell
noise), from the baseline parameters, with the exact Jacobian of the dense
evaluation (:mod:`~.dense`). Each step is limited to ``max_step`` in the fit
coordinates (``ln p`` for stiffnesses: a factor ``e^0.7 ≈ 2`` by default), so a
candidate that cannot explain the data cannot wander into absurd stiffnesses,
where solves are slow and fragile. (scipy's trust-region reflective solver,
used by :func:`~bipanto.identification.fit`, starts from a trust radius
``‖θ₀‖`` — a factor ``e^6`` on the stiffnesses.)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import lsq_linear

from ..identification.parameters import Parameters
from ..modelspec import BASE_PARAMETERS
from .dense import DenseEval
from .selection import _jacobian


class RefitError(RuntimeError):
    """The model cannot be evaluated at the start of a refit."""


@dataclass
class LMResult:
    """Summary of a :func:`levenberg_marquardt` run.

    Attributes
    ----------
    start
        Start parameters.
    evaluations
        Dense evaluations (each one solve per experiment, with sensitivities).
    iterations
        Accepted steps.
    success
        Converged (predicted or relative decrease below tolerance).
    message
        Why it stopped.
    history
        ``χ²`` after each accepted step (first entry: the start).
    wall_s
        Wall time, s.
    """

    start: dict[str, float]
    evaluations: int
    iterations: int
    success: bool
    message: str
    history: list[float] = field(default_factory=list)
    wall_s: float = 0.0

    def summary(self) -> dict:
        """JSON-ready dictionary (as stored in ``ModelFit.fit``)."""
        return {
            "method": "levenberg-marquardt (dense records)",
            "start": dict(self.start),
            "evaluations": self.evaluations,
            "iterations": self.iterations,
            "success": self.success,
            "message": self.message,
            "chi2_history": list(self.history),
            "wall_s": self.wall_s,
        }


def levenberg_marquardt(
    evaluate: Callable[[dict[str, float]], DenseEval],
    parameters: Parameters,
    start: DenseEval | None = None,
    *,
    max_iterations: int = 12,
    max_step: float = 0.7,
    extra_step: float = 0.5,
    rtol: float = 1e-3,
    min_gain: float = 0.5,
    max_evaluations: int | None = None,
) -> tuple[DenseEval, LMResult]:
    """Minimise the dense ``χ²`` over ``parameters.varying`` from ``parameters.values``.

    Parameters
    ----------
    evaluate
        ``params -> DenseEval`` with the Jacobian of the varied parameters.
    parameters
        Start values, bounds and fit coordinates.
    start
        The evaluation at the start, if already computed.
    max_iterations
        Accepted steps at most.
    max_step
        Largest change of a base stiffness's fit coordinate per step.
    extra_step
        Largest change of an extra parameter's fit coordinate per step.
    rtol
        Stop when an accepted step lowers ``χ²`` by less than this fraction.
    min_gain
        Stop when the linearised model predicts a decrease below this (χ² units).
    max_evaluations
        Budget of evaluations (default ``3 · max_iterations``).
    """
    t0 = time.perf_counter()
    p0 = parameters.values
    ev = start if start is not None else evaluate(p0)
    n_ev = 0 if start is not None else 1
    if not ev.ok:
        raise RefitError(
            "the model cannot be evaluated at the start "
            + ", ".join(f"{k}={v:.4g}" for k, v in p0.items())
            + ": "
            + "; ".join(f"{k}: {v}" for k, v in ev.failures.items())
        )
    budget = max_evaluations or 3 * max_iterations
    lo, hi = parameters.internal_bounds()
    fixed = {k: v for k, v in p0.items() if k not in parameters.varying}
    lam, step_cap = 1e-3, 1.0
    caps = np.array([max_step if n in BASE_PARAMETERS else extra_step for n in parameters.varying])
    hist, its, msg, ok = [ev.chi2], 0, "iteration limit reached", False
    while its < max_iterations:
        if n_ev >= budget:
            msg = "evaluation budget exhausted"
            break
        r, J = _jacobian(ev, parameters)
        theta = parameters.with_values(ev.params).to_internal()
        new = _bounded_step(r, J, theta, lo, hi, lam, step_cap * caps)
        gain = float(r @ r - np.sum((r + J @ (new - theta)) ** 2))
        if not gain > min_gain:
            ok, msg = True, f"predicted decrease {gain:.3g} below {min_gain:g}"
            break
        trial = evaluate({**parameters.from_internal(new), **fixed})
        n_ev += 1
        if trial.ok and trial.chi2 < ev.chi2:
            dec = ev.chi2 - trial.chi2
            ratio = dec / gain
            ev, its = trial, its + 1
            hist.append(ev.chi2)
            lam = lam / 10 if ratio > 0.5 else (lam if ratio > 0.1 else lam * 4)
            step_cap = min(1.0, step_cap * 2)
            if dec < rtol * ev.chi2:
                ok, msg = True, f"relative decrease {dec / ev.chi2:.2g} below {rtol:g}"
                break
        else:
            lam *= 10
            if not trial.ok:
                step_cap /= 2
    return ev, LMResult(p0, n_ev, its, ok, msg, hist, time.perf_counter() - t0)


def _bounded_step(
    r: np.ndarray,
    J: np.ndarray,
    theta: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lam: float,
    caps: np.ndarray,
) -> np.ndarray:
    """A damped Gauss–Newton step in a box trust region.

    Minimises ``‖r + J s‖² + λ sᵀ D s`` (``D = diag JᵀJ``, Marquardt scaling)
    subject to ``|s_k| ≤ caps_k`` and the bounds (bounded linear least squares,
    as scipy's dogbox method does), so a parameter that would like a huge step
    (e.g. a contact stiffness in the hard-contact regime) does not hold back
    the others.
    """
    d = np.sqrt(
        np.maximum(
            np.einsum("ij,ij->j", J, J),
            1e-12 * max(float(np.max(np.einsum("ij,ij->j", J, J))), 1e-300),
        )
    )
    A = np.vstack([J, math.sqrt(lam) * np.diag(d)])
    b = np.concatenate([-r, np.zeros(theta.size)])
    low = np.maximum(lo - theta, -caps)
    high = np.minimum(hi - theta, caps)
    low, high = np.minimum(low, 0.0), np.maximum(high, 0.0)
    fixed = high - low <= 0
    step = np.zeros_like(theta)
    free = ~fixed
    if free.any():
        res = lsq_linear(A[:, free], b, bounds=(low[free], high[free]), method="bvls")
        step[free] = res.x
    return np.clip(theta + step, lo, hi)
