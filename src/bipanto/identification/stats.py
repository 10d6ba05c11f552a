"""Fit statistics in one place: the noise of a record, standard errors, χ², criteria, hold-outs.

* :func:`estimate_noise` — σ of a record from the record itself;
* :func:`uncertainty` — standard errors and correlations of a paper-cost fit
  from the record noise propagated through the Jacobian;
* :func:`dense_statistics` — of a dense-χ² fit (whitened residual
  ``r = (F_sim − F_meas)/σ_i`` over every recorded sample):

  - ``χ² = Σ r²`` — ``−2 ln L`` up to a constant for Gaussian load-cell noise;
  - ``AIC = χ² + 2k`` (Akaike 1974) and ``BIC = χ² + k ln n`` (Schwarz 1978),
    ``k`` varied parameters, ``n`` samples;
  - standard errors from ``(JᵀJ)⁻¹`` inflated by ``max(1, χ²/(n − k))``;
  - hold-outs by one Gauss–Newton step from the full fit on the training rows
    (approximate cross-validation, cf. Rad & Maleki, JRSS-B 82 (2020) 965):
    the largest displacements of every experiment, and each experiment in turn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .cost import Target
from .evaluator import Evaluation
from .parameters import Parameters

#: σ = MAD_TO_SD · median absolute deviation for Gaussian noise (1 / Φ⁻¹(3/4))
MAD_TO_SD = 1.482602218505602


def estimate_noise(u: np.ndarray, f: np.ndarray, window: int = 20) -> float:
    """Load-cell noise σ of a dense record, N, from local cubic fits.

    The record is cut into consecutive windows of ``window`` samples (at most a
    sixth of the record, at least 8: sparse records); a cubic
    in ``u`` is fitted to each and ``σ² = Σ SSE / Σ (w − 4)``. A smooth curve
    is a cubic to within ``O(h⁴ F⁗)`` over a few millimetres, so this is
    unbiased for white noise and uses ~80 % of the samples' degrees of
    freedom (an interpolation-based MAD estimate uses ~37 %). Samples beyond
    5 robust standard deviations (MAD, of the record or of their window,
    whichever is larger) of their window's fit are outliers: they are dropped
    and the windows refitted. For noise whose σ varies along the record (e.g.
    proportional to the force) it estimates the RMS σ.

    Parameters
    ----------
    u, f : (n,)
        Displacement (mm, increasing) and force (N); NaN when ``n < 8``.
    """
    u, f = np.asarray(u, float), np.asarray(f, float)
    if u.size < 8:
        return math.nan
    # a sparse record spans much of its curve in one window, where a cubic no longer
    # follows the curve: at most a sixth of the samples per window (at least 8)
    window = max(6, min(int(window), u.size, max(8, u.size // 6)))
    edges = np.arange(0, u.size + 1, window)
    edges[-1] = u.size
    keep = np.ones(u.size, bool)
    for _ in range(3):
        e = np.full(u.size, np.nan)
        dof = 0
        for a, b in zip(edges[:-1], edges[1:]):
            m = np.flatnonzero(keep[a:b]) + a
            if m.size < 6:
                continue
            x = (u[m] - u[m].mean()) / max(float(np.ptp(u[m])), 1e-12)
            V = np.vander(x, 4)
            coef, *_ = np.linalg.lstsq(V, f[m], rcond=None)
            e[m] = f[m] - V @ coef
            dof += m.size - 4
        ok = np.isfinite(e)
        inflate = math.sqrt(ok.sum() / max(dof, 1))
        robust = MAD_TO_SD * float(np.median(np.abs(e[ok]))) * inflate
        # the larger of the record's robust scale and that of the window with its
        # two neighbours: noise that grows along the record (e.g. with the force)
        # is not taken for outliers, and an outlier barely raises its own threshold
        scale = np.full(u.size, robust)
        for a, b, lo, hi in zip(
            edges[:-1], edges[1:], np.r_[0, edges[:-2]], np.r_[edges[2:], u.size]
        ):
            near = np.abs(e[lo:hi][np.isfinite(e[lo:hi])])
            if near.size:
                scale[a:b] = max(robust, MAD_TO_SD * float(np.median(near)) * inflate)
        out = ok & (np.abs(np.where(ok, e, 0.0)) > 5.0 * scale)
        if not out.any():
            break
        keep &= ~out
    ok = np.isfinite(e) & keep
    return math.sqrt(float(np.sum(e[ok] ** 2)) / max(dof, 1))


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


@dataclass
class FitStatistics:
    """Dense-record statistics of one fitted model.

    Attributes
    ----------
    chi2, n, k
        ``Σ r²``, samples, varied parameters.
    aic, bic
        Information criteria (lower is better).
    rms_ratio
        ``sqrt(χ²/n)``: RMS residual over noise (≈ 1 at the noise floor).
    per_experiment
        Name -> ``{"chi2", "rms_N", "sigma_N", "rms_ratio", "n"}``.
    stderr
        Standard error of each varied parameter (model units).
    holdout_tail
        Mean ``r²`` of the largest displacements predicted from the rest.
    holdout_experiments
        Mean ``r²`` of each experiment predicted from the others (name -> value).
    correlation
        Correlation matrix of the varied parameters (order of ``stderr``).
    """

    chi2: float
    n: int
    k: int
    aic: float
    bic: float
    rms_ratio: float
    per_experiment: dict[str, dict[str, float]]
    stderr: dict[str, float] = field(default_factory=dict)
    holdout_tail: float = math.nan
    holdout_experiments: dict[str, float] = field(default_factory=dict)
    correlation: list[list[float]] = field(default_factory=list)

    @property
    def holdout_loeo(self) -> float:
        """Mean of :attr:`holdout_experiments` (leave one experiment out)."""
        v = list(self.holdout_experiments.values())
        return float(np.mean(v)) if v else math.nan

    def uncertainty(self, sigma: dict[str, float]) -> Uncertainty:
        """The :class:`Uncertainty` fields of a dense fit (residual-scaled stderr)."""
        names = list(self.stderr)
        return Uncertainty(
            names, self.stderr, dict(self.stderr), self.correlation, sigma, self.rms_ratio
        )


def gn_predict(r: np.ndarray, J: np.ndarray, train: np.ndarray) -> np.ndarray:
    """Residuals of the held-out rows after a Gauss–Newton refit on ``train`` rows."""
    step, *_ = np.linalg.lstsq(J[train], -r[train], rcond=None)
    test = ~train
    return r[test] + J[test] @ step


def dense_statistics(ev: Evaluation, parameters: Parameters, tail: float = 0.25) -> FitStatistics:
    """:class:`FitStatistics` of a dense evaluation (with the Jacobian of the varied parameters).

    ``tail`` is the fraction of each experiment's largest displacements held out.
    """
    n, k = ev.n, len(parameters.varying)
    chi2 = ev.cost
    costs = ev.costs
    per = {}
    for name, t in ev.targets.items():
        rms = math.sqrt(costs[name] / t.u.size) * t.sigma
        per[name] = {
            "chi2": costs[name],
            "rms_N": rms,
            "sigma_N": t.sigma,
            "rms_ratio": rms / t.sigma,
            "n": int(t.u.size),
        }
    out = FitStatistics(
        chi2,
        n,
        k,
        chi2 + 2 * k,
        chi2 + k * math.log(n),
        math.sqrt(chi2 / n) if math.isfinite(chi2) else math.inf,
        per,
    )
    if not math.isfinite(chi2):
        return out
    r = ev.vector()
    J = ev.matrix(parameters.varying) * parameters.chain_factors(ev.params)[None, :]
    scale = max(1.0, chi2 / max(n - k, 1))
    try:
        cov = np.linalg.inv(J.T @ J) * scale
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.nan)
    se_theta = np.sqrt(np.clip(np.diag(cov), 0, None))
    out.stderr = {
        nm: float(s * parameters[nm].derivative_factor(ev.params[nm]))
        for nm, s in zip(parameters.varying, se_theta)
    }
    with np.errstate(invalid="ignore", divide="ignore"):
        out.correlation = (cov / np.outer(se_theta, se_theta)).tolist()
    us = [t.u for t in ev.targets.values()]
    if tail > 0:
        train = np.concatenate([u <= (1 - tail) * u[-1] for u in us])
        if train.any() and (~train).any():
            out.holdout_tail = float(np.mean(gn_predict(r, J, train) ** 2))
    if len(us) > 1:
        owner = np.concatenate([np.full(u.size, i) for i, u in enumerate(us)])
        out.holdout_experiments = {
            nm: float(np.mean(gn_predict(r, J, owner != i) ** 2)) for i, nm in enumerate(ev.targets)
        }
    return out
