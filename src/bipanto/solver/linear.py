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
import threading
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
        self._amax = float(np.abs(A.data).max()) if A.nnz else 0.0  # abs(A): a copy, 0.3 ms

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


#: the backends ``"auto"`` tries, in order (see docs/benchmarks.md, "Linear solvers")
AUTO_ORDER = ("pardiso", "cholmod", "qdldl", "splu")
METHODS = ("auto", *AUTO_ORDER)


def qdldl_available() -> bool:
    """Whether the ``qdldl`` wheel can be imported."""
    try:
        import qdldl  # noqa: F401
    except ImportError:
        return False
    return True


def available_methods() -> list[str]:
    """Backends importable in this environment, in ``"auto"``'s order of preference."""
    from . import pardiso

    ok = {
        "pardiso": pardiso.available(),
        "cholmod": cholmod_available(),
        "qdldl": qdldl_available(),
        "splu": True,
    }
    return [m for m in AUTO_ORDER if ok[m]]


class _Generation:
    """``solve(b)`` of one factorisation of a pattern-reusing backend.

    The backend object is refactorised in place by the next Newton iteration;
    a solve kept from an earlier factorisation then refactorises its own
    matrix afresh instead of silently using newer values (``A is None``: it
    raises instead).
    """

    def __init__(self, owner, A: sp.spmatrix, rebuild) -> None:
        self._owner, self._gen, self._A, self._rebuild = owner, owner.generation, A, rebuild
        self._own = None

    def __call__(self, b: np.ndarray) -> np.ndarray:
        if self._own is None and self._owner.generation == self._gen:
            return self._owner.solve(b)
        if self._own is None:
            if self._A is None:
                raise RuntimeError(
                    f"a single-precision factorisation of {self._owner.key[0][0]} unknowns "
                    "was solved with after its pattern was refactorised (it keeps no matrix "
                    "to rebuild from); solve with the newest factorisation"
                )
            self._own = self._rebuild(self._A)
        return self._own(b)


class _Refactor:
    """A backend that analyses a pattern once and refactorises it in place."""

    def __init__(self, method: str, A: sp.spmatrix, single: bool = False) -> None:
        self.method = method
        self.generation = 0
        self.key = _pattern_key(A)
        self.single = single and method == "pardiso"
        if method == "pardiso":
            from .pardiso import SymmetricPardiso

            self._F = SymmetricPardiso(A, single=self.single)
        else:
            import qdldl

            self._F = qdldl.Solver(sp.csc_matrix(A))
            self._fresh = True
        self.n_negative: int | None = None
        self.n_perturbed = 0

    def factor(self, A: sp.spmatrix) -> None:
        """Numerical factorisation of ``A`` (same pattern); sets :attr:`n_negative`."""
        self.generation += 1
        if self.method == "pardiso":
            self._F.factor(A)
            self.n_negative, self.n_perturbed = self._F.n_negative, self._F.n_perturbed
            return
        if not self._fresh:
            self._F.update(sp.csc_matrix(A))
        self._fresh = False
        # unpivoted LDLᵀ is a congruence: the signs of D are the inertia of A (Sylvester)
        d = self._F.factors()[1]
        if not np.all(np.isfinite(d)) or np.any(d == 0):
            raise SingularTangentError("qdldl: zero or non-finite pivot")
        self.n_negative = int(np.count_nonzero(d < 0))

    @property
    def alive(self) -> bool:
        """Whether the backend's analysis still exists (PARDISO: not yet finalised)."""
        return self.method != "pardiso" or self._F.alive

    def reset(self) -> None:
        """Free the numerical factor and forget the last matrix (the analysis stays)."""
        self.generation += 1  # solves of the last factorisation rebuild their own
        if self.method == "pardiso":
            self._F.reset()
        self.n_negative, self.n_perturbed = None, 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve with the last factorisation; ``b`` ``(n,)`` or ``(n, k)``."""
        if self.method == "pardiso":
            return self._F.solve(b)
        if b.ndim == 1:
            return self._F.solve(b)
        return np.stack([self._F.solve(b[:, j]) for j in range(b.shape[1])], axis=1)


#: analysed PARDISO patterns up to this many unknowns are kept for the next solver
POOL_UNKNOWNS = 100_000
#: analyses kept, least recently returned dropped first
POOL_SIZE = 8
_POOL: list[_Refactor] = []
_POOL_LOCK = threading.Lock()


def _take(method: str, A: sp.csr_matrix, single: bool = False) -> _Refactor:
    """A backend analysed for ``A``'s pattern: from the pool, else analysed now.

    A fit simulates the same experiments again and again, each time with a new
    :class:`Factorizer`; PARDISO's analysis of the A1 pattern (METIS ordering,
    symbolic factorisation) costs ~3 factorisations. A pooled backend belongs to
    one Factorizer at a time (taken out, put back when that one is done); solves
    kept from its previous owner refactorise their own matrix (:class:`_Generation`).
    """
    if method == "pardiso" and A.shape[0] <= POOL_UNKNOWNS:
        with _POOL_LOCK:
            for i, R in enumerate(_POOL):
                if R.alive and R.single == single and _same_pattern(R.key, A):
                    return _POOL.pop(i)
    return _Refactor(method, A, single)


def _recycle(R: _Refactor | None) -> None:
    """Put ``R`` back into the pool (its numerical factor freed), if it qualifies."""
    if R is None or R.method != "pardiso" or R.key[0][0] > POOL_UNKNOWNS or not R.alive:
        return  # (not alive: finalised with its owner's reference cycle, see PardisoLDL)
    R.reset()
    with _POOL_LOCK:
        _POOL.append(R)
        while len(_POOL) > POOL_SIZE:
            _POOL.pop(0)


def _pattern_key(A: sp.spmatrix) -> tuple:
    token = getattr(A, "pattern_token", None)  # read before csr_matrix() makes a new object
    A = sp.csr_matrix(A)
    # copies to compare with, and the token of a refilled assembly.ReducedPattern
    return (A.shape, A.nnz, A.indptr.copy(), A.indices.copy(), token)


def _same_pattern(key: tuple | None, A: sp.csr_matrix) -> bool:
    if key is None or key[0] != A.shape or key[1] != A.nnz:
        return False
    token = getattr(A, "pattern_token", None)
    if token is not None and key[4] is token:
        return True  # refills of one assembly.ReducedPattern: nothing to compare
    return np.array_equal(key[2], A.indptr) and np.array_equal(key[3], A.indices)


class Factorizer:
    """Repeated factorisations of matrices with one sparsity pattern.

    Every backend analyses a sparsity pattern once (fill-reducing ordering)
    and reuses it for every Newton iteration. After each factorisation of a
    symmetric matrix, :attr:`n_negative` holds its number of negative
    eigenvalues when the backend knows it (LDLᵀ pivots of PARDISO or qdldl; 0
    after a successful Cholesky), else ``None``.

    Parameters
    ----------
    method
        ``"auto"`` (the first importable of PARDISO, CHOLMOD, qdldl, SuperLU),
        ``"pardiso"`` (MKL PARDISO LDLᵀ from the ``pypardiso`` wheel; symmetric
        indefinite, supernodal, inertia), ``"cholmod"`` (scikit-sparse; SPD, an
        indefinite tangent falls back as described in the module docstring),
        ``"qdldl"`` (LDLᵀ wheel without pivoting; inertia) or ``"splu"``.
        A named backend that is not installed is an error.
    pool
        Take PARDISO analyses of small patterns from a process-wide pool and put
        them back when done (see :func:`_take`).
    single_from
        PARDISO factorises matrices of at least this many unknowns in single
        precision (half the memory of the factor; see
        :class:`~bipanto.solver.pardiso.PardisoLDL`). Their solves are accurate to
        about ``1e-7·cond`` and are not residual-checked here: only for callers that
        refine every solve. ``None``: always double precision.
    """

    def __init__(
        self, method: str = "auto", pool: bool = True, single_from: int | None = None
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"linear solver must be one of {', '.join(METHODS)}, got {method!r}")
        have = available_methods()
        if method == "auto":
            method = have[0]
        elif method not in have:
            raise ValueError(
                f"linear solver {method!r} is not installed (available: {', '.join(have)}); "
                + {
                    "pardiso": "pip install pypardiso",
                    "cholmod": "pip install 'bipanto[cholmod]' (needs libsuitesparse-dev)",
                    "qdldl": "pip install qdldl",
                }[method]
            )
        self.method = method
        self._pool = pool
        self.single_from = single_from
        self._symbolic = None
        self._key: tuple | None = None
        self._mode = "simplicial"
        self._ldl_symbolic = None
        self._ldl_key: tuple | None = None
        self._shift_exponent: int | None = FIRST_SHIFT
        self._refactor: _Refactor | None = None
        #: negative eigenvalues of the last symmetric matrix factorised, if known
        self.n_negative: int | None = None
        #: indefinite matrices met, and how many of them MINRES solved
        self.fallbacks = 0
        self.shifted = 0

    def __call__(self, A: sp.spmatrix, symmetric: bool = True) -> Solve:
        """Factorise ``A``; return ``solve(b)``."""
        self.n_negative = None
        if not symmetric or self.method == "splu":
            return factorize(A, "splu", symmetric)
        if self.method in ("pardiso", "qdldl"):
            return self._pattern_ldl(A)
        return self._cholmod(A, symmetric)

    def _pattern_ldl(self, A: sp.spmatrix) -> Solve:
        if not isinstance(A, sp.csr_matrix):
            A = sp.csr_matrix(A)
        if not A.has_sorted_indices:
            A = A.copy()
            A.sort_indices()
        if A.shape[0] == 0:
            self.n_negative = 0
            return lambda b: np.zeros_like(b, dtype=float)
        if self._refactor is None or not _same_pattern(self._refactor.key, A):
            if self._pool:
                _recycle(self._refactor)
            self._refactor = None  # free the old analysis first (large sheets)
            single = self.single_from is not None and A.shape[0] >= self.single_from
            try:
                make = _take if self._pool else _Refactor
                self._refactor = make(self.method, A, single)
            except Exception as exc:  # a backend error code: SuperLU decides
                log.info("%s analysis failed (%s): SuperLU instead", self.method, exc)
                self.fallbacks += 1
                return factorize(A, "splu", True)
        R = self._refactor
        try:
            R.factor(A)
        except SingularTangentError:
            self.fallbacks += 1
            return factorize(A, "splu", True)
        except Exception as exc:  # a backend error code: SuperLU decides
            log.info("%s factorisation failed (%s): SuperLU instead", self.method, exc)
            self.fallbacks += 1
            return factorize(A, "splu", True)
        self.n_negative = R.n_negative

        method, single_from = self.method, self.single_from

        def rebuild(M):
            # a fresh analysis of the same backend (SuperLU's fill would not fit on a
            # sheet), its own for good: a pooled one would be reset under the solve
            return Factorizer(method, pool=False, single_from=single_from)(M)

        # a single-precision factorisation (large systems, Factorizer.single_from) keeps
        # no reference to A: its owner hands the newest factorisation on, and holding A
        # kept one more reduced tangent alive (300×300 cells: 0.36 GB)
        solve = _Generation(R, None if R.single else A, rebuild)
        if self.method == "qdldl" or (R.n_perturbed and not R.single):
            # no pivoting (qdldl) or perturbed pivots (PARDISO): accept solves by residual
            return _CheckedSolve(solve, A, lambda: factorize(A, "splu", True))
        return solve

    def __del__(self) -> None:
        try:
            if self._pool:
                _recycle(self._refactor)
        except Exception:  # interpreter shutdown
            pass

    def _cholmod(self, A: sp.spmatrix, symmetric: bool) -> Solve:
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
            self.n_negative = 0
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
    if method != "splu":
        return Factorizer(method)(A, symmetric)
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
