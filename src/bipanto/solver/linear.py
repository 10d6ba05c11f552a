"""Sparse direct factorisations behind one interface.

SuperLU (scipy) is always available. The reduced tangent is symmetric, so
SuperLU runs in its symmetric mode (``MMD_AT_PLUS_A`` ordering, diagonal
pivots preferred): on the 9×9-cell A1 tangent (1618 unknowns) that factorises
in 2.9 ms against 5.1 ms for the default COLAMD with partial pivoting
(median of 20, this machine). Should the diagonal pivots fail (an exactly
singular pivot), it refactorises with the default threshold pivoting.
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
    if symmetric:
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            return lu.solve
        except RuntimeError:
            pass
    try:
        lu = spla.splu(A, permc_spec="COLAMD")
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularTangentError(str(exc)) from None
    return lu.solve
