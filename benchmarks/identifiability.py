"""Identifiability of (k_e, k_r1, k_r2) from the paper's five tests, with 25 mN noise.

1. Local analysis at the paper's optimum β* on noise-free records sampled like
   ``data/paper-synthetic`` (240 jittered samples to 50 mm): per test, the
   relative force sensitivities ``p ∂F/∂p / F`` at u_max (they sum to 1: the
   force is homogeneous of degree 1 in β for Hookean springs), and the
   standard errors / correlations of the eq. 20 least-squares estimator from
   each test alone, from each leave-one-out set and from all five
   (``(JᵀJ)⁻¹JᵀΣJ(JᵀJ)⁻¹``, Σ the variance of each δ_ij from σ = 25 mN).
2. Monte Carlo: ``--realisations`` independent noise draws on the same
   records, each fitted by least squares from the paper's start (20, 10, 50);
   the spread of the fits is compared with the reported standard errors.

Usage: ``python benchmarks/identifiability.py [--realisations 10] [--workers 2] [--out f.json]``
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from bipanto import PAPER_PARAMS, PAPER_START
from bipanto.experiments import PRESETS
from bipanto.experiments.presets import EPS
from bipanto.experiments.recordings import DataSet, Recording
from bipanto.identification import Evaluator, fit
from bipanto.io.atomic import write_text
from bipanto.synthetic import synthesize

NAMES = ("k_e", "k_r1", "k_r2")
SIGMA = 0.025  # N, the paper's load-cell precision
SEED = 20221107  # as scripts/make_paper_synthetic.py


def clean_records() -> DataSet:
    return DataSet(
        tuple(
            synthesize(
                n,
                k,
                r,
                c,
                PAPER_PARAMS,
                50.0,
                eps_mm=EPS,
                reinforced=rf,
                n_samples=240,
                seed=SEED + i,
            )
            for i, (n, (k, r, c, rf)) in enumerate(PRESETS.items())
        )
    )


def covariance(J: list[np.ndarray], var: list[np.ndarray]) -> np.ndarray:
    """Sandwich covariance of unweighted least squares on stacked rows."""
    A, v = np.vstack(J), np.concatenate(var)
    inv = np.linalg.inv(A.T @ A)
    return inv @ (A.T * v) @ A @ inv


def summary(cov: np.ndarray) -> dict:
    p = np.array([PAPER_PARAMS[n] for n in NAMES])
    se = np.sqrt(np.diag(cov))
    corr = cov / np.outer(se, se)
    return {
        "rel_stderr": dict(zip(NAMES, (se / p).tolist())),
        "correlation": np.round(corr, 4).tolist(),
    }


def local_analysis(ds: DataSet) -> dict:
    ev = Evaluator(ds)
    e = ev.evaluate(PAPER_PARAMS, NAMES)
    p = np.array([PAPER_PARAMS[n] for n in NAMES])
    J = {t.name: e.jacobian[t.name] for t in ev.targets}  # dδ/dp, physical units
    var = {t.name: SIGMA**2 * t.interp_var / t.f_max**2 for t in ev.targets}
    out: dict = {"per_test": {}, "subsets": {}}
    for t in ev.targets:
        Ji = e.jacobian[t.name]  # dδ/dp, (20, 3)
        f_end = t.measured[-1] + e.residuals[t.name][19] * t.f_max
        share = Ji[-1] * t.f_max * p / f_end  # p dF/dp / F at u_max
        svals = np.linalg.svd(Ji * p[None, :], compute_uv=False)
        entry = {
            "f_max_N": t.f_max,
            "sensitivity_share_at_umax": dict(zip(NAMES, share.tolist())),
            "share_sum": float(share.sum()),
            "condition_number": float(svals[0] / svals[-1]),
        }
        try:
            entry.update(summary(covariance([J[t.name]], [var[t.name]])))
        except np.linalg.LinAlgError:
            entry["rel_stderr"] = "singular"
        out["per_test"][t.name] = entry
    names = [t.name for t in ev.targets]
    for k in (len(names) - 1, len(names)):
        for sub in itertools.combinations(names, k):
            label = (
                "all five"
                if k == len(names)
                else "without " + next(n for n in names if n not in sub)
            )
            out["subsets"][label] = summary(covariance([J[n] for n in sub], [var[n] for n in sub]))
    return out


def monte_carlo(ds: DataSet, realisations: int, workers: int) -> dict:
    rng = np.random.default_rng(12345)
    fits, ses, evals, walls = [], [], [], []
    for _ in range(realisations):
        noisy = DataSet(
            tuple(
                Recording(
                    r.name,
                    r.kind,
                    r.rows,
                    r.columns,
                    r.eps_mm,
                    r.displacement,
                    r.force + rng.normal(0, SIGMA, r.force.size),
                    r.beta_deg,
                    r.reinforced,
                )
                for r in ds
            )
        )
        res = fit(noisy, "least-squares", PAPER_START, workers=workers)
        fits.append([res.values[n] for n in NAMES])
        ses.append([res.stderr[n] for n in NAMES])
        evals.append(res.evaluations)
        walls.append(res.wall_s)
    F, S = np.array(fits), np.array(ses)
    p = np.array([PAPER_PARAMS[n] for n in NAMES])
    spread = F.std(axis=0, ddof=1)
    return {
        "realisations": realisations,
        "mean_rel_error": dict(zip(NAMES, (F.mean(0) / p - 1).tolist())),
        "max_abs_rel_error": dict(zip(NAMES, np.abs(F / p - 1).max(0).tolist())),
        "rel_spread_of_fits": dict(zip(NAMES, (spread / p).tolist())),
        "mean_reported_rel_stderr": dict(zip(NAMES, (S.mean(0) / p).tolist())),
        "spread_over_stderr": dict(zip(NAMES, (spread / S.mean(0)).tolist())),
        "empirical_correlation": np.round(np.corrcoef(F.T), 4).tolist(),
        "evaluations_per_fit": evals,
        "median_fit_wall_s": float(np.median(walls)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realisations", type=int, default=10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    t0 = time.perf_counter()
    ds = clean_records()
    res = {"params": PAPER_PARAMS, "sigma_N": SIGMA, "local": local_analysis(ds)}
    if a.realisations > 1:
        res["monte_carlo"] = monte_carlo(ds, a.realisations, a.workers)
    res["wall_s"] = time.perf_counter() - t0
    text = json.dumps(res, indent=1)
    if a.out:
        write_text(a.out, text + "\n")
    print(text)


if __name__ == "__main__":
    main()
