"""MKL PARDISO (from the ``pypardiso``/``mkl`` wheels) as a symmetric-indefinite LDLᵀ.

Real symmetric indefinite mode (``mtype = -2``): supernodal, multithreaded,
Bunch–Kaufman pivoting inside supernodes with pivot perturbation, METIS
nested-dissection ordering. The symbolic analysis (phase 11) is done once per
sparsity pattern; every Newton iteration pays only the numerical factorisation
(phase 22) and the solves (phase 33). The factorisation reports its inertia
(numbers of positive and negative pivots), which is the stability count of
the tangent (Sylvester's law of inertia).

Only ``pypardiso``'s loader of the ``mkl_rt`` library is used; the calls go
straight to ``pardiso()`` with zero-based indices (``iparm(35) = 1``), so no
index copies are made per call.
"""

from __future__ import annotations

import ctypes
import os
import threading

import numpy as np
import scipy.sparse as sp


def available() -> bool:
    """Whether MKL PARDISO can be loaded (``pip install pypardiso``)."""
    try:
        _library()
    except (ImportError, OSError):
        return False
    return True


_LIB = None
_LOCK = threading.Lock()


def _library():
    """The ``pardiso`` C function from ``mkl_rt``, loaded once per process."""
    global _LIB
    with _LOCK:
        if _LIB is None:
            import pypardiso

            lib = pypardiso.PyPardisoSolver().libmkl
            threads = lib.MKL_Set_Num_Threads_Local
            threads.argtypes = [ctypes.c_int]
            threads.restype = ctypes.c_int
            # our own prototype of pardiso(): 16 raw addresses, no per-call pointer
            # objects (their construction was ~25 µs of a 80-µs solve of the A1 tangent)
            proto = ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * 16))
            _LIB = (proto(ctypes.cast(lib.pardiso, ctypes.c_void_p).value), threads)
    return _LIB


#: systems below this many unknowns factorise on one MKL thread: threads only cost there
#: (A1 tangent, 1.6k unknowns: 1.0-300 ms with two against a steady 1.4 ms with one)
PARALLEL_UNKNOWNS = 50_000


#: MKL threads of the large systems of this process, chosen once (see :func:`_threads_for`)
_LARGE_THREADS: int | None = None


def _threads_for(n: int) -> int:
    """MKL threads for an ``n``-unknown system (0: MKL's default, all cores).

    One below :data:`PARALLEL_UNKNOWNS`; from there on all cores, unless the 1-minute
    load average says they are busy (``≥`` the number of cores). The load is read once
    per process, at the first analysis of a large pattern, and that choice is kept for
    every later one: a path of a large sheet analyses several patterns (Cholesky, then
    LDLᵀ), and a choice per analysis made two runs of the same command use different
    thread counts with the load of the moment (and differ in the last bits). On the
    shared 2-core machine of ``docs/benchmarks.md`` two threads took a 100×100-cell
    sheet from 20.4 to 13.6 s at load 2, but made a 50×50 one 1.8× slower at load 5 (a
    thread waiting for a busy core stalls the others). ``BIPANTO_PARDISO_THREADS``
    overrides the rule (e.g. 1, 2, or 0 for MKL's default).
    """
    global _LARGE_THREADS
    env = os.environ.get("BIPANTO_PARDISO_THREADS", "")
    if env.strip():
        try:
            return max(int(env), 0)
        except ValueError:
            raise ValueError(f"BIPANTO_PARDISO_THREADS must be an integer, got {env!r}") from None
    cores = os.cpu_count() or 1
    if n < PARALLEL_UNKNOWNS or cores < 2:
        return 1
    with _LOCK:
        if _LARGE_THREADS is None:
            try:
                load = os.getloadavg()[0]
            except (AttributeError, OSError):  # not on every platform
                load = float(cores)
            _LARGE_THREADS = 0 if load < cores else 1
        return _LARGE_THREADS


#: systems below this many unknowns solve several right-hand sides one by one
SMALL = 10_000


class PardisoError(RuntimeError):
    """PARDISO returned a non-zero error code (:attr:`code`)."""

    def __init__(self, message: str, code: int = 0) -> None:
        super().__init__(message)
        self.code = code


class PardisoLDL:
    """Repeated LDLᵀ factorisations of symmetric matrices with one sparsity pattern.

    Parameters
    ----------
    A
        The first matrix (full symmetric storage, any scipy sparse format);
        its upper triangle, with every diagonal entry stored, defines the
        pattern that is analysed once.
    mtype
        2: Cholesky (symmetric positive definite; fails with error -4 at a
        non-positive pivot), -2: Bunch–Kaufman LDLᵀ (symmetric indefinite).
    single
        Factorise in single precision (``iparm(28) = 1``): half the memory of the
        factor (300×300 cells: 1.4 instead of 2.7 GB), solves accurate to about
        ``1e-7·cond`` — for callers that refine every solve (CG, iterative
        refinement). Values and right-hand sides are rounded to float32; solutions
        come back as float64.
    like
        A handle analysed for the same pattern whose index arrays this one shares
        (the other ``mtype`` of :class:`SymmetricPardiso`; 0.3 GB at 300×300 cells).

    Attributes
    ----------
    n_negative, n_positive : int
        Inertia of the last factorisation (negative / positive pivots of D).
    n_perturbed : int
        Pivots PARDISO perturbed (``≈ 1e-8·‖A‖``) in the last factorisation;
        the solves are then refined iteratively and checked by the caller.
    """

    def __init__(
        self,
        A: sp.spmatrix,
        mtype: int = -2,
        single: bool = False,
        like: PardisoLDL | None = None,
    ) -> None:
        if mtype not in (2, -2):
            raise ValueError(f"mtype must be 2 (SPD) or -2 (symmetric indefinite), got {mtype}")
        self._fn, self._threads = _library()
        A = self._csr(A)
        n = A.shape[0]
        self.n = n
        if like is not None:
            self._take, self.indptr, self.indices = like._take, like.indptr, like.indices
        else:
            self._upper_pattern(A)
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        ip = self.iparm
        ip[0] = 1  # user-supplied iparm
        ip[1] = 2  # METIS nested dissection
        # 0: two steps of iterative refinement only when pivots were perturbed; a
        # positive count makes every solve compute a residual first (A1: 0.2 against
        # 0.08 ms per solve of the 1.6k-unknown tangent)
        ip[7] = 0
        ip[9] = 8  # perturb pivots below 1e-8 · norm
        ip[10] = 0  # no scaling (symmetric indefinite default)
        ip[12] = 0  # no weighted matching (keeps Bunch–Kaufman inertia exact)
        ip[17] = -1  # report nnz(L)
        ip[20] = 1  # Bunch–Kaufman 1×1/2×2 pivoting
        # not the two-level factorisation (iparm[23] = 1), though it is 20 % faster on
        # the A1 tangent: its Cholesky accepted 5 of 200 random indefinite matrices
        # without the error -4 that sends them to the LDLᵀ (and a NaN 1×1 factor)
        ip[23] = 0
        ip[27] = 1 if single else 0
        ip[34] = 1  # zero-based indices
        self.mtype = mtype
        self.single = single
        self._dtype = np.float32 if single else np.float64
        # scalar arguments in one array, passed by address: maxfct, mnum, mtype, phase,
        # n, nrhs, msglvl, error
        self._scalars = np.array([1, 1, mtype, 0, n, 1, 0, 0], dtype=np.int32)
        a = self._scalars.ctypes.data
        self._addr = [a + 4 * i for i in range(8)]
        self._static = (self.pt.ctypes.data, self.indptr.ctypes.data, self.indices.ctypes.data)
        self._iparm_addr = self.iparm.ctypes.data
        self._nthreads = _threads_for(n)
        self.n_negative = self.n_positive = self.n_perturbed = 0
        self._analysed = False
        self._data: np.ndarray | None = None
        self._call(11, np.ascontiguousarray(self.upper_values(A), dtype=self._dtype))
        self._analysed = True
        self.nnz_factor = int(ip[17])

    def _upper_pattern(self, A: sp.csr_matrix) -> None:
        """The upper triangle's ``indptr``, ``indices`` and where its values are in ``A``."""
        n = A.shape[0]
        rows = np.repeat(np.arange(n), np.diff(A.indptr))
        upper = A.indices >= rows
        diag = A.indices == rows
        if np.count_nonzero(diag) == n:
            # upper triangle straight from A's data on every call: no sparse copies
            self._take = np.flatnonzero(upper)
            if self._take.size < 2**31:  # int32: half the memory (≈ 20 M at 300×300 cells)
                self._take = self._take.astype(np.int32)
            self.indptr = np.r_[0, np.cumsum(np.bincount(rows[upper], minlength=n))].astype(
                np.int32
            )
            self.indices = A.indices[upper].astype(np.int32)
        else:
            # PARDISO's symmetric modes need every diagonal entry stored (zeros too)
            self._take = None
            U = self._upper(A)
            self.indptr = U.indptr.astype(np.int32)
            self.indices = U.indices.astype(np.int32)

    @staticmethod
    def _csr(A: sp.spmatrix) -> sp.csr_matrix:
        A = A if sp.isspmatrix_csr(A) else sp.csr_matrix(A)
        if not A.has_sorted_indices:
            A = A.copy()
            A.sort_indices()
        return A

    @staticmethod
    def _upper(A: sp.csr_matrix) -> sp.csr_matrix:
        n = A.shape[0]
        U = sp.triu(A, format="csr") + sp.csr_matrix(
            (np.zeros(n), (np.arange(n), np.arange(n))), shape=(n, n)
        )
        U = sp.csr_matrix(U)
        U.sum_duplicates()
        U.sort_indices()
        return U

    def upper_values(self, A: sp.spmatrix) -> np.ndarray:
        """The analysed upper-triangle values taken from ``A`` (same pattern assumed)."""
        A = self._csr(A)
        if self._take is not None:
            return A.data[self._take]
        return self._upper(A).data

    def _call(self, phase: int, data: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
        sc, a = self._scalars, self._addr
        sc[3] = phase
        if b is None:
            b = x = np.zeros(1, dtype=self._dtype)
            sc[5] = 1
        else:
            sc[5] = 1 if b.ndim == 1 else b.shape[1]
            x = np.zeros_like(b)  # PARDISO may read x (refinement after perturbed pivots)
        sc[7] = 0
        pt, indptr, indices = self._static
        # 0 restores MKL's default thread count
        previous = self._threads(self._nthreads)
        try:
            self._fn(
                pt, a[0], a[1], a[2], a[3], a[4], data.ctypes.data, indptr, indices, None,
                a[5], self._iparm_addr, a[6], b.ctypes.data, x.ctypes.data, a[7],
            )  # fmt: skip
        finally:
            self._threads(previous)
        if sc[7] != 0:
            raise PardisoError(f"PARDISO phase {phase} failed with error {sc[7]}", int(sc[7]))
        return x

    def factor(self, A: sp.spmatrix) -> None:
        """Numerical factorisation of ``A`` (the analysed pattern, new values)."""
        if not self._analysed:
            raise PardisoError("PARDISO handle already freed")
        self._data = np.ascontiguousarray(self.upper_values(A), dtype=self._dtype)
        self._call(22, self._data)
        if self.mtype == 2:  # a Cholesky factorisation that succeeded
            self.n_positive, self.n_negative, self.n_perturbed = self.n, 0, 0
            return
        self.n_positive = int(self.iparm[21])
        self.n_negative = int(self.iparm[22])
        self.n_perturbed = int(self.iparm[13])

    def release(self) -> None:
        """Free the numerical factor (phase 0); the analysis is kept."""
        if self._data is not None and self._analysed:
            self._call(0, self._data)
            self._data = None

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve with the last factorisation; ``b`` is ``(n,)`` or ``(n, k)``."""
        if self._data is None:
            raise RuntimeError("PardisoLDL.solve before factor")
        if b.ndim == 2 and self.n < SMALL and b.shape[1] > 1:
            # small systems: a column at a time is faster than PARDISO's block solve
            # (A1, 1.6k unknowns, 4 columns: 0.35 against 0.43 ms; 2 columns 0.17
            # against 0.31 ms); from ~10k unknowns on the block solve wins (50k: 22
            # against 34 ms for 4 columns)
            X = np.empty((self.n, b.shape[1]))
            for j in range(b.shape[1]):
                X[:, j] = self._call(
                    33, self._data, np.ascontiguousarray(b[:, j], dtype=self._dtype)
                )
            return X
        B = np.asfortranarray(b, dtype=self._dtype)
        return np.ascontiguousarray(self._call(33, self._data, B), dtype=float)

    @property
    def alive(self) -> bool:
        """Whether PARDISO still holds this analysis (False once :meth:`__del__` freed it)."""
        return self._analysed

    def free(self) -> None:
        """Free the analysis and the factor (phase -1); the handle is unusable after."""
        if self._analysed:
            # unusable from here on: the garbage collector may finalise a cycle in any
            # order, and an owner finalised after this must not hand the freed
            # handle on (solver.linear's pool checks ``alive``)
            self._analysed = False
            self._data = None
            self._call(-1, np.zeros(1, dtype=self._dtype))

    def __del__(self) -> None:
        try:
            self.free()
        except Exception:  # interpreter shutdown: nothing left to free
            pass


#: from this many unknowns on, the first indefinite matrix of a :class:`SymmetricPardiso`
#: frees its Cholesky analysis and the LDLᵀ factorises every later matrix: one analysis
#: held instead of two (300×300 cells: 0.9 GB less at the peak), no Cholesky attempt
#: that fails at a late pivot before each LDLᵀ, at ≈ 30 % more per factorisation of a
#: positive definite matrix (200×200 cells, docs/benchmarks.md)
LDL_ONLY_UNKNOWNS = 100_000


class SymmetricPardiso:
    """Cholesky (``mtype 2``) first, Bunch–Kaufman LDLᵀ (``mtype -2``) when that fails.

    On the A1 tangent PARDISO's Cholesky takes about 1.0 ms against 1.6 ms for
    its LDLᵀ; an indefinite matrix stops the Cholesky at its first
    non-positive pivot (error -4) and is refactorised by the LDLᵀ, analysed on
    first need. After an indefinite matrix the next one of the pattern goes
    straight to LDLᵀ, until LDLᵀ finds a positive definite one again (along a
    path, tangents are alike from one iteration to the next). Matrices of at
    least :data:`LDL_ONLY_UNKNOWNS` stay with the LDLᵀ after their first
    indefinite one (its Cholesky analysis freed).

    Parameters
    ----------
    A
        The first matrix; its sparsity pattern is analysed once.
    single
        Both factorisations in single precision (see :class:`PardisoLDL`).
    """

    def __init__(self, A: sp.spmatrix, single: bool = False) -> None:
        self.single = single
        self._spd: PardisoLDL | None = PardisoLDL(A, mtype=2, single=single)
        self._ldl: PardisoLDL | None = None
        self._indefinite = False
        self._active: PardisoLDL = self._spd
        self.n_negative = 0
        self.n_perturbed = 0

    def factor(self, A: sp.spmatrix) -> None:
        """Factorise ``A`` (analysed pattern); sets :attr:`n_negative`, :attr:`n_perturbed`."""
        if not self._indefinite:
            if self._ldl is not None:
                # back from LDLᵀ to Cholesky: never keep both numerical factors (the
                # 300×300-cell sheet grew from 7.6 to 11.5 GB when both were alive)
                self._ldl.release()
            try:
                self._spd.factor(A)
            except PardisoError as exc:
                if exc.code != -4:  # -4: zero or negative pivot, i.e. not SPD
                    raise
            else:
                self._active, self.n_negative, self.n_perturbed = self._spd, 0, 0
                return
        if self._ldl is None:
            self._ldl = PardisoLDL(A, mtype=-2, single=self.single, like=self._spd)
        if self._spd is not None:
            # the failed Cholesky's numerical factor is garbage: free it before the LDLᵀ
            # allocates its own (two factors of a 1.8M-unknown tangent are ~3 GB)
            self._spd.release()
        self._ldl.factor(A)
        self._active = self._ldl
        self.n_negative, self.n_perturbed = self._ldl.n_negative, self._ldl.n_perturbed
        if self._spd is not None and self.n_negative > 0 and self._ldl.n >= LDL_ONLY_UNKNOWNS:
            self._spd.free()
            self._spd = None
        self._indefinite = self.n_negative > 0 or self._spd is None

    @property
    def alive(self) -> bool:
        """Whether the analyses in use are still held by PARDISO."""
        return all(h.alive for h in (self._spd, self._ldl) if h is not None)

    def reset(self) -> None:
        """Free the numerical factors; the next matrix starts with the Cholesky again
        (unless it was freed, see :data:`LDL_ONLY_UNKNOWNS`)."""
        for h in (self._spd, self._ldl):
            if h is not None:
                h.release()
        self._indefinite = self._spd is None
        self._active = self._spd or self._ldl
        self.n_negative = self.n_perturbed = 0

    def solve(self, b: np.ndarray) -> np.ndarray:
        """Solve with the last factorisation; ``b`` ``(n,)`` or ``(n, k)``."""
        return self._active.solve(b)
