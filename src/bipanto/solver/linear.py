"""Sparse direct factorisations behind one interface.

SuperLU (scipy) is always available. The reduced tangent is symmetric, so
SuperLU runs in its symmetric mode (diagonal pivots preferred). The column
ordering is chosen by size, as measured by ``benchmarks/bench_linear.py``:
on the A1 tangent (1618 unknowns) MMD(AᵀA+A) takes 3.1 ms against 5.7 ms for
the default COLAMD with partial pivoting; on a 30×30-cell sheet (18k unknowns)
MMD takes 0.7–0.8 s but COLAMD in symmetric mode 0.3 s. Should the diagonal
pivots fail (an exactly singular pivot), it refactorises with threshold
pivoting.
CHOLMOD (scikit-sparse) is used when asked for and importable, for SPD
tangents; a failed Cholesky falls back to SuperLU. On large systems SuperLU's
fill is prohibitive (a 300×300-cell sheet was killed at 24 GB), so an indefinite
tangent there is solved exactly by MINRES preconditioned with the Cholesky
factor of the slightly shifted ``A + βI`` (9 iterations, 18 s instead of 370 s
for CHOLMOD's simplicial LDLᵀ on the 1.8M-unknown tangent that needed it; see
``docs/benchmarks.md``), with LDLᵀ and then SuperLU behind it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

Solve = Callable[[np.ndarray], np.ndarray]
log = logging.getLogger(__name__)


class SingularTangentError(RuntimeError):
    """The (reduced) tangent could not be factorised."""


def cholmod_available() -> bool:
    """Whether scikit-sparse's CHOLMOD can be imported."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


class _CheckedSolve:
    """Solves by an unpivoted factorisation or MINRES, verified by the residual of every
    solve; an inaccurate one is redone by the fallback solver, built on first need."""

    def __init__(self, solve: Solve, A: sp.spmatrix, fallback) -> None:
        self._solve, self._A, self._fallback, self._backup = solve, A, fallback, None
        self._amax = float(abs(A).max()) if A.nnz else 0.0

    def __call__(self, b: np.ndarray) -> np.ndarray:
        if self._backup is not None:
            return self._backup(b)
        x = self._solve(b)
        r = self._A @ x - b
        scale = np.abs(b).max() + self._amax * np.abs(x).max()
        rel = np.abs(r).max() / max(scale, 1e-300)
        if np.all(np.isfinite(x)) and rel <= 1e-10:
            return x
        log.info(
            "solve of a %d-unknown system inaccurate (relative residual %.2g > 1e-10): "
            "redone by the fallback factorisation",
            self._A.shape[0],
            rel,
        )
        self._backup = self._fallback()
        return self._backup(b)


def _minres(A: sp.spmatrix, F) -> Solve:
    """``solve(b)`` by MINRES on symmetric ``A`` with the SPD preconditioner ``F``."""
    M = spla.LinearOperator(A.shape, matvec=F, dtype=float)

    def solve(b: np.ndarray) -> np.ndarray:
        B = b.reshape(b.shape[0], -1)
        X = np.empty_like(B, dtype=float)
        for j in range(B.shape[1]):
            # rtol far below the acceptance test of _CheckedSolve: MINRES stops on
            # the preconditioned residual, which can under-read the true one
            its = [0]

            def count(_, its=its):
                its[0] += 1

            X[:, j] = spla.minres(
                A, B[:, j], M=M, rtol=1e-13, maxiter=MINRES_MAXITER, callback=count
            )[0]
            log.debug("MINRES: %d iterations", its[0])
        return X.reshape(b.shape)

    return solve


#: MINRES iterations before a shifted-Cholesky solve gives way to LDL^T: 9 sufficed on the
#: 300×300-cell tangent (shift 1e-8); each costs one solve (0.6 s there), so a miss stays cheap
MINRES_MAXITER = 30
#: log10 of the first shift tried (relative to the largest diagonal entry), per pattern
FIRST_SHIFT = -10
#: CHOLMOD factorises systems at least this large supernodally (BLAS-3 on dense blocks)
SUPERNODAL = 5_000
#: systems at least this large avoid SuperLU on indefinite tangents (see Factorizer)
LARGE = 50_000


class Factorizer:
    """Repeated factorisations of matrices with one sparsity pattern.

    With CHOLMOD the symbolic analysis (fill-reducing ordering) is done once per
    pattern and reused by every Newton iteration; an indefinite matrix falls
    back to SuperLU for that factorisation.

    Parameters
    ----------
    method
        ``"auto"`` (CHOLMOD if installed, else SuperLU), ``"cholmod"`` or ``"splu"``.
    """

    def __init__(self, method: str = "auto") -> None:
        if method not in ("auto", "cholmod", "splu"):
            raise ValueError(f"linear solver must be auto, cholmod or splu, got {method!r}")
        use = method != "splu" and cholmod_available()
        self.method = "cholmod" if use else "splu"
        self._symbolic = None
        self._key: tuple | None = None
        self._mode = "simplicial"
        self._ldl_symbolic = None
        self._ldl_key: tuple | None = None
        self._shift_exponent: int | None = FIRST_SHIFT
        #: indefinite matrices met, and how many of them MINRES solved
        self.fallbacks = 0
        self.shifted = 0

    def __call__(self, A: sp.spmatrix, symmetric: bool = True) -> Solve:
        """Factorise ``A``; return ``solve(b)``."""
        if self.method != "cholmod" or not symmetric:
            return factorize(A, "splu", symmetric)
        from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze

        A = sp.csc_matrix(A)
        A.sort_indices()
        key = (A.shape, A.nnz)
        if (
            self._key is None
            or self._key[0] != key
            or not (
                np.array_equal(self._key[1], A.indptr) and np.array_equal(self._key[2], A.indices)
            )
        ):
            # METIS nested dissection: on the 30×30-cell sheet (18k unknowns)
            # it halves the fill of AMD (1.2M vs 3.8M) and factorises 4x faster;
            # simplicial wins on small systems, supernodal on large ones
            mode = "simplicial" if A.shape[0] < SUPERNODAL else "supernodal"
            self._mode = mode
            try:
                self._symbolic = analyze(A, mode=mode, ordering_method="metis")
            except Exception:  # a SuiteSparse build without METIS
                self._symbolic = analyze(A, mode=mode)
            self._key = (key, A.indptr.copy(), A.indices.copy())
            self._shift_exponent = FIRST_SHIFT
        try:
            F = self._symbolic.cholesky(A)
        except CholmodNotPositiveDefiniteError:
            F = None
        # simplicial CHOLMOD computes an unpivoted LDL^T that does not fail on
        # indefinite matrices: require a positive D, else pivot with SuperLU
        if F is not None and (self._mode == "supernodal" or np.all(F.D() > 0)):
            return F
        self.fallbacks += 1
        if A.shape[0] >= LARGE:
            # SuperLU's fill on a large indefinite tangent exhausts memory (a 300×300-cell
            # sheet was killed at 24 GB): solve by MINRES preconditioned with a shifted
            # Cholesky factor, else CHOLMOD's unpivoted LDL^T, each accepted only if its
            # solves are accurate
            if self._mode == "supernodal":
                solve = self._shifted(A)
                if solve is not None:
                    return solve
            solve = self._ldlt(A)
            if solve is not None:
                return solve
        return factorize(A, "splu", symmetric)

    def _shifted(self, A: sp.csc_matrix) -> Solve | None:
        """MINRES on an indefinite ``A``, preconditioned by ``chol(A + βI)``, or ``None``.

        ``β`` climbs from ``1e-10`` of the largest diagonal entry by factors of
        100 up to ``1e-6`` until the shifted matrix is positive definite; the
        exponent that worked is where the next indefinite tangent starts (along
        a path they are alike). A shift just past a tiny negative eigenvalue
        leaves few eigenvalues of the preconditioned matrix away from 1: on the
        300×300-cell sheet ``β = 1e-8`` of the diagonal took MINRES 9 iterations.
        A clearly indefinite tangent needs a shift that squeezes the many soft
        modes of a large sheet (``1e-4``: 200 iterations, 124 s, still 3e-9
        off), so the ladder stops at ``1e-6``; once it has failed, later
        indefinite tangents of the same pattern go straight to LDLᵀ.
        """
        from sksparse.cholmod import CholmodNotPositiveDefiniteError

        if self._shift_exponent is None:
            return None
        scale = float(np.abs(A.diagonal()).max())
        for e in range(self._shift_exponent, -5, 2):
            try:
                F = self._symbolic.cholesky(A, beta=scale * 10.0**e)
            except CholmodNotPositiveDefiniteError:
                continue
            self._shift_exponent = e
            self.shifted += 1
            log.info(
                "indefinite tangent (%d unknowns): MINRES preconditioned by chol(A + %.2g I)",
                A.shape[0],
                scale * 10.0**e,
            )
            return _CheckedSolve(_minres(A, F), A, lambda: self._ldlt(A) or factorize(A, "splu"))
        self._shift_exponent = None
        return None

    def _ldlt(self, A: sp.csc_matrix) -> Solve | None:
        """Unpivoted LDL^T of an indefinite ``A`` with a residual check, or ``None``."""
        from sksparse.cholmod import analyze

        if self._ldl_symbolic is None or self._ldl_key != self._key[0]:
            try:
                self._ldl_symbolic = analyze(A, mode="simplicial", ordering_method="metis")
            except Exception:
                self._ldl_symbolic = analyze(A, mode="simplicial")
            self._ldl_key = self._key[0]
        try:
            F = self._ldl_symbolic.cholesky(A)
        except Exception:
            return None
        return _CheckedSolve(F, A, lambda: factorize(A, "splu", True))


def factorize(A: sp.spmatrix, method: str = "splu", symmetric: bool = True) -> Solve:
    """Factorise ``A`` and return a function solving ``A x = b`` (b 1-D or 2-D)."""
    if method == "cholmod":
        return Factorizer("cholmod")(A, symmetric)
    A = sp.csc_matrix(A)
    if symmetric:
        try:
            order = "MMD_AT_PLUS_A" if A.shape[0] < 5000 else "COLAMD"
            # small threshold: diagonal pivots unless one is < 1 % of its column
            lu = spla.splu(
                A, permc_spec=order, diag_pivot_thresh=0.01, options={"SymmetricMode": True}
            )
            return lu.solve
        except RuntimeError:
            pass
    try:
        lu = spla.splu(A, permc_spec="COLAMD")
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularTangentError(str(exc)) from None
    return lu.solve
