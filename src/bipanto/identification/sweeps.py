"""Sweeps of whole fits: multi-start fits and a parametric noise bootstrap.

Each task is a complete, serial, deterministic fit; the tasks run on any
executor (serially, ``workers=N`` processes, a Dask ``LocalCluster`` with
``dask="local"`` or a scheduler address) and are seeded per task
(``numpy.random.default_rng([seed, k])``), so the results do not depend on
where or in which order the tasks ran. With ``checkpoint`` every finished
task is stored as it completes (and each fit also checkpoints its
evaluations where the worker shares this machine's files): rerunning the
same call after a kill resumes and gives the same result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from ..experiments.recordings import DataSet
from ..modelspec import BaseSpec, ModelSpec
from .checkpoint import ResultCheckpoint, params_key
from .cost import CostSettings
from .evaluator import Evaluator
from .executors import Executor, make_executor
from .fingerprint import problem_fingerprint
from .parameters import Parameters
from .result import FitResult
from .runner import FitTask, check_sweep_args, run_fit_task, run_tasks, sweep_fingerprint
from .runner import task_checkpoint as _task_cp
from .sampling import (
    distinct_minima,
    draw_starts,
    model_curves,
    noise_levels,
    replicate,
    statistics,
)
from .stats import uncertainty
from .sweep_results import BootstrapResult, MultiStartResult


class _Run:
    """Executor, checkpoint and progress bar of one sweep (a context manager)."""

    def __init__(
        self,
        desc: str,
        total: int,
        workers: int,
        dask: str | None,
        executor: Executor | None,
        progress: bool,
    ) -> None:
        self.own = executor is None
        self.executor = make_executor(workers, dask) if self.own else executor
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="fit")

    def tick(self, i: int, rec: dict, replayed: bool) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def __enter__(self) -> _Run:
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.own:
            self.executor.close()


def _checkpoints(checkpoint: str | Path | None, fingerprint: dict, restart: bool, what: str):
    if checkpoint is None:
        return None, None
    path = Path(checkpoint)
    return ResultCheckpoint(path, fingerprint, restart, what), path.with_name(path.name + ".d")


def multistart(
    dataset: DataSet,
    n_starts: int,
    seed: int = 0,
    *,
    center: Mapping[str, float] | None = None,
    box: float = 4.0,
    method: str = "least-squares",
    spec: ModelSpec | None = None,
    settings: CostSettings | None = None,
    fixed: Sequence[str] = (),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    max_evaluations: int | None = None,
    tolerances: Mapping[str, float] | None = None,
    workers: int = 1,
    dask: str | None = None,
    executor: Executor | None = None,
    checkpoint: str | Path | None = None,
    restart: bool = False,
    progress: bool = False,
) -> MultiStartResult:
    """Fit from ``n_starts`` random starts in a box around ``center``.

    Parameters
    ----------
    dataset : DataSet
        Validated recordings.
    n_starts : int
        Number of starts (each a full fit).
    seed : int
        Start ``k`` is drawn from ``default_rng([seed, k])`` (see :func:`draw_starts`):
        the first starts do not change when ``n_starts`` grows.
    center : mapping, optional
        Centre of the box (default the paper's start 20, 10, 50).
    box : float
        Log-uniform range factor: ``[c/box, c·box]`` per varied parameter.
    method, spec, settings, fixed, bounds, max_evaluations, tolerances
        As for :func:`~.optimize.fit`.
    workers, dask, executor
        Where the fits run: serially, ``workers`` processes, ``dask="local"``
        (a ``LocalCluster`` of ``workers`` processes) or a scheduler address,
        or an open executor (left open).
    checkpoint : str or Path, optional
        File of finished fits (resumed when it exists); each fit's evaluations
        go to ``<checkpoint>.d/start_<k>.jsonl``.
    restart : bool
        Ignore existing checkpoints.
    progress : bool
        Show a tqdm bar over the fits.

    Returns
    -------
    MultiStartResult
        Every fit, the best one and the distinct minima reached.
    """
    t0 = time.perf_counter()
    check_sweep_args(dataset, n_starts, seed)
    spec = spec if spec is not None else BaseSpec()
    settings = settings or CostSettings()
    base = Parameters.for_spec(spec, center, tuple(fixed), bounds)
    starts = draw_starts(base, n_starts, seed, box)
    fp = sweep_fingerprint(
        "multistart",
        problem_fingerprint(dataset, spec, settings),
        method,
        base,
        max_evaluations,
        tolerances,
    )
    cp, cpdir = _checkpoints(checkpoint, fp, restart, "multi-start sweep")
    keys = ["start " + ",".join(params_key(s, spec.parameters)) for s in starts]
    with _Run("multi-start", n_starts, workers, dask, executor, progress) as run:
        tasks = [
            FitTask(
                dataset,
                method,
                base.with_values(s),
                spec,
                settings,
                max_evaluations,
                tolerances,
                _task_cp(cpdir, f"start_{k:03d}", run.executor),
                restart,
            )
            for k, s in enumerate(starts)
        ]
        recs, _ = run_tasks(keys, tasks, run_fit_task, run.executor, cp, run.tick)
        where = run.executor.description
    fits = [FitResult.from_dict(r["fit"]) if r["fit"] else None for r in recs]
    costs = [(f.cost, k) for k, f in enumerate(fits) if f is not None and math.isfinite(f.cost)]
    return MultiStartResult(
        method,
        seed,
        float(box),
        base.values,
        base.varying,
        starts,
        fits,
        [r["error"] for r in recs],
        [float(r["wall_s"]) for r in recs],
        min(costs)[1] if costs else None,
        distinct_minima(fits, base.varying),
        str(dataset.path or ""),
        spec.name,
        settings.to_dict(),
        where,
        time.perf_counter() - t0,
    )


def _bootstrap_task(job: tuple) -> dict:
    """Build replicate ``b`` and refit it (top-level: picklable)."""
    dataset, curves, noise_N, seed, b, task = job
    rec = run_fit_task(replace(task, dataset=replicate(dataset, curves, noise_N, seed, b)))
    f = rec["fit"]
    if f is None:
        return {
            "params": None,
            "cost": math.inf,
            "success": False,
            "evaluations": 0,
            "error": rec["error"],
            "wall_s": rec["wall_s"],
        }
    return {
        "params": {n: f["params"][n] for n in f["varied"]},
        "cost": f["cost"],
        "success": f["success"],
        "evaluations": f["evaluations"],
        "error": "",
        "wall_s": rec["wall_s"],
    }


def bootstrap(
    dataset: DataSet,
    params: Mapping[str, float],
    n: int,
    seed: int = 0,
    *,
    noise: str | float = "estimated",
    start: Mapping[str, float] | None = None,
    method: str = "least-squares",
    spec: ModelSpec | None = None,
    settings: CostSettings | None = None,
    fixed: Sequence[str] = (),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    max_evaluations: int | None = None,
    tolerances: Mapping[str, float] | None = None,
    workers: int = 1,
    dask: str | None = None,
    executor: Executor | None = None,
    checkpoint: str | Path | None = None,
    restart: bool = False,
    progress: bool = False,
) -> BootstrapResult:
    """Parametric bootstrap: refit model curves plus resampled noise ``n`` times.

    Replicate ``b`` of every experiment is the model's force at ``params`` at
    the recorded displacements plus Gaussian noise of the record's noise
    level, drawn from ``default_rng([seed, b])``; each replicate is refitted
    from ``start``. The spread of the refits is compared with the Jacobian
    standard errors at ``params`` for the same noise.

    Parameters
    ----------
    dataset : DataSet
        Validated recordings (force-only cost: shapes are not resampled).
    params : mapping
        All model parameters (usually the fitted values).
    n : int
        Replicates.
    seed : int
        Seed of the noise (per replicate, see above).
    noise : "estimated" or float
        ``"estimated"``: each record's noise from
        :func:`~.stats.estimate_noise`; a number: that σ (N) for every record.
    start : mapping, optional
        Start of every refit (default ``params``).
    method, spec, settings, fixed, bounds, max_evaluations, tolerances
        As for :func:`~.optimize.fit`.
    workers, dask, executor, checkpoint, restart, progress
        As for :func:`multistart` (each refit's evaluations go to
        ``<checkpoint>.d/replicate_<b>.jsonl``).

    Returns
    -------
    BootstrapResult
        The refitted values, their mean, std, percentiles and correlation, and
        the Jacobian standard errors.
    """
    t0 = time.perf_counter()
    check_sweep_args(dataset, n, seed)
    spec = spec if spec is not None else BaseSpec()
    settings = settings or CostSettings()
    if any(settings.weight(r.name) > 0 for r in dataset):
        raise ValueError("the bootstrap resamples force records only; use shape_weight = 0")
    centre = {k: float(v) for k, v in params.items()}
    missing = [p for p in spec.parameters if p not in centre]
    if missing:
        raise ValueError(f"params lacks {', '.join(missing)}")
    mode, sig = noise_levels(dataset, noise)
    p0 = Parameters.for_spec(spec, {**centre, **dict(start or {})}, tuple(fixed), bounds)
    varied = p0.varying
    fp = sweep_fingerprint(
        "bootstrap",
        problem_fingerprint(dataset, spec, settings),
        method,
        p0,
        max_evaluations,
        tolerances,
        params=centre,
        start=p0.values,
        noise_N=sig,
        seed=seed,
    )
    cp, cpdir = _checkpoints(checkpoint, fp, restart, "bootstrap")
    with _Run("bootstrap", n, workers, dask, executor, progress) as run:
        curves = model_curves(dataset, centre, spec, settings, run.executor)
        jev = Evaluator(dataset, spec, settings, run.executor)
        unc = uncertainty(jev.evaluate(centre, varied), jev.targets, sig, varied)
        jobs = [
            (
                dataset,
                curves,
                sig,
                seed,
                b,
                FitTask(
                    dataset,
                    method,
                    p0,
                    spec,
                    settings,
                    max_evaluations,
                    tolerances,
                    _task_cp(cpdir, f"replicate_{b:04d}", run.executor),
                    restart,
                ),
            )
            for b in range(n)
        ]
        recs, _ = run_tasks(
            [f"replicate {b}" for b in range(n)], jobs, _bootstrap_task, run.executor, cp, run.tick
        )
        where = run.executor.description
    samples = [r["params"] for r in recs]
    costs = [float(r["cost"]) for r in recs]
    used = [s for s, k in zip(samples, costs) if s is not None and math.isfinite(k)]
    mean, std, pct, corr = statistics(used, varied)
    ratio = {k: std[k] / unc.stderr[k] if unc.stderr[k] > 0 else math.nan for k in varied}
    return BootstrapResult(
        method,
        seed,
        n,
        mode,
        sig,
        centre,
        varied,
        samples,
        costs,
        [bool(r["success"]) for r in recs],
        [int(r["evaluations"]) for r in recs],
        [r["error"] for r in recs],
        [float(r["wall_s"]) for r in recs],
        mean,
        std,
        pct,
        corr,
        unc.stderr,
        ratio,
        str(dataset.path or ""),
        spec.name,
        settings.to_dict(),
        where,
        time.perf_counter() - t0,
    )
