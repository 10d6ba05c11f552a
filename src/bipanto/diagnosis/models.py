"""Fitting the models of a diagnosis: the baseline, and each candidate from it.

* :func:`candidate_specs` — candidate names to the specs the diagnosis fits;
* :func:`fit_model` — a model fitted and summarised on the dense records
  (:class:`~.result.ModelFit`);
* :func:`refit_candidate` — one candidate from the baseline fit and its tests
  against the baseline; failures are reported, never raised.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from ..experiments import PAPER_PARAMS
from ..experiments.recordings import DataSet
from ..identification.cost import DENSE_STEPS, CostSettings, DenseSettings
from ..identification.evaluator import Evaluator
from ..identification.executors import Executor
from ..identification.optimize import METHODS, FitError, LMOptions, fit
from ..identification.parameters import Parameters
from ..identification.stats import dense_statistics
from ..modelspec import BASE_PARAMETERS, ModelSpec
from ..physics import CANDIDATES, ClampComplianceSpec, ContactSettings, candidate, start_parameters
from ..physics.contact_fit import FittedThicknessContactSpec
from ..physics.spec_base import PhysicsSpec
from . import dense
from .result import CandidateResult, ModelFit, Screening
from .selection import compare


class DiagnosisError(RuntimeError):
    """The diagnosis cannot proceed (e.g. the baseline itself cannot be fitted)."""


#: candidate specs the diagnosis fits by default (other names: their registry default)
DEFAULT_SPECS: dict[str, Callable[[], ModelSpec]] = {
    "self_contact": FittedThicknessContactSpec,
    # a clamp softer than 1 N/mm would let a 50 N test slip by the whole stroke
    # and one stiffer than 1e4 N/mm moves a 50 N test by 5 µm: the null, for all purposes
    "clamp_compliance": lambda: ClampComplianceSpec(k_clamp=(50.0, 1.0, 1e4)),
}
#: candidate refits keep each base stiffness within this factor of the baseline fit
#: or of the paper's identified value, whichever range is wider (a baseline fit that
#: compensates missing physics can be off by an order of magnitude; beyond the
#: range a candidate trades physics for absurd stiffnesses, e.g. rigid bars behind
#: a soft clamp, and the solver slows down by orders of magnitude)
BASE_RANGE = 5.0
#: default evaluation budget of the baseline fit
MAX_EVALUATIONS = 25
#: refit steps of a candidate the screening finds acting in the wrong direction
SHORT_REFIT = 2


@dataclass(frozen=True)
class DiagnosisOptions:
    """How the diagnosis fits its models (see :func:`~.pipeline.diagnose`).

    Attributes
    ----------
    method
        Optimiser of the baseline fit on the paper cost.
    settings
        Paper-cost settings of the fits.
    max_evaluations
        Evaluation budget of the baseline fit.
    fit_progress
        A tqdm bar over the baseline fit's evaluations.
    steps
        Path increments of the dense evaluations.
    polish
        Levenberg–Marquardt steps on the dense χ² after the baseline's paper-cost fit.
    tail
        Fraction of each experiment's largest displacements held out.
    iterations
        Levenberg–Marquardt steps of each candidate refit (dense χ²).
    """

    method: str = "least-squares"
    settings: CostSettings = field(default_factory=CostSettings)
    max_evaluations: int = MAX_EVALUATIONS
    fit_progress: bool = False
    steps: int = DENSE_STEPS
    polish: int = 6
    tail: float = 0.25
    iterations: int = 12

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        for name in ("max_evaluations", "steps", "polish", "iterations"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not 0 <= self.tail < 1:
            raise ValueError(f"tail must lie in [0, 1), got {self.tail!r}")


def candidate_bounds(base: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """Bounds of the base stiffnesses in a candidate refit (see :data:`BASE_RANGE`)."""
    return {
        k: (min(v, PAPER_PARAMS[k]) / BASE_RANGE, max(v, PAPER_PARAMS[k]) * BASE_RANGE)
        for k, v in base.items()
        if k in BASE_PARAMETERS
    }


def candidate_specs(candidates: Sequence[str | ModelSpec] | None) -> list[ModelSpec]:
    """Candidate specs from names (default: all of :data:`~bipanto.physics.CANDIDATES`).

    ``"self_contact"`` becomes :class:`~bipanto.physics.contact_fit.FittedThicknessContactSpec`
    (contact distance fitted); other names their default spec; spec objects
    are used as given.
    """
    out: list[ModelSpec] = []
    for c in list(CANDIDATES) if candidates is None else list(candidates):
        if isinstance(c, str):
            if c not in CANDIDATES:
                raise KeyError(f"unknown candidate {c!r}; known: {', '.join(CANDIDATES)}")
            out.append(DEFAULT_SPECS[c]() if c in DEFAULT_SPECS else candidate(c))
        else:
            out.append(c)
    names = [getattr(s, "name", "?") for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"candidate(s) given twice: {', '.join(dup)}")
    return out


def fit_model(
    ds: DataSet,
    spec: ModelSpec,
    start: Mapping[str, float],
    sigma: Mapping[str, float],
    executor: Executor,
    opts: DiagnosisOptions,
    *,
    baseline: bool = False,
    flag: bool = False,
    keep: dict | None = None,
    contact: ContactSettings | None = None,
    bounds: dict | None = None,
    short: int | None = None,
) -> tuple[ModelFit, dense.DenseEval]:
    """Fit ``spec`` and summarise it on the dense records.

    The baseline is fitted with :func:`~bipanto.identification.fit` on the
    paper cost and polished by a few Levenberg–Marquardt steps on the dense
    χ²; candidates are refitted on the dense χ² directly (``identification.fit``
    with ``method="levenberg-marquardt"``, iterating on a path of half the
    steps, then evaluated on the full one); ``short`` limits the iterations
    (candidates the screening finds acting in the wrong direction).
    """
    t0 = time.perf_counter()
    summary: dict = {}
    if baseline:
        fr = fit(
            ds,
            opts.method,
            Parameters.for_spec(spec, start, bounds=bounds),
            spec=spec,
            settings=opts.settings,
            executor=executor,
            max_evaluations=opts.max_evaluations,
            progress=opts.fit_progress,
        )
        start = fr.values
        summary = {"params": fr.values} | {
            k: getattr(fr, k)
            for k in ("cost", "evaluations", "solves", "success", "message", "wall_s")
        }
        summary.update(stderr=dict(fr.stderr), method=fr.method)
    params = Parameters.for_spec(spec, start, bounds=bounds)
    steps = opts.steps if baseline else max(opts.steps // 2, 20)  # candidates: coarser path
    its = opts.polish if baseline else (opts.iterations if short is None else short)
    lm = fit(
        ds,
        "levenberg-marquardt",
        params,
        spec=spec,
        settings=DenseSettings(sigma, steps),
        lm=LMOptions(max_iterations=its),
        executor=executor,
        max_evaluations=None if short is None else short + 1,
    )
    lm_summary = {
        "method": "levenberg-marquardt (dense records)",
        "start": params.values,
        "evaluations": lm.evaluations,
        "success": lm.success,
        "message": lm.message,
        "chi2_evaluations": [h["cost"] for h in lm.history],
        "wall_s": lm.wall_s,
    }
    if baseline:
        summary["polish"] = lm_summary
    else:
        summary = lm_summary
    de = dense.evaluate(
        ds, spec, lm.values, sigma, executor, names=params.varying, steps=opts.steps,
        flag=flag, contact=contact, keep=keep,
    )  # fmt: skip
    if not baseline and not de.ok:
        raise FitError(
            f"{spec.name}: the refitted model fails on the full path: "
            + "; ".join(f"{k}: {v}" for k, v in de.failures.items())
        )
    st = dense_statistics(de.evaluation, params, opts.tail)
    kev = Evaluator(ds, spec, opts.settings, executor).evaluate(de.params)
    model = ModelFit(
        "baseline" if baseline else getattr(spec, "name", "?"),
        dict(de.params),
        list(params.varying),
        kev.cost,
        dict(kev.costs),
        st,
        summary,
        time.perf_counter() - t0,
    )
    return model, de


def refit_candidate(
    ds: DataSet,
    spec: ModelSpec,
    scr: Screening,
    base: ModelFit,
    sigma: Mapping[str, float],
    executor: Executor,
    opts: DiagnosisOptions,
    alpha: float,
    m: int,
) -> tuple[CandidateResult, dense.DenseEval | None]:
    """One candidate refit and its dense evaluation; any failure is reported, not raised."""
    t0 = time.perf_counter()
    name = getattr(spec, "name", type(spec).__name__)
    try:
        bp = {k: base.params[k] for k in BASE_PARAMETERS}
        default = (
            start_parameters(spec, bp)
            if isinstance(spec, PhysicsSpec)
            else {**bp, **{k: v[0] for k, v in spec.extra_defaults.items()}}
        )
        start = dict(scr.start) if scr.start and not scr.failure else default
        bounds = candidate_bounds(bp)
        short = SHORT_REFIT if not scr.failure and not scr.direction_ok else None
        try:
            model, de = fit_model(
                ds, spec, start, sigma, executor, opts, bounds=bounds, short=short
            )
        except FitError:
            if start == default:
                raise
            model, de = fit_model(
                ds, spec, default, sigma, executor, opts, bounds=bounds, short=short
            )
            model.fit["note"] = "the screening start failed; refitted from the default start"
        if short is not None:
            model.fit["note"] = (
                f"screening: the residual asks for the opposite direction; "
                f"short refit ({short} steps)"
            )
        extras = [p for p in model.varied if p not in BASE_PARAMETERS]
        comp = compare(base.stats, model.stats, model.params, extras, alpha, m)
        return CandidateResult(
            name, True, "", model, comp, comp.accepted, model.stats.bic, time.perf_counter() - t0
        ), de
    except Exception as err:
        return CandidateResult(
            name, False, f"{type(err).__name__}: {err}", wall_s=time.perf_counter() - t0
        ), None
