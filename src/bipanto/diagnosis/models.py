"""Fitting the models of a diagnosis: the baseline, and joint models extending it.

* :class:`DiagnosisOptions` — every setting of a diagnosis, validated;
* :func:`candidate_terms` — candidate names to the :class:`Term` s of the
  forward selection, :func:`joint_spec` — several terms as one model spec;
* :func:`fit_model` — a model fitted and summarised on the dense records
  (:class:`~.result.ModelFit`);
* :class:`Context` — what the refits share; :meth:`Context.extend` refits a
  joint model and tests it against the current one (failures are reported,
  never raised).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..experiments import PAPER_PARAMS
from ..experiments.recordings import DataSet
from ..identification.cost import DENSE_STEPS, CostSettings, DenseSettings
from ..identification.evaluator import Evaluator
from ..identification.executors import Executor
from ..identification.optimize import METHODS, FitError, LMOptions, fit
from ..identification.parameters import Parameters
from ..identification.stats import dense_statistics
from ..modelspec import BASE_PARAMETERS, BaseSpec, ModelSpec
from ..physics import (
    CANDIDATES,
    FORMS,
    ClampComplianceSpec,
    Combined,
    ContactSettings,
    PhysicsSpec,
    candidate,
)
from ..physics.contact_fit import FittedThicknessContactSpec
from ..physics.instrument import InstrumentSpec
from . import dense
from .result import CandidateResult, ModelFit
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
#: instrument candidates -> the instrument kind fitted per test (physics.instrument)
INSTRUMENT_CANDIDATES = {"slack": "u_slack", "force_offset": "f_offset"}
#: every candidate name the diagnosis knows (the default list)
CANDIDATE_NAMES = (*CANDIDATES, *INSTRUMENT_CANDIDATES)


@dataclass(frozen=True)
class DiagnosisOptions:
    """Every setting of a diagnosis (see :func:`~.pipeline.diagnose`), validated.

    Attributes
    ----------
    method
        Optimiser of the baseline fit on the paper cost.
    settings
        Paper-cost settings of the fits (default: 20 points, eq. 20).
    max_evaluations
        Evaluation budget of the baseline fit.
    fit_progress
        A tqdm bar over the baseline fit's evaluations.
    steps
        Path increments of the dense evaluations (refits iterate on half of them).
    polish
        Levenberg–Marquardt steps on the dense χ² after the baseline's paper-cost fit.
    tail
        Fraction of each experiment's largest displacements held out.
    iterations
        Levenberg–Marquardt steps of each refit (dense χ²).
    form_iterations
        Steps of the refit of each further law form (from the first form's optimum).
    alpha
        Family-wise level of the acceptance tests (Bonferroni over candidates).
    floor
        RMS/σ at which the forward selection stops (the noise floor; the
        first step always runs).
    refits
        Candidates refitted per forward step (the strongest by their screening score).
    max_terms
        Largest number of effects in the joint model.
    start
        Start of the baseline fit (default the paper's start 20, 10, 50).
    contact
        Touch rule for crossings and gaps of the state flags (default all
        pairs; its ``thickness`` is the near-contact gap, default 1 mm).
    figures
        Write PNG figures with the report (when writing to a directory).
    censor
        Compare models only before each record's first sudden event (a force
        drop or jump beyond noise, :func:`~.residuals.events`); the event is
        reported as unexplained.
    defects
        Search the final joint model's residual for print defects located to
        the cell (:func:`~.defects.find_defects`) and accept them beyond noise.
    freeform
        Fit a free-form law (:func:`~.defects.fit_freeform`) for the spring
        family a parametric law was accepted for (a check), or, when no model
        reaches the noise floor and the residual is smooth, for the family the
        law screening points to.
    """

    method: str = "least-squares"
    settings: CostSettings = field(default_factory=CostSettings)
    max_evaluations: int = MAX_EVALUATIONS
    fit_progress: bool = False
    steps: int = DENSE_STEPS
    polish: int = 6
    tail: float = 0.25
    iterations: int = 12
    form_iterations: int = 4
    alpha: float = 0.01
    floor: float = 1.2
    refits: int = 3
    max_terms: int = 3
    start: Mapping[str, float] | None = None
    contact: ContactSettings = field(default_factory=lambda: ContactSettings(thickness=1.0))
    figures: bool = True
    censor: bool = True
    defects: bool = True
    freeform: bool = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        for name in (
            "max_evaluations",
            "steps",
            "polish",
            "iterations",
            "form_iterations",
            "refits",
            "max_terms",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"DiagnosisOptions.{name} must be an integer >= 1, got {v!r}")
        for name in ("figures", "censor", "defects", "freeform", "fit_progress"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"DiagnosisOptions.{name} must be True or False")
        if not 0 <= self.tail < 1:
            raise ValueError(f"DiagnosisOptions.tail must lie in [0, 1), got {self.tail!r}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"DiagnosisOptions.alpha must lie in (0, 1), got {self.alpha!r}")
        if not self.floor > 0:
            raise ValueError(f"DiagnosisOptions.floor must be > 0, got {self.floor!r}")
        if not isinstance(self.settings, CostSettings):
            raise TypeError("DiagnosisOptions.settings must be a CostSettings")
        if not isinstance(self.contact, ContactSettings):
            raise TypeError("DiagnosisOptions.contact must be a ContactSettings")

    def to_dict(self) -> dict:
        """JSON-ready (the settings of a run, in ``diagnosis.json``)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["settings"] = self.settings.to_dict()
        d["contact_gap_mm"] = d.pop("contact").thickness
        d["start"] = dict(self.start) if self.start else None
        return d


@dataclass(frozen=True)
class Term:
    """One candidate of the forward selection.

    Attributes
    ----------
    name
        Candidate name.
    spec
        Its physics (``None`` for an instrument effect).
    kind
        Instrument kind (``"u_slack"``, ``"f_offset"``) or ``""``.
    forms
        Further law forms the data choose among (specs differing in ``form``).
    """

    name: str
    spec: ModelSpec | None = None
    kind: str = ""
    forms: tuple = ()

    @property
    def form(self) -> str:
        """The law form (``""`` for other candidates)."""
        return getattr(self.spec, "form", "")


def joint_spec(terms: Sequence[Term], experiments: Sequence[str]) -> ModelSpec:
    """The baseline with every term: physics combined, instruments per test."""
    parts = tuple(t.spec for t in terms if t.spec is not None)
    kinds = tuple(t.kind for t in terms if t.kind)
    if len(parts) > 1 and not all(isinstance(p, PhysicsSpec) for p in parts):
        raise ValueError("only physics specs (PhysicsSpec) can be combined into a joint model")
    phys = BaseSpec() if not parts else parts[0] if len(parts) == 1 else Combined(parts)
    return InstrumentSpec(phys, tuple(experiments), kinds) if kinds else phys


def candidate_bounds(base: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """Bounds of the base stiffnesses in a candidate refit (see :data:`BASE_RANGE`)."""
    return {
        k: (min(v, PAPER_PARAMS[k]) / BASE_RANGE, max(v, PAPER_PARAMS[k]) * BASE_RANGE)
        for k, v in base.items()
        if k in BASE_PARAMETERS
    }


def candidate_terms(candidates: Sequence[str | ModelSpec] | None) -> list[Term]:
    """Candidates from names (default :data:`CANDIDATE_NAMES`) or spec objects.

    ``"self_contact"`` fits its contact distance
    (:class:`~bipanto.physics.contact_fit.FittedThicknessContactSpec`); the law
    candidates try every form of :data:`~bipanto.physics.laws.FORMS`; ``"slack"``
    and ``"force_offset"`` are one instrument value per test; spec objects are
    used as given.
    """
    out: list[Term] = []
    for c in CANDIDATE_NAMES if candidates is None else list(candidates):
        if not isinstance(c, str):
            out.append(Term(getattr(c, "name", type(c).__name__), c))
        elif c in INSTRUMENT_CANDIDATES:
            out.append(Term(c, None, INSTRUMENT_CANDIDATES[c]))
        elif c not in CANDIDATES:
            raise KeyError(f"unknown candidate {c!r}; known: {', '.join(CANDIDATE_NAMES)}")
        else:
            spec = DEFAULT_SPECS[c]() if c in DEFAULT_SPECS else candidate(c)
            forms = (
                tuple(replace(spec, form=f) for f in FORMS if f != spec.form)
                if (hasattr(spec, "form"))
                else ()
            )
            out.append(Term(c, spec, "", forms))
    names = [t.name for t in out]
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
    physics: str | list[str] | None = None,
    fixed: Sequence[str] = (),
) -> tuple[ModelFit, dense.DenseEval]:
    """Fit ``spec`` and summarise it on the dense records.

    The baseline is fitted with :func:`~bipanto.identification.fit` on the
    paper cost and polished by a few Levenberg–Marquardt steps on the dense
    χ²; candidates are refitted on the dense χ² directly (``identification.fit``
    with ``method="levenberg-marquardt"``, iterating on a path of half the
    steps, then evaluated on the full one); ``short`` limits the iterations
    (candidates the screening finds acting in the wrong direction); ``fixed``
    parameters keep their start values.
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
    names = spec.parameters
    params = Parameters.for_spec(
        spec,
        {k: v for k, v in start.items() if k in names},
        fixed=tuple(fixed),
        bounds={k: v for k, v in (bounds or {}).items() if k in names},
    )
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
        ds,
        spec,
        lm.values,
        sigma,
        executor,
        names=params.varying,
        steps=opts.steps,
        flag=flag,
        contact=contact,
        keep=keep,
    )
    if not baseline and not de.ok:
        raise FitError(
            f"{spec.name}: the refitted model fails on the full path: "
            + "; ".join(f"{k}: {v}" for k, v in de.failures.items())
        )
    st = dense_statistics(de.evaluation, params, opts.tail)
    kev = Evaluator(ds, spec, opts.settings, executor).evaluate(de.params)
    model = ModelFit(
        physics or ("baseline" if baseline else [getattr(spec, "name", "?")]),
        dict(de.params),
        list(params.varying),
        kev.cost,
        dict(kev.costs),
        st,
        summary,
        time.perf_counter() - t0,
    )
    return model, de


def form_start(spec: ModelSpec, coefficient: str, c: float) -> float | None:
    """Start of a law form's coefficient from another form's fitted ``c`` (same
    secant stiffness at ``s0`` to leading order; ``None`` when the form cannot follow)."""
    form = getattr(spec, "form", "")
    v = {"cubic": c, "quadratic": c, "saturating": 2 * c}.get(form)
    if form == "exponential":  # k sinh(a s)/a = k s (1 + a² s²/6 + ...): hardening only
        v = math.sqrt(6 * c) if c > 0 else None
    if v is None:
        return None
    _, lo, hi = spec.extra_defaults[coefficient]
    return float(np.clip(v, lo + 1e-3 * (hi - lo), hi - 1e-3 * (hi - lo)))


@dataclass
class Context:
    """What every refit of one diagnosis shares.

    Attributes
    ----------
    ds, sigma, executor, opts
        Data set, noise σ per experiment (N), where solves run, the options.
    bounds
        Base-stiffness bounds of every refit (:func:`candidate_bounds`).
    m
        Number of candidates (the Bonferroni divisor of every test).
    """

    ds: DataSet
    sigma: Mapping[str, float]
    executor: Executor
    opts: DiagnosisOptions
    bounds: dict[str, tuple[float, float]]
    m: int

    def spec(self, terms: Sequence[Term]) -> ModelSpec:
        """:func:`joint_spec` of ``terms`` on this data set."""
        return joint_spec(terms, self.ds.names)

    def extend(
        self,
        current: ModelFit,
        terms: Sequence[Term],
        start: Mapping[str, float],
        short: int | None = None,
        iterations: int | None = None,
    ) -> tuple[CandidateResult, dense.DenseEval | None]:
        """The joint model of ``terms`` refitted from ``start`` and tested against
        ``current`` at level ``alpha/m``; any failure is reported, not raised."""
        t0, names = time.perf_counter(), [t.name for t in terms]
        opts = self.opts if iterations is None else replace(self.opts, iterations=iterations)
        try:
            model, de = fit_model(
                self.ds,
                self.spec(terms),
                start,
                self.sigma,
                self.executor,
                opts,
                bounds=self.bounds,
                short=short,
                physics=names,
            )
            new = [p for p in model.varied if p not in current.varied]
            comp = compare(current.stats, model.stats, model.params, new, opts.alpha, self.m)
            res = CandidateResult(
                names[-1] if names else "baseline",
                True,
                "",
                model,
                comp,
                comp.accepted,
                model.stats.bic,
                time.perf_counter() - t0,
            )
            return res, de
        except Exception as err:
            res = CandidateResult(
                names[-1] if names else "baseline",
                False,
                f"{type(err).__name__}: {err}",
                wall_s=time.perf_counter() - t0,
            )
            return res, None
