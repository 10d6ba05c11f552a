"""Compiled (numba) element kernels: the same mathematics as :mod:`.kinematics`.

Optional: used when numba is importable and ``BIPANTO_NUMBA`` is not ``0``.
Each kernel fuses kinematics, the chain rule and the tangent's outer product
into one pass over the elements, which removes the numpy temporaries that
dominate the cost on sheets of a few thousand springs. Node positions are read
through the connectivity (``q[conn[e, a]]``), not gathered into an ``(m, k, 2)``
copy first (on the A1 hinges the gather took half of a force evaluation). The constitutive law
stays a numpy callable on ``(m,)`` arrays: the kernels take ``psi_s`` and
``psi_ss`` per spring. ``tests/elements/test_compiled.py`` checks them against
the numpy kinematics to round-off.
"""

from __future__ import annotations

import os

import numpy as np

try:  # pragma: no cover - exercised where numba is installed
    if os.environ.get("BIPANTO_NUMBA", "1") == "0":
        raise ImportError("disabled by BIPANTO_NUMBA=0")
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(f):
            return f

        return wrap if not (args and callable(args[0])) else args[0]


@njit(cache=True, error_model="numpy")
def truss_strain(q: np.ndarray, conn: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """``l - l0`` of bars ``conn`` ``(m, 2)`` at node positions ``q`` ``(n_nodes, 2)``."""
    m = conn.shape[0]
    s = np.empty(m)
    for e in range(m):
        dx = q[conn[e, 1], 0] - q[conn[e, 0], 0]
        dy = q[conn[e, 1], 1] - q[conn[e, 0], 1]
        s[e] = np.sqrt(dx * dx + dy * dy) - rest[e]
    return s


@njit(cache=True, error_model="numpy")
def truss_force_tangent(q, conn, psi_s, psi_ss, want_tangent):
    """Force ``(m, 4)`` and tangent ``(m, 4, 4)`` of bars from the law's derivatives."""
    m = conn.shape[0]
    f = np.empty((m, 4))
    K = np.empty((m, 4, 4) if want_tangent else (0, 4, 4))
    g = np.empty(4)
    for e in range(m):
        dx = q[conn[e, 1], 0] - q[conn[e, 0], 0]
        dy = q[conn[e, 1], 1] - q[conn[e, 0], 1]
        l = np.sqrt(dx * dx + dy * dy)
        ex = dx / l
        ey = dy / l
        g[0] = -ex
        g[1] = -ey
        g[2] = ex
        g[3] = ey
        for i in range(4):
            f[e, i] = psi_s[e] * g[i]
        if want_tangent:
            a = psi_s[e] / l
            p00 = a * (1.0 - ex * ex)
            p01 = -a * ex * ey
            p11 = a * (1.0 - ey * ey)
            for i in range(4):
                for j in range(4):
                    K[e, i, j] = psi_ss[e] * g[i] * g[j]
            for bi in range(2):
                for bj in range(2):
                    sg = 1.0 if bi == bj else -1.0
                    K[e, 2 * bi, 2 * bj] += sg * p00
                    K[e, 2 * bi, 2 * bj + 1] += sg * p01
                    K[e, 2 * bi + 1, 2 * bj] += sg * p01
                    K[e, 2 * bi + 1, 2 * bj + 1] += sg * p11
    return f, K


@njit(cache=True, error_model="numpy")
def rotation_strain(q: np.ndarray, conn: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """``phi - phi0`` of hinges ``conn`` ``(m, 3)`` as ``(p, s, q)`` at positions ``q``."""
    m = conn.shape[0]
    s = np.empty(m)
    for e in range(m):
        ax = q[conn[e, 1], 0] - q[conn[e, 0], 0]
        ay = q[conn[e, 1], 1] - q[conn[e, 0], 1]
        bx = q[conn[e, 2], 0] - q[conn[e, 1], 0]
        by = q[conn[e, 2], 1] - q[conn[e, 1], 1]
        s[e] = np.arctan2(ax * by - ay * bx, ax * bx + ay * by) - rest[e]
    return s


@njit(cache=True, error_model="numpy")
def rotation_force_tangent(q, conn, psi_s, psi_ss, want_tangent):
    """Force ``(m, 6)`` and tangent ``(m, 6, 6)`` of hinges from the law's derivatives."""
    m = conn.shape[0]
    f = np.empty((m, 6))
    K = np.empty((m, 6, 6) if want_tangent else (0, 6, 6))
    g = np.empty(6)
    H1 = np.empty((2, 2))
    H2 = np.empty((2, 2))
    for e in range(m):
        ax = q[conn[e, 1], 0] - q[conn[e, 0], 0]
        ay = q[conn[e, 1], 1] - q[conn[e, 0], 1]
        bx = q[conn[e, 2], 0] - q[conn[e, 1], 0]
        by = q[conn[e, 2], 1] - q[conn[e, 1], 1]
        n1 = ax * ax + ay * ay
        n2 = bx * bx + by * by
        g1x, g1y = ay / n1, -ax / n1  # d phi / d r1
        g2x, g2y = -by / n2, bx / n2  # d phi / d r2
        g[0] = -g1x
        g[1] = -g1y
        g[2] = g1x - g2x
        g[3] = g1y - g2y
        g[4] = g2x
        g[5] = g2y
        for i in range(6):
            f[e, i] = psi_s[e] * g[i]
        if want_tangent:
            i1 = 1.0 / (n1 * n1)
            i2 = 1.0 / (n2 * n2)
            # d²phi/dr1² = -H(r1), d²phi/dr2² = H(r2), H = Hessian of atan2(r_y, r_x)
            H1[0, 0] = -2.0 * ax * ay * i1
            H1[1, 1] = -H1[0, 0]
            H1[0, 1] = -(ay * ay - ax * ax) * i1
            H1[1, 0] = H1[0, 1]
            H2[0, 0] = 2.0 * bx * by * i2
            H2[1, 1] = -H2[0, 0]
            H2[0, 1] = (by * by - bx * bx) * i2
            H2[1, 0] = H2[0, 1]
            for i in range(6):
                for j in range(6):
                    K[e, i, j] = psi_ss[e] * g[i] * g[j]
            a = psi_s[e]
            for i in range(2):
                for j in range(2):
                    h1 = a * H1[i, j]
                    h2 = a * H2[i, j]
                    K[e, i, j] += h1
                    K[e, i, 2 + j] -= h1
                    K[e, 2 + i, j] -= h1
                    K[e, 2 + i, 2 + j] += h1 + h2
                    K[e, 2 + i, 4 + j] -= h2
                    K[e, 4 + i, 2 + j] -= h2
                    K[e, 4 + i, 4 + j] += h2
    return f, K


@njit(cache=True)
def scatter_block(out, slot, vals, mask, w, r, c, needw):
    """``out[slot[k]] += vals[j] · w[r[k]] · w[c[k]]`` over the kept entries ``j``.

    ``mask`` (bool, like ``vals``) marks the kept entries, ``k`` counts them; an
    empty ``mask`` keeps all, an empty ``w`` means no weights. ``needw`` (bool, one per
    kept entry, or empty: all) marks the entries whose weights are gathered; the others
    have weights 1, whose product with ``vals`` is ``vals`` exactly (A3's refill, a rigid
    body on 2 % of the dofs: 170 → 112 µs). The refill of a reduced sparsity pattern
    (``assembly.ReducedPattern.fill``) in one pass, without the masked copy, the weight
    gathers and ``bincount``'s temporaries.
    """
    masked = mask.size > 0
    weighted = w.size > 0
    some = needw.size > 0
    k = 0
    for j in range(vals.size):
        if masked and not mask[j]:
            continue
        v = vals[j]
        if weighted and (not some or needw[k]):
            v *= w[r[k]] * w[c[k]]
        out[slot[k]] += v
        k += 1
