"""Fitting: Nelder–Mead (as the paper) or least squares with exact Jacobians.

Both work on the optimiser coordinates of :class:`~.parameters.Parameters`
(log space for stiffnesses). Least squares uses the residual vector of eq. 20
and its Jacobian from the solver's implicit-differentiation sensitivities
(finite differences for parameters without them).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.optimize as so

from ..experiments.recordings import DataSet
from ..modelspec import BaseSpec, ModelSpec
from .checkpoint import Checkpoint
from .cost import CostSettings
from .evaluation import Evaluation
from .evaluator import Evaluator
from .executors import Executor, make_executor
from .fingerprint import problem_fingerprint
from .parameters import Parameters
from .result import ExperimentFit, FitResult
from .stats import estimate_noise, uncertainty

METHODS = ("nelder-mead", "least-squares")
#: default tolerances (optimiser coordinates: ln k for stiffnesses)
TOLERANCES = {
    "nelder-mead": {"xatol": 1e-4, "fatol": 1e-9},
    "least-squares": {"ftol": 1e-10, "xtol": 1e-10, "gtol": 1e-10},
}


class FitError(RuntimeError):
    """The fit cannot start or proceed (e.g. the model fails at the start point)."""


def fit(
    dataset: DataSet,
    method: str = "least-squares",
    start: Mapping[str, float] | None = None,
    *,
    parameters: Parameters | None = None,
    spec: ModelSpec | None = None,
    settings: CostSettings | None = None,
    train: Sequence[str] | None = None,
    fixed: Sequence[str] = (),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    workers: int = 1,
    dask: str | None = None,
    executor: Executor | None = None,
    checkpoint: str | Path | None = None,
    restart: bool = False,
    max_evaluations: int | None = None,
    tolerances: Mapping[str, float] | None = None,
    progress: bool = False,
) -> FitResult:
    """Identify the parameters of ``spec`` from a data set.

    Parameters
    ----------
    dataset
        Validated recordings (:func:`~bipanto.experiments.recordings.load_dataset`).
    method
        ``"nelder-mead"`` (the paper's choice) or ``"least-squares"`` (scipy
        trust-region reflective with the exact Jacobian).
    start
        Start values (default the paper's start k_e = 20, k_r1 = 10, k_r2 = 50).
    parameters
        Full parameter description (overrides ``start``/``fixed``/``bounds``).
    spec
        Model specification (default the paper's model).
    settings
        Cost settings (default eq. 20 with 20 points per experiment).
    train
        Fit these experiments only; the others are predicted (``FitResult.test``).
    fixed, bounds
        Parameters held at their start; ``name -> (min, max)``.
    workers, dask
        Worker processes, or the address of a Dask scheduler.
    executor
        An open executor to use (and leave open) instead, e.g. one process
        pool shared by many fits.
    checkpoint
        File caching every evaluation; an existing one is resumed.
    restart
        Ignore an existing checkpoint.
    max_evaluations
        Budget of cost evaluations (``None``: the method's default).
    tolerances
        Override :data:`TOLERANCES` of the method.
    progress
        Show a tqdm bar over evaluations.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    t0 = time.perf_counter()
    spec = spec if spec is not None else BaseSpec()
    settings = settings or CostSettings()
    params = parameters or Parameters.for_spec(spec, start, tuple(fixed), bounds)
    varying = params.varying
    if not varying:
        raise ValueError("no parameter is varied")
    fit_names = list(train) if train else dataset.names
    unknown = [n for n in fit_names if n not in dataset.names]
    if unknown or len(set(fit_names)) != len(fit_names):
        raise ValueError(
            f"train: unknown or repeated experiment(s) in {fit_names} "
            f"(data set has {', '.join(dataset.names)})"
        )
    test_names = [n for n in dataset.names if n not in fit_names]
    fit_set = dataset.subset(fit_names)
    tol = {**TOLERANCES[method], **dict(tolerances or {})}
    history: list[dict] = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc=f"fit ({method})", unit="eval", leave=False)

    def hook(ev: Evaluation) -> None:
        history.append(
            {
                "params": dict(ev.params),
                "cost": ev.cost,
                "replayed": ev.replayed,
                "wall_s": ev.wall_s,
            }
        )
        if bar is not None:
            best = min(h["cost"] for h in history)
            bar.set_postfix(K=f"{ev.cost:.5g}", best=f"{best:.5g}", refresh=False)
            bar.update(1)

    own = executor is None
    executor = make_executor(workers, dask) if own else executor
    try:
        cp = None
        if checkpoint is not None:
            cp = Checkpoint(
                checkpoint, problem_fingerprint(fit_set, spec, settings), spec.parameters, restart
            )
        ev = Evaluator(fit_set, spec, settings, executor, cp, hook)
        if method == "nelder-mead":
            theta, success, message = _nelder_mead(ev, params, tol, max_evaluations)
        else:
            theta, success, message = _least_squares(ev, params, tol, max_evaluations)
        best = params.from_internal(theta)
        final = ev.evaluate(best, jacobian=varying)
        test = None
        if test_names:
            tev = Evaluator(dataset.subset(test_names), spec, settings, executor)
            pred = tev.evaluate(best)
            test = {
                "experiments": test_names,
                "cost": pred.cost,
                "per_experiment": {
                    t.name: ExperimentFit.from_evaluation(pred, t) for t in tev.targets
                },
            }
    finally:
        if own:
            executor.close()
        if bar is not None:
            bar.close()
    noise = {r.name: estimate_noise(r.displacement, r.force) for r in fit_set}
    unc = uncertainty(final, ev.targets, noise, varying)
    return FitResult(
        method=method,
        params=best,
        start=params.values,
        varied=varying,
        cost=final.cost,
        per_experiment={t.name: ExperimentFit.from_evaluation(final, t) for t in ev.targets},
        evaluations=ev.evaluations,
        solves=ev.solves,
        replayed=ev.replayed,
        wall_s=time.perf_counter() - t0,
        success=bool(success),
        message=str(message),
        history=history,
        stderr=unc.stderr,
        stderr_residual=unc.stderr_residual,
        correlation=unc.correlation,
        noise_N=unc.noise_N,
        residual_ratio=unc.residual_ratio,
        test=test,
        dataset=str(dataset.path or ""),
        spec=spec.name,
        settings=settings.to_dict(),
        workers=executor.description,
    )


def _nelder_mead(
    ev: Evaluator, params: Parameters, tol: Mapping[str, float], max_evaluations: int | None
):
    """Minimise K with scipy's Nelder–Mead in optimiser coordinates."""
    memo = _Memo(ev, params, ())

    def cost(theta: np.ndarray) -> float:
        return memo(theta).cost

    theta0 = params.to_internal()
    if not memo(theta0).ok:
        raise FitError(_start_failure(memo(theta0), params))
    lo, hi = params.internal_bounds()
    bounds = list(zip(lo, hi)) if np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)) else None
    opts = {
        "xatol": tol["xatol"],
        "fatol": tol["fatol"],
        "maxfev": max_evaluations or 400 * theta0.size,
    }
    res = so.minimize(cost, theta0, method="Nelder-Mead", bounds=bounds, options=opts)
    return res.x, res.success, res.message


def _least_squares(
    ev: Evaluator, params: Parameters, tol: Mapping[str, float], max_evaluations: int | None
):
    """Minimise ‖r‖² with scipy's TRF and the exact Jacobian in optimiser coordinates."""
    varying = params.varying
    evaluate = _Memo(ev, params, varying)

    def fun(theta: np.ndarray) -> np.ndarray:
        return evaluate(theta).vector()

    def jac(theta: np.ndarray) -> np.ndarray:
        e = evaluate(theta)
        return e.matrix(varying) * params.chain_factors(e.params)[None, :]

    theta0 = params.to_internal()
    if not evaluate(theta0).ok:
        raise FitError(_start_failure(evaluate(theta0), params))
    lo, hi = params.internal_bounds()
    res = so.least_squares(
        fun,
        theta0,
        jac=jac,
        bounds=(lo, hi),
        method="trf",
        x_scale=1.0,
        ftol=tol["ftol"],
        xtol=tol["xtol"],
        gtol=tol["gtol"],
        max_nfev=max_evaluations,
    )
    return res.x, res.status > 0, res.message


class _Memo:
    """Evaluation at optimiser coordinates, remembering the last one (fun/jac pairs)."""

    def __init__(self, ev: Evaluator, params: Parameters, jac: Sequence[str]) -> None:
        self.ev, self.params, self.jac = ev, params, tuple(jac)
        self.key: bytes | None = None
        self.last: Evaluation | None = None

    def __call__(self, theta: np.ndarray) -> Evaluation:
        key = np.asarray(theta, float).tobytes()
        if key != self.key:
            self.key, self.last = key, self.ev.evaluate(self.params.from_internal(theta), self.jac)
        return self.last  # type: ignore[return-value]


def _start_failure(e: Evaluation, params: Parameters) -> str:
    msgs = "; ".join(f"{k}: {v}" for k, v in e.failed.items()) or "non-finite cost"
    return f"the model cannot be evaluated at the start {params.values}: {msgs}"
