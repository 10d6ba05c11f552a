"""Sweeps of whole fits: multi-start fits and a parametric noise bootstrap.

Each task is a complete, serial, deterministic fit; the tasks run on any
executor (serially, ``workers=N`` processes, a Dask ``LocalCluster`` with
``dask="local"`` or a scheduler address) and are seeded per task
(``numpy.random.default_rng([seed, k])``), so the results do not depend on
where or in which order the tasks ran. With ``checkpoint`` every finished
task is stored as it completes (and each fit also checkpoints its
evaluations where the worker shares this machine's files): rerunning the
same call after a kill resumes and gives the same result.

Pieces: :func:`run_tasks` runs independent tasks on an executor,
checkpointed per task (finished tasks are stored in a
:class:`~.checkpoint.ResultCheckpoint` as they complete, in whatever order,
and replayed on a rerun; every result is stored and returned as the same
JSON-ready record, so results are bit-identical however they ran);
:func:`draw_starts`, :func:`distinct_minima`, :func:`model_curves`,
:func:`noise_levels`, :func:`replicate` and :func:`statistics` are the
sampling steps of the sweeps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..experiments.recordings import DataSet
from ..io.serial import round_trip
from ..modelspec import BaseSpec, ModelSpec
from .checkpoint import ResultCheckpoint, params_key, problem_fingerprint
from .cost import CostSettings
from .evaluator import Evaluator
from .executors import Executor, completed, make_executor
from .optimize import METHODS, FitError, fit
from .parameters import Parameters
from .result import FitResult
from .stats import estimate_noise, uncertainty
from .sweep_results import PERCENTILES, BootstrapResult, MultiStartResult
from .tasks import Task, run_task


def run_tasks(
    keys: Sequence[str],
    tasks: Sequence[Any],
    fn: Callable[[Any], dict],
    executor: Executor,
    checkpoint: ResultCheckpoint | None = None,
    on_result: Callable[[int, dict, bool], None] | None = None,
) -> tuple[list[dict], int]:
    """Results of ``fn`` over ``tasks`` in task order, replaying finished ones.

    Parameters
    ----------
    keys : sequence of str
        Unique key of each task in the checkpoint.
    tasks : sequence
        Picklable tasks.
    fn : callable
        Top-level function ``task -> JSON-ready dict``.
    executor : Executor
        Where the tasks run.
    checkpoint : ResultCheckpoint, optional
        Finished results (replayed, and appended as tasks finish).
    on_result : callable, optional
        Called as ``on_result(index, record, replayed)`` for every task (progress bars).

    Returns
    -------
    results : list of dict
        One record per task, in task order.
    replayed : int
        Tasks taken from the checkpoint.
    """
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    out: list[dict | None] = [None] * len(tasks)
    todo = []
    for i, key in enumerate(keys):
        rec = checkpoint.get(key) if checkpoint is not None else None
        if rec is not None:
            out[i] = rec
            if on_result is not None:
                on_result(i, rec, True)
        else:
            todo.append(i)
    for j, rec in completed(executor, fn, [tasks[i] for i in todo]):
        i = todo[j]
        if checkpoint is not None:
            checkpoint.add(keys[i], rec)
            rec = checkpoint.get(keys[i])  # the stored (JSON round-tripped) record
        else:  # the same round trip, so results never depend on checkpointing
            rec = round_trip(rec)
        out[i] = rec
        if on_result is not None:
            on_result(i, rec, False)
    return out, len(tasks) - len(todo)  # type: ignore[return-value]


@dataclass(frozen=True)
class FitOptions:
    """How every fit of a sweep is done (the arguments of :func:`~.optimize.fit`).

    Attributes
    ----------
    method : str
        Optimiser (:data:`~.optimize.METHODS`).
    spec : ModelSpec
        Model specification (default the paper's model).
    settings : CostSettings
        Cost settings (default eq. 20 with 20 points).
    max_evaluations : int or None
        Evaluation budget of each fit.
    tolerances : dict or None
        Optimiser tolerances.
    """

    method: str = "least-squares"
    spec: ModelSpec = field(default_factory=BaseSpec)
    settings: CostSettings = field(default_factory=CostSettings)
    max_evaluations: int | None = None
    tolerances: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")

    def parameters(self, params: Parameters | Mapping[str, float] | None) -> Parameters:
        """``params`` as :class:`~.parameters.Parameters` of the spec (a mapping: start values)."""
        return params if isinstance(params, Parameters) else Parameters.for_spec(self.spec, params)


@dataclass(frozen=True)
class RunOptions:
    """Where and how a sweep runs.

    Attributes
    ----------
    workers, dask, executor
        Serially, ``workers`` processes, ``dask="local"`` (a ``LocalCluster``
        of ``workers`` processes) or a scheduler address, or an open executor
        (left open).
    checkpoint : str or Path, optional
        File of finished fits (resumed when it exists); each fit's evaluations
        go to ``<checkpoint>.d/<task>.jsonl``.
    restart : bool
        Ignore existing checkpoints.
    progress : bool
        Show a tqdm bar over the fits.
    """

    workers: int = 1
    dask: str | None = None
    executor: Executor | None = None
    checkpoint: str | Path | None = None
    restart: bool = False
    progress: bool = False


@dataclass(frozen=True, eq=False)
class FitTask:
    """One complete fit, run serially wherever the task lands.

    Attributes
    ----------
    dataset : DataSet
        The recordings to fit.
    parameters : Parameters
        Start values, bounds and fixed flags.
    options : FitOptions
        Method, model, cost settings, budget and tolerances.
    checkpoint : str or None
        Evaluation checkpoint of this fit (only where the worker shares the
        caller's file system).
    restart : bool
        Ignore an existing evaluation checkpoint.
    """

    dataset: DataSet
    parameters: Parameters
    options: FitOptions = field(default_factory=FitOptions)
    checkpoint: str | None = None
    restart: bool = False


def run_fit_task(task: FitTask) -> dict:
    """Run a :class:`FitTask`: ``{"fit": FitResult.to_dict() or None, "error": str}``.

    A fit that cannot start (:class:`~.optimize.FitError`, e.g. the model fails
    at the start point) is a result with ``fit = None``, not an exception.
    """
    t0 = time.perf_counter()
    try:
        o = task.options
        res = fit(
            task.dataset,
            o.method,
            task.parameters,
            spec=o.spec,
            settings=o.settings,
            max_evaluations=o.max_evaluations,
            tolerances=o.tolerances,
            checkpoint=task.checkpoint,
            restart=task.restart,
        )
    except FitError as err:
        return {"fit": None, "error": str(err), "wall_s": time.perf_counter() - t0}
    return {"fit": res.to_dict(), "error": "", "wall_s": time.perf_counter() - t0}


def task_checkpoint(directory: Path | None, name: str, executor: Executor) -> str | None:
    """Path of a task's own evaluation checkpoint, when its worker can write there."""
    if directory is None or not getattr(executor, "local", False):
        return None
    directory.mkdir(parents=True, exist_ok=True)
    return str(directory / f"{name}.jsonl")


def sweep_fingerprint(
    kind: str, dataset: DataSet, parameters: Parameters, options: FitOptions, **extra: Any
) -> dict:
    """What determines every task result of a sweep (checkpoint validity)."""
    limits = [
        {"name": p.name, "min": p.min, "max": p.max, "vary": p.vary, "log": p.log}
        for p in (parameters[n] for n in parameters)
    ]
    return {
        "sweep": kind,
        **problem_fingerprint(dataset, options.spec, options.settings),
        "method": options.method,
        "limits": limits,
        "max_evaluations": options.max_evaluations,
        "tolerances": dict(options.tolerances or {}),
        **extra,
    }


def finite(v: Any) -> bool:
    """``v`` is a finite number (JSON's ``"nan"``/``"inf"`` strings are not)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_sweep_args(dataset: DataSet, n: int, seed: int) -> None:
    """Validate the arguments every sweep shares (``ValueError`` naming the argument)."""
    if len(dataset) == 0:
        raise ValueError("the data set has no recordings")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"the number of tasks must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")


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
        p = fits[k].values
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
        sig = {r.name: estimate_noise(*r.loading_curve()) for r in dataset}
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


class _Run:
    """Executor, checkpoint and progress bar of one sweep (a context manager)."""

    def __init__(self, desc: str, total: int, run: RunOptions) -> None:
        self.own = run.executor is None
        self.executor = make_executor(run.workers, run.dask) if self.own else run.executor
        self.bar = None
        if run.progress:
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
    params: Parameters | Mapping[str, float] | None = None,
    box: float = 4.0,
    options: FitOptions | None = None,
    run: RunOptions | None = None,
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
    params : Parameters or mapping, optional
        Centre of the box (its values; default the paper's start 20, 10, 50),
        bounds (starts are clipped into them) and vary flags; a mapping gives
        the centre values only.
    box : float
        Log-uniform range factor: ``[c/box, c·box]`` per varied parameter.
    options : FitOptions
        How every fit is done.
    run : RunOptions
        Where the fits run, checkpoint (each fit's evaluations go to
        ``<checkpoint>.d/start_<k>.jsonl``) and progress bar.

    Returns
    -------
    MultiStartResult
        Every fit, the best one and the distinct minima reached.
    """
    t0 = time.perf_counter()
    check_sweep_args(dataset, n_starts, seed)
    o, ro = options or FitOptions(), run or RunOptions()
    spec, settings, method = o.spec, o.settings, o.method
    base = o.parameters(params)
    starts = draw_starts(base, n_starts, seed, box)
    fp = sweep_fingerprint("multistart", dataset, base, o)
    cp, cpdir = _checkpoints(ro.checkpoint, fp, ro.restart, "multi-start sweep")
    keys = ["start " + ",".join(params_key(s, spec.parameters)) for s in starts]
    with _Run("multi-start", n_starts, ro) as sweep:
        tasks = [
            FitTask(
                dataset,
                base.with_values(s),
                o,
                task_checkpoint(cpdir, f"start_{k:03d}", sweep.executor),
                ro.restart,
            )
            for k, s in enumerate(starts)
        ]
        recs, _ = run_tasks(keys, tasks, run_fit_task, sweep.executor, cp, sweep.tick)
        where = sweep.executor.description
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
    params: Parameters | Mapping[str, float],
    n: int,
    seed: int = 0,
    *,
    noise: str | float = "estimated",
    start: Mapping[str, float] | None = None,
    options: FitOptions | None = None,
    run: RunOptions | None = None,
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
    params : Parameters or mapping
        All model parameters (usually the fitted ones, ``FitResult.params``):
        their values are resampled; bounds and vary flags (a
        :class:`~.parameters.Parameters`) hold in every refit.
    n : int
        Replicates.
    seed : int
        Seed of the noise (per replicate, see above).
    noise : "estimated" or float
        ``"estimated"``: each record's noise from
        :func:`~.stats.estimate_noise`; a number: that σ (N) for every record.
    start : mapping, optional
        Start of every refit (default ``params``).
    options, run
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
    o, ro = options or FitOptions(), run or RunOptions()
    spec, settings, method = o.spec, o.settings, o.method
    if any(settings.weight(r.name) > 0 for r in dataset):
        raise ValueError("the bootstrap resamples force records only; use shape_weight = 0")
    centre = {
        k: float(v)
        for k, v in (params.values if isinstance(params, Parameters) else params).items()
    }
    missing = [p for p in spec.parameters if p not in centre]
    if missing:
        raise ValueError(f"params lacks {', '.join(missing)}")
    mode, sig = noise_levels(dataset, noise)
    p0 = o.parameters(params).with_values({**centre, **dict(start or {})})
    varied = p0.varying
    fp = sweep_fingerprint(
        "bootstrap", dataset, p0, o, params=centre, start=p0.values, noise_N=sig, seed=seed
    )
    cp, cpdir = _checkpoints(ro.checkpoint, fp, ro.restart, "bootstrap")
    with _Run("bootstrap", n, ro) as sweep:
        curves = model_curves(dataset, centre, spec, settings, sweep.executor)
        jev = Evaluator(dataset, spec, settings, sweep.executor)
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
                    p0,
                    o,
                    task_checkpoint(cpdir, f"replicate_{b:04d}", sweep.executor),
                    ro.restart,
                ),
            )
            for b in range(n)
        ]
        keys = [f"replicate {b}" for b in range(n)]
        recs, _ = run_tasks(keys, jobs, _bootstrap_task, sweep.executor, cp, sweep.tick)
        where = sweep.executor.description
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
