"""Sparse direct factorisations behind one interface.

SuperLU (scipy) is always available. With the tangent symmetric, the
``MMD_AT_PLUS_A`` column ordering is used: on the 9×9-cell reduced tangent it
factorises faster than scipy's default COLAMD (``benchmarks/bench_linear.py``).
CHOLMOD (scikit-sparse) is used when asked for and importable, for SPD
tangents; a failed Cholesky falls back to SuperLU.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

Solve = Callable[[np.ndarray], np.ndarray]


class SingularTangentError(RuntimeError):
    """The (reduced) tangent could not be factorised."""


def factorize(A: sp.spmatrix, method: str = "splu", symmetric: bool = True) -> Solve:
    """Factorise ``A`` and return a function solving ``A x = b`` (b 1-D or 2-D)."""
    if method == "cholmod":
        try:
            from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky
        except ImportError:
            method = "splu"
        else:
            try:
                fac = cholesky(sp.csc_matrix(A))
                return fac
            except CholmodNotPositiveDefiniteError:
                method = "splu"
    A = sp.csc_matrix(A)
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A" if symmetric else "COLAMD")
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularTangentError(str(exc)) from None
    return lu.solve
