"""Tests of model choice on dense records: a candidate against the baseline.

The statistics of each fit (χ², AIC, BIC, standard errors, hold-outs) are
:class:`~bipanto.identification.stats.FitStatistics`; the ranking uses BIC.
Here, on the whitened residuals ``r = (F_sim − F_meas)/σ_i``:

* nested F test (e.g. Seber & Wild, *Nonlinear Regression*, 1989, §5.3):
  ``F = ((χ²₀ − χ²₁)/q) / (χ²₁/(n − k₁))`` against ``F(q, n − k₁)`` — the
  common noise scale cancels, so a biased σ estimate cannot fake an improvement;
* Wald z of an extra parameter against its null value (``c = 0``, compliance
  ``1/k_clamp = 0``, contact distance ``t_c = 0``);
* the gain in the held-out prediction of the largest displacements.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from scipy import stats

from ..identification.stats import FitStatistics

#: extra parameter -> (transform to the scale with a finite null, null value)
NULLS: dict[str, tuple[str, float]] = {
    "c_e": ("linear", 0.0),
    "c_r": ("linear", 0.0),
    "c_r1": ("linear", 0.0),
    "c_r2": ("linear", 0.0),
    "u_slack": ("linear", 0.0),
    "f_offset": ("linear", 0.0),
    "k_clamp": ("inverse", 0.0),
    "t_c": ("linear", 0.0),
    "k_c": ("linear", 0.0),
}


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
    """The tested extra parameter and its Wald z against the null value.

    The first extra of :data:`NULLS` order; of per-test parameters (``u_slack[A1]``,
    ``f_offset[B1]``, …) the one furthest from its null.
    """
    best: tuple[str, float] = ("", math.nan)
    order = list(NULLS)
    for nm in sorted(
        extras, key=lambda x: order.index(x.split("[")[0]) if x.split("[")[0] in NULLS else 99
    ):
        if nm not in stderr:
            continue
        kind, null = NULLS.get(nm.split("[")[0], ("linear", 0.0))
        v, se = float(params[nm]), float(stderr[nm])
        v = max(v, 0.0) if nm.startswith("u_slack") else v  # the map clips the slack at 0
        if kind == "inverse":  # compliance 1/k: se(1/k) = se(k)/k², z = k/se(k)
            v, se = 1.0 / v, se / (v * v)
        z = abs(v - null) / se if se > 0 else (math.inf if v != null else 0.0)
        if "[" not in nm:
            return nm, float(z)
        if not z <= best[1]:
            best = (nm, float(z))
    return best


def compare(
    base: FitStatistics,
    cand: FitStatistics,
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
    # the largest of q per-test z values: Bonferroni over the tests
    nz = sum("[" in x for x in extras) if "[" in name else 1
    zp = float(min(1.0, 2 * nz * stats.norm.sf(z))) if math.isfinite(z) else math.nan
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
