"""Fitting: Nelder–Mead (as the paper), least squares, or bounded Levenberg–Marquardt.

All work on the optimiser coordinates of :class:`~.parameters.Parameters`
(log space for stiffnesses) and on either residual kind of the evaluator (the
paper's cost, or the dense χ² of :class:`~.cost.DenseSettings`). Least squares
and Levenberg–Marquardt use the residual vector and its Jacobian from the
solver's implicit-differentiation sensitivities (finite differences for
parameters without them).

``"least-squares"`` is scipy's trust-region reflective method; its initial
trust radius is ``‖θ₀‖`` — a factor ``e^6`` on the stiffnesses — so a model
that cannot explain the data may wander into absurd stiffnesses, where solves
are slow and fragile. ``"levenberg-marquardt"`` (:func:`levenberg_marquardt`)
limits every step to :attr:`LMOptions.max_step` in the fit coordinates
instead (a factor ``e^0.7 ≈ 2`` by default): the candidate refits of the
diagnosis use it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.optimize as so

from ..experiments.recordings import DataSet
from ..modelspec import BASE_PARAMETERS, BaseSpec, ModelSpec
from .checkpoint import Checkpoint, problem_fingerprint
from .cost import CostSettings, DenseSettings
from .evaluator import Evaluation, Evaluator
from .executors import Executor, make_executor
from .parameters import Parameters
from .result import ExperimentFit, FitResult
from .stats import dense_statistics, estimate_noise, uncertainty

METHODS = ("nelder-mead", "least-squares", "levenberg-marquardt")
#: the methods of the paper cost on the command line (the Levenberg–Marquardt
#: defaults, :class:`LMOptions`, are set for the dense χ²)
PAPER_METHODS = METHODS[:2]
#: default tolerances (optimiser coordinates: ln k for stiffnesses)
TOLERANCES = {
    "nelder-mead": {"xatol": 1e-4, "fatol": 1e-9},
    "least-squares": {"ftol": 1e-10, "xtol": 1e-10, "gtol": 1e-10},
    "levenberg-marquardt": {},
}


class FitError(RuntimeError):
    """The fit cannot start or proceed (e.g. the model fails at the start point)."""


@dataclass(frozen=True)
class LMOptions:
    """Options of the bounded Levenberg–Marquardt method (:func:`levenberg_marquardt`).

    Attributes
    ----------
    max_iterations
        Accepted steps at most.
    max_step
        Largest change of a base stiffness's fit coordinate per step.
    extra_step
        Largest change of another parameter's fit coordinate per step.
    rtol
        Stop when an accepted step lowers ``‖r‖²`` by less than this fraction.
    min_gain
        Stop when the linearised model predicts a decrease of ``‖r‖²`` below
        this: χ² units for the dense residual (for the paper cost, ``‖r‖² = K²``
        is of order 1e-5; give a correspondingly small value).
    """

    max_iterations: int = 12
    max_step: float = 0.7
    extra_step: float = 0.5
    rtol: float = 1e-3
    min_gain: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 0):
            raise ValueError(
                f"LMOptions.max_iterations must be an integer >= 0, got {self.max_iterations!r}"
            )
        for name in ("max_step", "extra_step", "rtol", "min_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"LMOptions.{name} must be a positive number, got {v!r}")


@dataclass
class LMResult:
    """Summary of a :func:`levenberg_marquardt` run.

    Attributes
    ----------
    start
        Start parameters.
    evaluations
        Evaluations (with the Jacobian), the start included.
    iterations
        Accepted steps.
    success
        Converged (predicted or relative decrease below tolerance).
    message
        Why it stopped.
    history
        ``‖r‖²`` after each accepted step (first entry: the start).
    """

    start: dict[str, float]
    evaluations: int
    iterations: int
    success: bool
    message: str
    history: list[float] = field(default_factory=list)


def fit(
    dataset: DataSet,
    method: str = "least-squares",
    params: Parameters | Mapping[str, float] | None = None,
    *,
    spec: ModelSpec | None = None,
    settings: CostSettings | DenseSettings | None = None,
    lm: LMOptions | None = None,
    train: Sequence[str] | None = None,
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
        ``"nelder-mead"`` (the paper's choice), ``"least-squares"`` (scipy
        trust-region reflective with the exact Jacobian) or
        ``"levenberg-marquardt"`` (bounded steps, :class:`LMOptions`).
    params
        Start values, bounds and vary flags as :class:`~.parameters.Parameters`
        (e.g. ``Parameters.for_spec(spec, start, fixed, bounds)``); a plain
        mapping gives start values only (missing ones and the default: the
        paper's start k_e = 20, k_r1 = 10, k_r2 = 50).
    spec
        Model specification (default the paper's model).
    settings
        Residual kind: :class:`~.cost.CostSettings` (default eq. 20 with 20
        points per experiment) or :class:`~.cost.DenseSettings` (χ² over every
        recorded sample, noise from the records).
    lm
        Options of ``"levenberg-marquardt"``.
    train
        Fit these experiments only; the others are predicted (``FitResult.test``).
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
    if not isinstance(params, Parameters):
        params = Parameters.for_spec(spec, params)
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
        elif method == "least-squares":
            theta, success, message = _least_squares(ev, params, tol, max_evaluations)
        if method == "levenberg-marquardt":
            memo = _Memo(ev, params, varying)
            final, lmr = levenberg_marquardt(memo.at, params, lm, max_evaluations)
            best, success, message = final.params, lmr.success, lmr.message
        else:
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
    statistics = None
    if settings.kind == "dense":
        statistics = dense_statistics(final, params)
        unc = statistics.uncertainty(dict(settings.sigma))
    else:
        noise = {r.name: estimate_noise(*r.loading_curve()) for r in fit_set}
        unc = uncertainty(final, ev.targets, noise, varying)
    return FitResult(
        method=method,
        params=params.with_values(best, unc.stderr),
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
        statistics=statistics,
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

    def at(self, values: Mapping[str, float]) -> Evaluation:
        """Evaluation (with the Jacobian) at physical parameter values."""
        return self.ev.evaluate(values, self.jac)


def levenberg_marquardt(
    evaluate: Callable[[dict[str, float]], Evaluation],
    parameters: Parameters,
    options: LMOptions | None = None,
    max_evaluations: int | None = None,
) -> tuple[Evaluation, LMResult]:
    """Minimise ``‖r‖²`` over ``parameters.varying`` from ``parameters.values``.

    Each step solves the damped Gauss–Newton problem in a box trust region
    (:func:`_bounded_step`: ``|Δθ_k|`` at most ``max_step`` for the base
    stiffnesses, ``extra_step`` for the others, halved after a failed solve);
    a step is accepted when it lowers ``‖r‖²``.

    Parameters
    ----------
    evaluate
        ``params -> Evaluation`` with the Jacobian of the varied parameters.
    parameters
        Start values, bounds and fit coordinates.
    options
        :class:`LMOptions` (defaults for the dense χ²).
    max_evaluations
        Budget of evaluations, the start included (default ``3 · max_iterations``).

    Returns
    -------
    (the evaluation at the last accepted point, :class:`LMResult`)
    """
    o = options or LMOptions()
    p0 = parameters.values
    ev, n_ev = evaluate(p0), 1
    if not ev.ok:
        raise FitError(_start_failure(ev, parameters))
    budget = max_evaluations or 3 * o.max_iterations
    lo, hi = parameters.internal_bounds()
    fixed = {k: v for k, v in p0.items() if k not in parameters.varying}
    lam, step_cap = 1e-3, 1.0
    caps = np.array(
        [o.max_step if n in BASE_PARAMETERS else o.extra_step for n in parameters.varying]
    )
    hist, its, msg, ok = [ev.objective], 0, "iteration limit reached", False
    while its < o.max_iterations:
        if n_ev >= budget:
            msg = "evaluation budget exhausted"
            break
        r = ev.vector()
        J = ev.matrix(parameters.varying) * parameters.chain_factors(ev.params)[None, :]
        theta = parameters.with_values(ev.params).to_internal()
        new = _bounded_step(r, J, theta, lo, hi, lam, step_cap * caps)
        gain = float(r @ r - np.sum((r + J @ (new - theta)) ** 2))
        if not gain > o.min_gain:
            ok, msg = True, f"predicted decrease {gain:.3g} below {o.min_gain:g}"
            break
        trial = evaluate({**parameters.from_internal(new), **fixed})
        n_ev += 1
        if trial.ok and trial.objective < ev.objective:
            dec = ev.objective - trial.objective
            ratio = dec / gain
            ev, its = trial, its + 1
            hist.append(ev.objective)
            lam = lam / 10 if ratio > 0.5 else (lam if ratio > 0.1 else lam * 4)
            step_cap = min(1.0, step_cap * 2)
            if dec < o.rtol * ev.objective:
                ok, msg = True, f"relative decrease {dec / ev.objective:.2g} below {o.rtol:g}"
                break
        else:
            lam *= 10
            if not trial.ok:
                step_cap /= 2
    return ev, LMResult(p0, n_ev, its, ok, msg, hist)


def _bounded_step(
    r: np.ndarray,
    J: np.ndarray,
    theta: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    lam: float,
    caps: np.ndarray,
) -> np.ndarray:
    """A damped Gauss–Newton step in a box trust region.

    Minimises ``‖r + J s‖² + λ sᵀ D s`` (``D = diag JᵀJ``, Marquardt scaling)
    subject to ``|s_k| ≤ caps_k`` and the bounds (bounded linear least squares,
    as scipy's dogbox method does), so a parameter that would like a huge step
    (e.g. a contact stiffness in the hard-contact regime) does not hold back
    the others.
    """
    jj = np.einsum("ij,ij->j", J, J)
    d = np.sqrt(np.maximum(jj, 1e-12 * max(float(np.max(jj)), 1e-300)))
    A = np.vstack([J, math.sqrt(lam) * np.diag(d)])
    b = np.concatenate([-r, np.zeros(theta.size)])
    low = np.minimum(np.maximum(lo - theta, -caps), 0.0)
    high = np.maximum(np.minimum(hi - theta, caps), 0.0)
    free = high - low > 0
    step = np.zeros_like(theta)
    if free.any():
        res = so.lsq_linear(A[:, free], b, bounds=(low[free], high[free]), method="bvls")
        step[free] = res.x
    return np.clip(theta + step, lo, hi)


def _start_failure(e: Evaluation, params: Parameters) -> str:
    msgs = "; ".join(f"{k}: {v}" for k, v in e.failed.items()) or "non-finite cost"
    return f"the model cannot be evaluated at the start {params.values}: {msgs}"
