"""Statistics of model choice on dense records: criteria, tests, hold-outs.

All quantities use the whitened residual ``r = (F_sim − F_meas)/σ_i`` over
every recorded sample (σ_i: the record's own noise, :func:`~.dense.record_noise`):

* ``χ² = Σ r²`` — ``−2 ln L`` up to a constant for Gaussian load-cell noise;
* ``AIC = χ² + 2k`` (Akaike 1974) and ``BIC = χ² + k ln n`` (Schwarz 1978), ``k``
  varied parameters, ``n`` samples; the criterion used for ranking is BIC;
* nested F test (e.g. Seber & Wild, *Nonlinear Regression*, 1989, §5.3):
  ``F = ((χ²₀ − χ²₁)/q) / (χ²₁/(n − k₁))`` against ``F(q, n − k₁)`` — the
  common noise scale cancels, so a biased σ estimate cannot fake an improvement;
* Wald z of an extra parameter against its null value (``c = 0``, compliance
  ``1/k_clamp = 0``, contact distance ``t_c = 0``), standard errors from
  ``(JᵀJ)⁻¹`` inflated by ``max(1, χ²/(n − k))``;
* hold-outs by one Gauss–Newton step from the full fit on the training rows
  (approximate cross-validation, cf. Rad & Maleki, JRSS-B 82 (2020) 965):
  the largest displacements of every experiment, and each experiment in turn.

Parameters move in the fit's coordinates (``ln p`` for stiffnesses).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..identification.parameters import Parameters
from .dense import DenseEval

#: extra parameter -> (transform to the scale with a finite null, null value)
NULLS: dict[str, tuple[str, float]] = {
    "c_e": ("linear", 0.0),
    "c_r": ("linear", 0.0),
    "k_clamp": ("inverse", 0.0),
    "t_c": ("linear", 0.0),
    "k_c": ("linear", 0.0),
}


@dataclass
class ModelStats:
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

    @property
    def holdout_loeo(self) -> float:
        """Mean of :attr:`holdout_experiments` (leave one experiment out)."""
        v = list(self.holdout_experiments.values())
        return float(np.mean(v)) if v else math.nan


def _jacobian(ev: DenseEval, parameters: Parameters) -> tuple[np.ndarray, np.ndarray]:
    r, Jp = ev.whitened()
    names = parameters.varying
    idx = [ev.names.index(n) for n in names]
    return r, Jp[:, idx] * parameters.chain_factors(ev.params)[None, :]


def _gn_predict(r: np.ndarray, J: np.ndarray, train: np.ndarray) -> np.ndarray:
    """Residuals of the held-out rows after a Gauss–Newton refit on ``train`` rows."""
    step, *_ = np.linalg.lstsq(J[train], -r[train], rcond=None)
    test = ~train
    return r[test] + J[test] @ step


def model_stats(ev: DenseEval, parameters: Parameters, tail: float = 0.25) -> ModelStats:
    """:class:`ModelStats` of a (polished) dense evaluation."""
    n, k = ev.n, len(parameters.varying)
    chi2 = ev.chi2
    per = {
        name: {
            "chi2": e.chi2,
            "rms_N": e.rms,
            "sigma_N": e.sigma,
            "rms_ratio": e.rms / e.sigma,
            "n": int(e.u.size),
        }
        for name, e in ev.experiments.items()
    }
    out = ModelStats(
        chi2,
        n,
        k,
        chi2 + 2 * k,
        chi2 + k * math.log(n),
        math.sqrt(chi2 / n) if math.isfinite(chi2) else math.inf,
        per,
    )
    if not ev.ok:
        return out
    r, J = _jacobian(ev, parameters)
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
    if tail > 0:
        train = np.concatenate([e.u <= (1 - tail) * e.u[-1] for e in ev.experiments.values()])
        if train.any() and (~train).any():
            out.holdout_tail = float(np.mean(_gn_predict(r, J, train) ** 2))
    names = list(ev.experiments)
    if len(names) > 1:
        owner = np.concatenate(
            [np.full(e.u.size, i) for i, e in enumerate(ev.experiments.values())]
        )
        out.holdout_experiments = {
            nm: float(np.mean(_gn_predict(r, J, owner != i) ** 2)) for i, nm in enumerate(names)
        }
    return out


@dataclass
class Comparison:
    """A candidate against the baseline.

    Attributes
    ----------
    delta_chi2
        ``χ²_baseline − χ²_candidate`` (the likelihood-ratio statistic with known σ).
    q
        Extra parameters.
    f_statistic, f_p
        Nested F test and its p-value.
    lr_p
        p-value of ``delta_chi2`` against ``χ²(q)`` (record σ taken as known).
    null_parameter, z, z_p
        The extra parameter tested against its null value, its Wald z and
        two-sided p-value.
    holdout_gain
        Baseline minus candidate mean held-out ``r²`` (largest displacements).
    level
        Bonferroni-corrected significance level ``α/m``.
    accepted
        All of: F test significant, z significant, hold-out improved.
    reasons
        Why not accepted (empty when accepted).
    """

    delta_chi2: float
    q: int
    f_statistic: float
    f_p: float
    lr_p: float
    null_parameter: str
    z: float
    z_p: float
    holdout_gain: float
    level: float
    accepted: bool
    reasons: list[str]


def null_z(
    params: Mapping[str, float], stderr: Mapping[str, float], extras: list[str]
) -> tuple[str, float]:
    """The tested extra parameter and its Wald z against the null value."""
    for nm in sorted(extras, key=lambda x: list(NULLS).index(x) if x in NULLS else 99):
        if nm not in stderr:
            continue
        kind, null = NULLS.get(nm, ("linear", 0.0))
        v, se = float(params[nm]), float(stderr[nm])
        if kind == "inverse":  # compliance 1/k: se(1/k) = se(k)/k², z = k/se(k)
            v, se = 1.0 / v, se / (v * v)
        z = abs(v - null) / se if se > 0 else (math.inf if v != null else 0.0)
        return nm, float(z)
    return "", math.nan


def compare(
    base: ModelStats,
    cand: ModelStats,
    params: Mapping[str, float],
    extras: list[str],
    alpha: float,
    m: int,
) -> Comparison:
    """Test a candidate against the baseline at level ``alpha/m`` (Bonferroni)."""
    level = alpha / max(m, 1)
    q = max(cand.k - base.k, 1)
    d = base.chi2 - cand.chi2
    dof = max(cand.n - cand.k, 1)
    reasons: list[str] = []
    if not (math.isfinite(d) and math.isfinite(cand.chi2)):
        return Comparison(
            d,
            q,
            math.nan,
            math.nan,
            math.nan,
            "",
            math.nan,
            math.nan,
            math.nan,
            level,
            False,
            ["not evaluated"],
        )
    F = (d / q) / (cand.chi2 / dof)
    fp = float(stats.f.sf(F, q, dof)) if F > 0 else 1.0
    lp = float(stats.chi2.sf(d, q)) if d > 0 else 1.0
    name, z = null_z(params, cand.stderr, extras)
    zp = float(2 * stats.norm.sf(z)) if math.isfinite(z) else math.nan
    gain = base.holdout_tail - cand.holdout_tail
    if not fp < level:
        reasons.append(f"improvement not beyond noise (F = {F:.3g}, p = {fp:.2g} ≥ {level:.2g})")
    if not zp < level:
        reasons.append(
            f"{name or 'extra parameter'} not significantly different from its null "
            f"value (z = {z:.3g})"
        )
    if math.isfinite(gain) and gain <= 0:
        reasons.append("does not predict the held-out largest displacements better")
    return Comparison(d, q, float(F), fp, lp, name, z, zp, gain, level, not reasons, reasons)
