"""Linear solver benchmark on real reduced tangents (median factorisation time).

Compares SuperLU (default COLAMD with partial pivoting; symmetric mode with
MMD(AᵀA+A) ordering) and CHOLMOD (fresh analysis; cached METIS analysis,
simplicial and supernodal) on the reduced tangent of the A1 test at 50 mm and
of a bias-extended 30×30-cell sheet. Usage: ``python benchmarks/bench_linear.py``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
from _timing import median_time

import bipanto
from bipanto.experiments import build
from bipanto.solver import PathSolver
from bipanto.solver.linear import cholmod_available


def tangent(exp, u: float):
    """Reduced tangent of ``exp`` at equilibrium ``u`` (paper stiffnesses)."""
    S = PathSolver(bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS), exp.reduction())
    r = S.solve_path(np.linspace(u / 10, u, 10))
    s = S._state(r.positions[-1].ravel()[S.red.free], np.zeros(0), u)
    return S.reduced_tangent(s).tocsc()


def main() -> None:
    cases = {
        "A1 @ 50 mm": (bipanto.preset("A1"), 50.0),
        "30x30 @ 51 mm": (build("s", "extension", 30, 30), 51.0),
    }
    for name, (exp, u) in cases.items():
        A = tangent(exp, u)
        reps = 15 if A.shape[0] < 5000 else 3
        print(f"{name}: {A.shape[0]} unknowns, nnz {A.nnz}")
        t_lu = 1e3 * median_time(lambda: spla.splu(A), reps)[0]
        print(f"  splu COLAMD                 {t_lu:9.2f} ms")
        sym = dict(
            permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
        t_sym = 1e3 * median_time(lambda: spla.splu(A, **sym), reps)[0]
        print(f"  splu symmetric MMD_AT_PLUS_A {t_sym:8.2f} ms")
        if cholmod_available():
            from sksparse.cholmod import analyze, cholesky

            t_fresh = 1e3 * median_time(lambda: cholesky(A), reps)[0]
            print(f"  cholmod fresh (default)     {t_fresh:9.2f} ms")
            for mode in ("simplicial", "supernodal"):
                for order in ("amd", "metis"):
                    F = analyze(A, mode=mode, ordering_method=order)
                    t = 1e3 * median_time(lambda F=F: F.cholesky(A), reps)[0]
                    print(
                        f"  cholmod cached {mode:10s} {order:5s} {t:9.2f} ms"
                        f"  nnz(L) {F.cholesky(A).L().nnz}"
                    )
        else:
            print("  (scikit-sparse not installed: CHOLMOD rows skipped)")


if __name__ == "__main__":
    main()
