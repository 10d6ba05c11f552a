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

from ..experiments import PAPER_PARAMS
from ..experiments.recordings import DataSet
from ..identification import Evaluator, fit
from ..identification.executors import Executor
from ..identification.parameters import Parameters
from ..modelspec import BASE_PARAMETERS, ModelSpec
from ..physics import CANDIDATES, ClampComplianceSpec, ContactSettings, candidate, start_parameters
from ..physics.spec_base import PhysicsSpec
from . import dense
from .contact_fit import FittedThicknessContactSpec
from .refit import RefitError, levenberg_marquardt
from .result import CandidateResult, ModelFit
from .screening import Screening
from .selection import compare, model_stats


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


def candidate_bounds(base: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """Bounds of the base stiffnesses in a candidate refit (see :data:`BASE_RANGE`)."""
    return {
        k: (min(v, PAPER_PARAMS[k]) / BASE_RANGE, max(v, PAPER_PARAMS[k]) * BASE_RANGE)
        for k, v in base.items()
        if k in BASE_PARAMETERS
    }


def candidate_specs(candidates: Sequence[str | ModelSpec] | None) -> list[ModelSpec]:
    """Candidate specs from names (default: all of :data:`~bipanto.physics.CANDIDATES`).

    ``"self_contact"`` becomes :class:`~.contact_fit.FittedThicknessContactSpec`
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
    opts: dict,
    *,
    baseline: bool = False,
    flag: bool = False,
    keep: dict | None = None,
    contact: ContactSettings | None = None,
    bounds: dict | None = None,
    short: int | None = None,
) -> tuple[ModelFit, dense.DenseEval]:
    """Fit ``spec`` and summarise it on the dense records.

    The baseline is fitted with :func:`~bipanto.identification.fit` (paper cost)
    and polished by a few Levenberg–Marquardt steps on the dense χ²; candidates
    are refitted on the dense χ² directly (:mod:`~.refit`, iterating on a path
    of half the steps, then evaluated on the full one); ``short`` limits the
    iterations (candidates the screening finds acting in the wrong direction).
    """
    t0 = time.perf_counter()
    summary: dict = {}
    if baseline:
        fr = fit(
            ds,
            opts["method"],
            dict(start),
            spec=spec,
            settings=opts["settings"],
            workers=opts["workers"],
            dask=opts["dask"],
            max_evaluations=opts["max_evaluations"],
            progress=opts["fit_progress"],
            bounds=bounds,
        )
        start = fr.params
        summary = {
            "params": dict(fr.params),
            "cost": fr.cost,
            "evaluations": fr.evaluations,
            "solves": fr.solves,
            "success": fr.success,
            "message": fr.message,
            "wall_s": fr.wall_s,
            "stderr": dict(fr.stderr),
            "method": fr.method,
        }
    params = Parameters.for_spec(spec, start, bounds=bounds)
    varied = params.varying

    def ev(p: Mapping[str, float], final: bool = False) -> dense.DenseEval:
        return dense.evaluate(
            ds,
            spec,
            p,
            sigma,
            executor,
            names=varied,
            steps=opts["steps"],
            flag=flag and final,
            contact=contact,
            keep=keep if final else None,
        )

    if baseline:
        de, lm = levenberg_marquardt(ev, params, max_iterations=opts["polish"])
        if flag or keep:
            de = ev(de.params, final=True)
    else:  # iterate on a coarser path, then evaluate on the full one
        coarse = {**opts, "steps": max(opts["steps"] // 2, 20)}

        def ev_coarse(p: Mapping[str, float]) -> dense.DenseEval:
            return dense.evaluate(ds, spec, p, sigma, executor, names=varied, steps=coarse["steps"])

        its = opts["iterations"] if short is None else short
        dc, lm = levenberg_marquardt(
            ev_coarse,
            params,
            max_iterations=its,
            max_evaluations=None if short is None else short + 1,
        )
        de = ev(dc.params, final=True)
        if not de.ok:
            raise RefitError(
                f"{spec.name}: the refitted model fails on the full path: "
                + "; ".join(f"{k}: {v}" for k, v in de.failures.items())
            )
    if baseline:
        summary["polish"] = lm.summary()
    else:
        summary = lm.summary()
    st = model_stats(de, params, opts["tail"])
    kev = Evaluator(ds, spec, opts["settings"], executor).evaluate(de.params)
    model = ModelFit(
        "baseline" if baseline else getattr(spec, "name", "?"),
        dict(de.params),
        list(varied),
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
    opts: dict,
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
        except RefitError:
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
