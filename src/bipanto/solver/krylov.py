"""Preconditioned conjugate gradients with a factorisation of a nearby tangent.

On large sheets (``docs/benchmarks.md``, 300×300 cells: 1.8 M unknowns) one PARDISO
factorisation costs ≈ 10 s and one solve with it well under 1 s. A system with the
tangent of a state near the factorised one is then solved by CG preconditioned with
that factorisation: ``M⁻¹A = I + M⁻¹(A - M)`` has few eigenvalues away from 1 when the
two tangents are alike, so a few solves replace a factorisation. Iterative refinement
(:meth:`~bipanto.solver.sensitivity.SensitivityMixin.refined_solve`) is the same idea without the
Krylov acceleration; it stalls when the contraction ``‖M⁻¹(A - M)‖`` is not small
(a soft mode whose stiffness changed), where CG still converges.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class KrylovResult:
    """Outcome of :func:`pcg`.

    Attributes
    ----------
    x
        Approximate solution ``(n,)``.
    converged
        Whether the acceptance test was met.
    iterations
        Preconditioner applications (solves), the initial one included.
    relative_residual
        ``‖A x - b‖∞ / (‖b‖∞ + max|A| ‖x‖∞)`` at the end.
    reason
        ``"converged"``, ``"maxiter"`` (also when the rate so far cannot reach the
        tolerance within ``maxiter``: the caller factorises sooner) or ``"indefinite"`` (a
        direction of non-positive curvature of ``A`` or ``M``: CG's assumptions fail).
    history
        ``‖A x - b‖∞`` after each solve.
    """

    x: np.ndarray
    converged: bool
    iterations: int
    relative_residual: float
    reason: str
    history: list[float]


def pcg(
    A: sp.spmatrix,
    b: np.ndarray,
    precondition: Callable[[np.ndarray], np.ndarray],
    tol: float,
    maxiter: int,
    x0: np.ndarray | None = None,
    atol: float = 0.0,
    patience: int = 4,
) -> KrylovResult:
    """Solve symmetric positive definite ``A x = b`` by preconditioned CG.

    Parameters
    ----------
    A
        Symmetric matrix ``(n, n)``.
    b
        Right-hand side ``(n,)``.
    precondition
        ``M⁻¹ v`` for a symmetric positive definite ``M ≈ A`` (a factorisation's solve).
    tol
        Accept when ``‖A x - b‖∞ ≤ tol (‖b‖∞ + max|A| ‖x‖∞)`` — the scale-aware test of
        :meth:`~bipanto.solver.sensitivity.SensitivityMixin.refined_solve`.
    maxiter
        Preconditioner applications allowed.
    x0
        Start (default ``M⁻¹ b``, the chord/refinement start).
    atol
        Also accept when ``‖A x - b‖∞ ≤ atol`` (an inexact Newton correction needs its
        linear residual only below a fraction of the nonlinear one).
    patience
        Solves before the rate of the last three may stop CG early (``"maxiter"``) when
        it projects no convergence within ``maxiter``.

    Returns
    -------
    KrylovResult
    """
    amax = float(np.abs(A.data).max()) if A.nnz else 0.0
    bmax = float(np.abs(b).max())
    if x0 is None:
        x = precondition(b)
        its = 1
    else:
        x, its = np.array(x0, dtype=float), 0
    r = b - A @ x

    def rel(x, r):
        return float(np.abs(r).max()) / max(bmax + amax * float(np.abs(x).max()), 1e-300)

    hist = [float(np.abs(r).max())]

    def done(res):
        return res <= tol or hist[-1] <= atol

    def hopeless(res):
        # the geometric rate of the last solves, projected to the remaining ones
        if len(hist) < max(patience, 4) or not res > 0:
            return False
        target = max(tol * hist[-1] / res, atol)  # ‖r‖∞ at which done() would hold
        rate = (hist[-1] / hist[-4]) ** (1 / 3)
        if rate >= 1:
            return True
        return math.log(target / hist[-1]) / math.log(rate) > maxiter - its

    res = rel(x, r)
    if not np.all(np.isfinite(x)):
        return KrylovResult(x, False, its, res, "maxiter", hist)
    if done(res):
        return KrylovResult(x, True, its, res, "converged", hist)
    z = precondition(r)
    its += 1
    p = z.copy()
    rz = float(r @ z)
    while True:
        if not rz > 0:
            return KrylovResult(x, False, its, res, "indefinite", hist)
        Ap = A @ p
        pAp = float(p @ Ap)
        if not pAp > 0:
            return KrylovResult(x, False, its, res, "indefinite", hist)
        a = rz / pAp
        x += a * p
        r -= a * Ap
        res = rel(x, r)
        hist.append(float(np.abs(r).max()))
        if done(res):
            return KrylovResult(x, True, its, res, "converged", hist)
        if its >= maxiter or hopeless(res):
            return KrylovResult(x, False, its, res, "maxiter", hist)
        z = precondition(r)
        its += 1
        rz_new = float(r @ z)
        p *= rz_new / rz
        p += z
        rz = rz_new
