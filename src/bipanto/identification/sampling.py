"""Pieces of the sweeps: start points, minima, model curves, noise, replicates, statistics."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from ..experiments.recordings import DataSet
from ..modelspec import ModelSpec
from .cost import CostSettings
from .executors import Executor
from .parameters import Parameters
from .result import FitResult
from .stats import estimate_noise
from .sweep_results import PERCENTILES
from .tasks import Task, run_task


def draw_starts(params: Parameters, n: int, seed: int, box: float) -> list[dict[str, float]]:
    """``n`` start points around ``params``' values (start ``k`` from ``default_rng([seed, k])``).

    A log-space parameter is drawn log-uniformly in ``[c/box, c·box]``, a
    linear one uniformly in ``c ± (box − 1)·max(|c|, 1)``; both are clipped
    into the parameter's bounds. Fixed parameters stay at their value.
    """
    if not (math.isfinite(box) and box > 1):
        raise ValueError(f"box must be a finite factor > 1, got {box!r}")
    out = []
    for k in range(n):
        rng = np.random.default_rng([seed, k])
        vals = dict(params.values)
        for name in params.varying:
            p = params[name]
            if p.log:
                lo, hi = math.log(p.value / box), math.log(p.value * box)
            else:
                w = (box - 1) * max(abs(p.value), 1.0)
                lo, hi = p.value - w, p.value + w
            blo, bhi = p.internal_bounds()
            lo, hi = max(lo, blo), min(hi, bhi)
            vals[name] = p.from_internal(float(rng.uniform(lo, hi)))
        out.append(vals)
    return out


def distinct_minima(
    fits: Sequence[FitResult | None], varied: Sequence[str], rtol: float = 1e-3
) -> list[dict]:
    """End points grouped when all varied parameters agree within ``rtol`` (best first)."""
    order = sorted(
        (k for k, f in enumerate(fits) if f is not None and math.isfinite(f.cost)),
        key=lambda k: (fits[k].cost, k),
    )
    groups: list[dict] = []
    for k in order:
        p = fits[k].params
        for g in groups:
            if all(abs(p[n] - g["params"][n]) <= rtol * abs(g["params"][n]) for n in varied):
                g["starts"].append(k)
                break
        else:
            groups.append({"params": dict(p), "cost": fits[k].cost, "starts": [k]})
    for g in groups:
        g["starts"].sort()
    return groups


def model_curves(
    dataset: DataSet,
    params: Mapping[str, float],
    spec: ModelSpec,
    settings: CostSettings,
    executor: Executor,
) -> dict[str, np.ndarray]:
    """The model's force at every recorded displacement of every experiment, N."""
    tasks, keep = [], []
    for r in dataset:
        pos = r.displacement > 0
        keep.append(pos)
        tasks.append(
            Task(spec, r.build_args, dict(params), r.displacement[pos], False, settings.options)
        )
    out = {}
    for r, pos, sim in zip(dataset, keep, executor.map(run_task, tasks)):
        if not sim.complete:
            raise ValueError(
                f"the model at {dict(params)} cannot follow the record of {r.name}: {sim.message}"
            )
        f = np.zeros(r.displacement.size)
        f[pos] = sim.force
        out[r.name] = f
    return out


def noise_levels(dataset: DataSet, noise: str | float) -> tuple[str, dict[str, float]]:
    """``("estimated" | "sigma", {experiment: σ (N)})`` for a ``noise`` argument."""
    if isinstance(noise, str):
        if noise != "estimated":
            raise ValueError(
                f"noise must be 'estimated' or a standard deviation in N, got {noise!r}"
            )
        sig = {r.name: estimate_noise(r.displacement, r.force) for r in dataset}
        bad = [n for n, s in sig.items() if not math.isfinite(s)]
        if bad:
            raise ValueError(
                f"cannot estimate the noise of {', '.join(bad)} (fewer than 8 "
                "samples); give the noise level explicitly"
            )
        return "estimated", sig
    if isinstance(noise, bool) or not (
        isinstance(noise, (int, float)) and math.isfinite(noise) and noise >= 0
    ):
        raise ValueError(f"noise must be 'estimated' or a finite σ >= 0 (N), got {noise!r}")
    return "sigma", {r.name: float(noise) for r in dataset}


def replicate(
    dataset: DataSet,
    curves: Mapping[str, np.ndarray],
    noise_N: Mapping[str, float],
    seed: int,
    b: int,
) -> DataSet:
    """Bootstrap replicate ``b``: model curves plus noise drawn from ``default_rng([seed, b])``."""
    rng = np.random.default_rng([seed, b])
    recs = []
    for r in dataset:
        f = curves[r.name] + rng.normal(0.0, noise_N[r.name], r.displacement.size)
        recs.append(
            replace(
                r,
                force=f,
                shapes=None,
                images={},
                path=None,
                provenance={"synthetic": True, "source": f"bootstrap replicate {b} (seed {seed})"},
            )
        )
    return DataSet(tuple(recs), dataset.path)


def statistics(samples: list[dict], names: list[str]) -> tuple:
    """``(mean, std, percentiles, correlation)`` of parameter samples (std with ddof 1)."""
    if not samples:
        nan = {n: math.nan for n in names}
        return nan, dict(nan), {f"{q:g}": dict(nan) for q in PERCENTILES}, []
    a = np.array([[s[n] for n in names] for s in samples], float)
    mean = dict(zip(names, a.mean(axis=0).tolist()))
    std = dict(
        zip(
            names, (a.std(axis=0, ddof=1) if len(a) > 1 else np.full(len(names), math.nan)).tolist()
        )
    )
    pct = {f"{q:g}": dict(zip(names, np.percentile(a, q, axis=0).tolist())) for q in PERCENTILES}
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.corrcoef(a, rowvar=False) if len(a) > 1 else np.full((len(names),) * 2, math.nan)
    return mean, std, pct, np.atleast_2d(corr).tolist()
