"""Sparse factorisations on real reduced tangents: wheel-only solvers vs CHOLMOD and SuperLU.

Each case is the reduced tangent of an equilibrium (paper stiffnesses): the A1
test at 50 mm (1.6k unknowns) and bias-extended n×n-cell sheets after their
first step (50×50: 50k, 100×100: 200k, ``--huge``: 300×300, 1.8M). Every
case is factorised twice: as it is (SPD) and shifted, ``A - σI`` with ``σ``
between the 3rd and 4th smallest eigenvalue, so that it has exactly 3 negative
eigenvalues (an indefinite tangent with a known inertia).

Per backend: time of what one Newton iteration pays (numerical factorisation
on the fixed pattern + one solve; the symbolic analysis is done once per
pattern and shown apart), the relative residual and, where the backend
reports it, the number of negative pivots. Usage::

    python benchmarks/bench_linear.py [--sizes 50,100] [--huge] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from _timing import median_time

import bipanto
from bipanto.experiments import build
from bipanto.io.atomic import write_text
from bipanto.solver import PathSolver
from bipanto.solver.linear import cholmod_available, factorize
from bipanto.solver.pardiso import PardisoLDL
from bipanto.solver.pardiso import available as pardiso_available


def tangent(exp, u: float) -> sp.csc_matrix:
    """Reduced tangent of ``exp`` at its equilibrium at ``u`` mm."""
    S = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    r = S.solve_path([u])
    s = S._state(r.positions[-1].ravel()[S.red.free], np.zeros(0), u)
    return S.reduced_tangent(s).tocsc()


def shifted(A: sp.csc_matrix, k: int = 3) -> tuple[sp.csc_matrix, float]:
    """``A - σI`` with exactly ``k`` negative eigenvalues (σ from shift-invert Lanczos)."""
    F = PardisoLDL(A)
    F.factor(A)
    op = spla.LinearOperator(A.shape, matvec=F.solve, dtype=float)
    w = np.sort(spla.eigsh(A, k=k + 1, sigma=0.0, OPinv=op, return_eigenvectors=False))
    sigma = 0.5 * (w[k - 1] + w[k])
    return (A - sigma * sp.eye(A.shape[0], format="csc")).tocsc(), sigma


def rel_residual(A, x, b) -> float:
    """``‖Ax - b‖∞ / (‖b‖∞ + ‖A‖∞‖x‖∞)``."""
    scale = np.abs(b).max() + abs(A).max() * np.abs(x).max()
    return float(np.abs(A @ x - b).max() / scale)


def backends(A: sp.csc_matrix, b: np.ndarray, reps: int, spd: bool, skip: set[str]):
    """Yield ``(name, analysis_s, factor+solve_s, residual, negative pivots)``."""
    A_csr = A.tocsr()
    if "splu" not in skip:
        t, x = median_time(lambda: factorize(A, "splu")(b), reps)
        yield "SuperLU (scipy, symmetric mode)", 0.0, t, rel_residual(A, x, b), None
    if pardiso_available():
        for mtype, label in ((2, "Cholesky"), (-2, "LDLᵀ")):
            if mtype == 2 and not spd:
                continue
            t0 = time.perf_counter()
            F = PardisoLDL(A_csr, mtype)
            ta = time.perf_counter() - t0

            def run(F=F):
                F.factor(A_csr)
                return F.solve(b)

            t, x = median_time(run, reps)
            res = rel_residual(A, x, b)
            yield f"PARDISO {label} (pypardiso/mkl wheels)", ta, t, res, F.n_negative
            del F
    if "qdldl" not in skip:
        try:
            import qdldl
        except ImportError:
            pass
        else:
            t0 = time.perf_counter()
            Q = qdldl.Solver(A)
            ta = time.perf_counter() - t0

            def run_q():
                Q.update(A)
                return Q.solve(b)

            t, x = median_time(run_q, reps)
            _, d, _ = Q.factors()
            yield "qdldl LDLᵀ (wheel)", ta, t, rel_residual(A, x, b), int((d < 0).sum())
    if spd and "cholespy" not in skip:
        try:
            import cholespy
        except ImportError:
            pass
        else:
            C = A.tocsc()

            def run_c():
                s = cholespy.CholeskySolverD(
                    C.shape[0],
                    C.indptr.astype(np.int32),
                    C.indices.astype(np.int32),
                    C.data.astype(float),
                    cholespy.MatrixType.CSC,
                )
                x = np.zeros_like(b)
                s.solve(b, x)
                return x

            t, x = median_time(run_c, reps)
            yield "cholespy (CHOLMOD wheel, no refactor)", 0.0, t, rel_residual(A, x, b), None
    if spd and cholmod_available():
        from sksparse.cholmod import analyze

        mode = "simplicial" if A.shape[0] < 5000 else "supernodal"
        t0 = time.perf_counter()
        S = analyze(A, mode=mode, ordering_method="metis")
        ta = time.perf_counter() - t0
        t, x = median_time(lambda: S.cholesky(A)(b), reps)
        yield f"CHOLMOD {mode} (libsuitesparse)", ta, t, rel_residual(A, x, b), None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50,100", help="sheet sizes (cells per side)")
    ap.add_argument("--huge", action="store_true", help="add the 300×300 sheet (1.8M)")
    ap.add_argument("--json", help="write the rows to this file")
    args = ap.parse_args()
    cases = {"A1 @ 50 mm": (bipanto.preset("A1"), 50.0)}
    sizes = [int(s) for s in args.sizes.split(",") if s] + ([300] if args.huge else [])
    for n in sizes:
        cases[f"{n}x{n} @ {0.17 * n:g} mm"] = (build("s", "extension", n, n), 0.17 * n)
    rows = []
    for name, (exp, u) in cases.items():
        A = tangent(exp, u)
        n = A.shape[0]
        b = np.random.default_rng(0).standard_normal(n)
        reps = 15 if n < 5000 else (3 if n < 100_000 else 1)
        # qdldl (no supernodes, AMD) did not finish one 50k factorisation in 4 min;
        # SuperLU's fill on the 1.8M tangent exhausts memory
        skip = {"qdldl"} if n > 20_000 else set()
        if n > 500_000:
            skip |= {"splu", "cholespy"}
        Ai, sigma = shifted(A)
        for kind, M in (("SPD", A), ("indefinite (3 negative)", Ai)):
            print(f"{name}: {n} unknowns, nnz {A.nnz}, {kind}", flush=True)
            for be, ta, t, res, neg in backends(M, b, reps, kind == "SPD", skip):
                print(
                    f"  {be:40s} analysis {ta:8.3f} s  factor+solve {1e3 * t:10.2f} ms  "
                    f"residual {res:8.1e}  negative {neg if neg is not None else '-'}",
                    flush=True,
                )
                rows.append(
                    dict(case=name, unknowns=n, nnz=int(A.nnz), kind=kind, backend=be,
                         analysis_s=ta, factor_solve_s=t, residual=res, negative=neg,
                         sigma=sigma if kind != "SPD" else 0.0)
                )  # fmt: skip
    if args.json:
        write_text(args.json, json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
