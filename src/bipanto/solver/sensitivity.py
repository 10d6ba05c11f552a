"""Sensitivities and refined linear solves of :class:`~bipanto.solver.newton.PathSolver`.

``dF/dp`` and ``dx/dp`` by implicit differentiation of the equilibrium, and the solves
they (and the predictor's slopes) need with a converged state's own tangent: iterative
refinement on a nearby factorisation, or, for large systems, CG preconditioned by it
(:mod:`.krylov`). :class:`SensitivityMixin` holds the solver's methods.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import scipy.sparse as sp

from ..model import SpringModel
from .krylov import KrylovResult, pcg
from .state import State

#: the path solver's logger: these records keep the name they had in :mod:`.newton`
log = logging.getLogger("bipanto.solver.newton")

#: relative residual at which :meth:`SensitivityMixin.refined_solve` accepts (a direct solve
#: of the A1 tangent reaches ~1e-16; sensitivities are compared with FD to 1e-8)
REFINE_TOL = 1e-13
#: refinement solves before :meth:`SensitivityMixin.refined_solve` factorises after all
REFINE_STEPS = 4
#: the same for the sensitivities (``patient``): a refactorisation also makes the next
#: step's chord try rebuild the old factor (a new PARDISO analysis, ~4 ms on A1), so slow
#: refinements (A1, B1: ×0.03 per solve, 6-7 solves of 0.1 ms) are let run
PATIENT_STEPS = 8
#: preconditioned CG solves (:mod:`.krylov`) before a refined solve of a large system
#: factorises after all
KRYLOV_MAXITER = 25
#: CG solves before its rate may stop it early (:func:`.krylov.pcg`): a solve is ≈ 0.3 s
#: against ≈ 9 s per factorisation at 300×300 cells, and CG gains slowly over its first
#: solves (4 of them stopped it at 3e-4 where 1e-8 was asked, on steps 1, 2, 9 and 10)
KRYLOV_PATIENCE = 10


class SensitivityMixin:
    """Sensitivities and refined solves for :class:`~bipanto.solver.newton.PathSolver`.

    Methods of the path solver, kept here by concept: they read the solver's model,
    reduction, factoriser and counters, and factorise with its methods.
    """

    def _sensitivities(self, s: State, solve, slope: bool = False, positions: bool = True):
        """``dF/dp`` and ``dx/dp`` by implicit differentiation of the equilibrium.

        ``A [dz; dλ] = -[J^T ∂f/∂p; 0]`` with ``A = [[K_r, G^T], [G, 0]]``, then
        ``dF/dp = ∂f/∂p·q_u + ((K + Σλ g_qq) q_u)·(J dz) + dλ·(G_q q_u)``.

        Without ``positions`` only the load column ``A [dz/du; dλ/du] = -[J^T (K +
        Σλ g_qq) q_u; G_q q_u]`` (the predictor's slope) is solved: ``A`` is
        symmetric, so the last two terms of ``dF/dp`` are ``(dz/du)·(J^T ∂f/∂p)``
        (adjoint) — one column instead of one per parameter plus the slope.

        ``solve`` may hold the tangent of an earlier Newton iterate
        (:attr:`factored_state`): the solve is then refined against this state's
        own tangent (:meth:`refined_solve`) instead of refactorising.

        Returns ``{p: (dF/dp, dx/dp (n_nodes, 2) or None)}``; with ``slope``, also
        ``dz/du`` ``(nz,)``, solved in the same refined solve.
        """
        red = self.red
        f_p = self.model.force_parameter_derivatives(s.q) if positions else None
        Kqu, gu = self._load_tangent(s)
        b_u = red.JT(Kqu, s.w)
        if s.c.size:
            b_u = np.concatenate([b_u, gu])
        # columns: the parameters' (with positions), then the load's (slope or adjoint)
        cols = []
        if positions:
            names = sorted(f_p)
            B = np.stack([red.JT(f_p[p], s.w) for p in names], axis=1)
            cols.append(np.vstack([B, np.zeros((s.c.size, len(names)))]) if s.c.size else B)
        if slope or not positions:
            cols.append(b_u[:, None])
        rhs = np.column_stack(cols)
        if self.factored_state is s and not self.single:
            sol = -solve(rhs)
            self.n_solves += 1
        else:
            sol = -self.refined_solve(s, solve, rhs, patient=not positions)
        dz_du = sol[: red.nz, -1]
        if not positions:  # (dz/du)·(J^T ∂f/∂p) = ∂f/∂p · (J dz/du): dF/dp = ∂f/∂p · dq/du
            out = {p: (v, None) for p, v in self._parameter_work(s, red.q_u + red.Jv(dz_du, s.w))}
            return (out, dz_du) if slope else out
        out = {}
        for k, p in enumerate(names):
            dq = red.Jv(sol[: red.nz, k], s.w)
            dF = float(f_p[p] @ red.q_u + Kqu @ dq)
            if gu.size:
                dF += float(sol[red.nz :, k] @ gu)
            out[p] = (dF, dq.reshape(-1, 2))
        if slope:
            return out, dz_du
        return out

    def _parameter_work(self, s: State, dq: np.ndarray) -> list[tuple[str, float]]:
        """``(p, ∂f/∂p · dq)`` for every parameter, sorted by name, at state ``s``.

        A :class:`~bipanto.model.SpringModel` without extra terms has ``∂f/∂k = f / k``
        per spring: the products come from the element forces ``s`` carries (0.02 against
        0.07 ms for A1's assembled ``∂f/∂p``); other models assemble their ``∂f/∂p``.
        """
        m = self.model
        if m.extra_terms or type(m).force_parameter_derivatives is not (
            SpringModel.force_parameter_derivatives
        ):
            f_p = m.force_parameter_derivatives(s.q)
            return [(p, float(f_p[p] @ dq)) for p in sorted(f_p)]
        out: dict[str, float] = {}
        for t, v in zip(m.terms, s.vals):
            w = np.einsum("ej,ej->e", v.force, dq[v.dofs]) / t.k
            for p, idx in t.parameter_groups():
                out[p] = out.get(p, 0.0) + float(w[idx].sum())
        return sorted(out.items())

    def refined_solve(
        self, s: State, solve, B: np.ndarray, tol: float | None = None, patient: bool = False
    ) -> np.ndarray:
        """``A⁻¹ B`` for the reduced (augmented) tangent ``A`` of ``s``, by iterative
        refinement on ``solve``, a factorisation of a nearby tangent.

        From an iterate one Newton correction away, each refinement step gains the
        factor ``‖A_old⁻¹(A - A_old)‖`` — about the residual contraction of that
        correction (1e-4 on A1) — so two or three solves give a residual at round-off,
        for the price of one refill and no factorisation. Accepted when
        ``‖A X - B‖∞ ≤`` :data:`REFINE_TOL` ``(‖B‖∞ + max|A| ‖X‖∞)``; if the
        refinement stalls (a solve that does not gain 10×, or :data:`REFINE_STEPS` of
        them), ``A`` is factorised after all; ``patient``: while each solve gains 2× and
        the rate projects convergence within :data:`PATIENT_STEPS`. ``tol`` replaces
        :data:`REFINE_TOL`.
        """
        tol = REFINE_TOL if tol is None else tol
        A = self.reduced_tangent(s)
        if self.large:
            X = self._krylov_solve(A, solve, B, tol)
        else:
            X = self._refine(A, solve, B, tol, patient)
        if X is not None:
            return X
        # not converged: factorise A itself
        self.factored_state = None
        fresh, _ = self._factor(s, A)
        self.factored_state = s
        self.refactored = fresh
        if self.single:  # a single-precision factor: CG on A with it (a few solves)
            X = self._krylov_solve(A, fresh, B, tol)
            if X is not None:
                return X
        self.n_solves += 1
        return fresh(B)

    def _refine(
        self, A: sp.spmatrix, solve, B: np.ndarray, tol: float, patient: bool
    ) -> np.ndarray | None:
        """Iterative refinement of ``A⁻¹ B`` on ``solve`` (see :meth:`refined_solve`), or
        ``None`` when it stalls."""
        X = solve(B)
        self.n_solves += 1
        amax = float(np.abs(A.data).max()) if A.nnz else 0.0  # abs(A) copies: 0.3 ms on A1
        last = math.inf
        steps = PATIENT_STEPS if patient else REFINE_STEPS
        for k in range(steps):
            R = B - A @ X
            rel = np.abs(R).max() / max(np.abs(B).max() + amax * np.abs(X).max(), 1e-300)
            if rel <= tol:
                return X
            c = rel / last  # contraction of the last refinement (0 before the first)
            if not patient and not c < 0.1:
                break  # not contracting: factorise A itself
            if patient and (c >= 0.5 or (c > 0 and math.log(tol / rel) / math.log(c) > steps - k)):
                break  # not contracting, or too slowly to finish in time
            last = rel
            X = X + solve(R)
            self.n_solves += 1
            self.n_refinements += 1
        log.debug("refinement stalled at relative residual %.2g: refactorising", last)
        return None

    def _krylov_solve(self, A, solve, B: np.ndarray, tol: float) -> np.ndarray | None:
        """``A⁻¹ B`` column by column by CG preconditioned with ``solve``, or ``None``
        if a column misses ``tol`` within :data:`KRYLOV_MAXITER` solves (see
        :mod:`.krylov`; accepted by the same residual test as the refinement)."""
        X = np.empty((A.shape[0], B.shape[1]))
        for j in range(B.shape[1]):
            out = self._pcg(A, B[:, j], solve, tol, KRYLOV_MAXITER, 0.0, "refined solve")
            if not out.converged:
                return None
            X[:, j] = out.x
        return X

    def _pcg(self, A, b, solve, tol: float, maxiter: int, atol: float, what: str):
        """:func:`.krylov.pcg` with the solver's counters and timers; a miss is logged.

        Not tried when the preconditioner (the last factorisation) is indefinite: CG needs
        it positive definite and stopped after 2-3 solves on every such try (300×300
        cells, steps 8-10).
        """
        if self.factorizer.n_negative:
            return KrylovResult(np.zeros_like(b), False, 0, math.inf, "indefinite", [math.inf])
        t0 = time.perf_counter()
        out = pcg(A, b, solve, tol, maxiter, atol=atol, patience=KRYLOV_PATIENCE)
        self.timings["solve"] += time.perf_counter() - t0
        self.n_solves += out.iterations
        self.n_krylov += out.iterations
        if not out.converged:
            log.info(
                "CG (%s) on a %d-unknown tangent: %s after %d solves (residual %.2g N, "
                "relative %.2g)",
                what,
                A.shape[0],
                out.reason,
                out.iterations,
                out.history[-1],
                out.relative_residual,
            )
        return out
