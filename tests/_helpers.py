"""Shared helpers of the core test suite: finite differences and seeded states.

Central differences ``(F(x + h e_i) - F(x - h e_i)) / 2h`` have truncation error
``O(h²)`` and round-off ``O(eps · |F| / h)``; with ``h = 1e-6`` mm on mm-sized
geometry both are around 1e-9 relative, so gradients are compared at
``rtol ≈ 1e-6`` with an absolute floor scaled to the size of the compared array.
"""

from __future__ import annotations

import numpy as np

H = 1e-6  # finite-difference step (mm, or rad for angle-like coordinates)


def fd_gradient(fun, x: np.ndarray, h: float = H) -> np.ndarray:
    """Central-difference gradient of the scalar function ``fun`` at ``x``."""
    x = np.asarray(x, dtype=float)
    g = np.empty(x.size)
    for i in range(x.size):
        xp = x.copy()
        xm = x.copy()
        xp.flat[i] += h
        xm.flat[i] -= h
        g[i] = (fun(xp) - fun(xm)) / (2.0 * h)
    return g.reshape(x.shape)


def fd_jacobian(fun, x: np.ndarray, h: float = H) -> np.ndarray:
    """Central-difference Jacobian ``d fun / d x`` (columns = components of ``x``)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        xp = x.copy()
        xm = x.copy()
        xp.flat[i] += h
        xm.flat[i] -= h
        cols.append((np.asarray(fun(xp), float) - np.asarray(fun(xm), float)).ravel() / (2 * h))
    return np.stack(cols, axis=-1)


def assert_close(actual, expected, rtol: float = 1e-6, atol_frac: float = 1e-7, what: str = ""):
    """``|a - e| <= rtol |e| + atol_frac · max|e|`` elementwise, with a useful message."""
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    scale = float(np.abs(e).max()) if e.size else 0.0
    err = np.abs(a - e)
    tol = rtol * np.abs(e) + atol_frac * max(scale, 1e-300)
    worst = float((err - tol).max()) if e.size else -1.0
    assert worst <= 0.0, (
        f"{what}: max abs error {err.max():.3e} (scale {scale:.3e}) exceeds tolerance"
    )


def rotation(theta: float) -> np.ndarray:
    """Counter-clockwise 2x2 rotation matrix."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def perturbed(q0: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """``q0`` plus a seeded uniform perturbation of amplitude ``scale`` (mm)."""
    rng = np.random.default_rng(seed)
    return q0 + scale * rng.uniform(-1.0, 1.0, size=q0.shape)
