"""Noise level of a record and standard errors of fitted parameters."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .cost import Target
from .evaluation import Evaluation


def estimate_noise(u: np.ndarray, f: np.ndarray) -> float:
    """Standard deviation of the force noise of a dense record, N.

    Each interior sample is compared with the linear interpolation of its two
    neighbours, ``e_k = f_k − (w f_{k−1} + (1−w) f_{k+1})``, whose variance is
    ``σ²(1 + w² + (1−w)²)`` for white noise (the curvature of a smooth curve
    adds only ``O(h² F'')``); σ is their robust (MAD) scale.

    Parameters
    ----------
    u, f : (n,)
        Displacement (mm, increasing) and force (N).
    """
    u, f = np.asarray(u, float), np.asarray(f, float)
    if u.size < 5:
        return math.nan
    w = (u[2:] - u[1:-1]) / (u[2:] - u[:-2])
    e = (f[1:-1] - (w * f[:-2] + (1 - w) * f[2:])) / np.sqrt(1 + w**2 + (1 - w) ** 2)
    return float(1.4826 * np.median(np.abs(e)))


@dataclass
class Uncertainty:
    """Standard errors of fitted parameters.

    Attributes
    ----------
    names
        Varied parameters (order of ``correlation``).
    stderr
        Standard error from the record noise propagated through the Jacobian
        (sandwich ``(JᵀJ)⁻¹JᵀΣJ(JᵀJ)⁻¹``, Σ the variance of each residual),
        model units. Meaningful when the model explains the data up to noise.
    stderr_residual
        Classical least-squares estimate ``s²(JᵀJ)⁻¹`` with ``s²`` from the fit
        residuals (includes model error as if it were noise).
    correlation : (p, p)
        Correlation matrix of the noise-based covariance.
    noise_N
        Estimated load-cell noise per experiment, N.
    residual_ratio
        RMS fit residual / RMS expected from the noise alone (≈ 1: noise
        explains the misfit; ≫ 1: model error dominates).
    """

    names: list[str]
    stderr: dict[str, float]
    stderr_residual: dict[str, float]
    correlation: list[list[float]]
    noise_N: dict[str, float]
    residual_ratio: float


def uncertainty(
    ev: Evaluation, targets: Sequence[Target], noise: dict[str, float], names: Sequence[str]
) -> Uncertainty:
    """Standard errors at the evaluation ``ev`` (which must carry the Jacobian)."""
    names = list(names)
    nan = {n: math.nan for n in names}
    eye = np.full((len(names), len(names)), math.nan).tolist()
    J = ev.matrix(names) if ev.jacobian is not None and names else None
    r = ev.vector([t.name for t in targets])
    if J is None or not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
        return Uncertainty(names, nan, dict(nan), eye, noise, math.nan)
    var = []
    scale = 1.0 / (4 * len(targets))
    for t in targets:
        var.append(noise[t.name] ** 2 * t.interp_var / t.f_max**2 * scale)
        ns = t.n_residuals - t.u.size
        if ns:  # shape terms: their own residual scatter
            rs = ev.residuals[t.name][t.u.size :]
            var.append(np.full(ns, float(np.mean(rs**2)) * scale))
    var = np.concatenate(var)
    m, p = J.shape
    try:
        inv = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return Uncertainty(names, nan, dict(nan), eye, noise, math.nan)
    cov = inv @ (J.T * var) @ J @ inv
    s2 = float(r @ r) / max(m - p, 1)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    se_r = np.sqrt(np.clip(np.diag(inv) * s2, 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    expected = float(np.sum(var)) * (m - p) / m
    ratio = math.sqrt(float(r @ r) / expected) if expected > 0 else math.inf
    return Uncertainty(
        names,
        dict(zip(names, se.tolist())),
        dict(zip(names, se_r.tolist())),
        corr.tolist(),
        noise,
        ratio,
    )
