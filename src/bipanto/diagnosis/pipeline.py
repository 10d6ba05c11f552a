"""When simulation and recordings differ: locate, name the missing physics, refit, compare.

:func:`diagnose` runs, on a data set:

a. the **baseline fit** (the paper's model, :class:`~bipanto.modelspec.BaseSpec`);
b. **locate**: every recorded sample against the simulated curve
   (:mod:`~.dense`), the noise σ from the record itself, :func:`~.residuals.locate`
   per experiment, node-wise position residuals where ``shapes.csv`` exists,
   and :func:`~.states.flag_states` on the baseline path;
c. **forward selection** of a joint model: at the current model (first the
   baseline) every remaining candidate is **screened** by its force signature
   (:mod:`~.screening`), the strongest few are **refitted** jointly with the
   current effects from the current optimum (law candidates in every form of
   :data:`~bipanto.physics.laws.FORMS`, the data choose by χ²; a failing
   candidate is reported with its reason), and the best by BIC is added when
   **accepted** beyond noise (:mod:`~.selection`: F test at ``α/m`` with ``m``
   the number of candidates, Wald z of its parameter, better hold-out);
   earlier members are re-tested once a later one is in and dropped when no
   longer needed; until RMS/σ reaches the noise floor or nothing more helps;
d. **local defects** on the final joint model (:mod:`~.defects`): per specimen and
   cell a stiffness factor of bars, pins or bending, searched by their
   sensitivities, refitted with the shared base stiffnesses and every effect of
   the model, accepted beyond noise on forces and DIC positions
   (``local_defect`` in the verdict);
e. a **free-form law** (:func:`~.defects.fit_freeform`) beside every accepted
   parametric law as a check, or for the family the law screening points to
   when no model reaches the noise floor and the residual is smooth;
f. **unexplained**: residual still systematic under the final model, and
   sudden force drops or jumps, located (:func:`~.residuals.find_unexplained`).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..experiments import PAPER_START
from ..experiments.recordings import DataSet, load_dataset
from ..identification.executors import make_executor
from ..identification.optimize import LMOptions, fit
from ..identification.parameters import Parameters
from ..identification.stats import estimate_noise
from ..modelspec import BASE_PARAMETERS, BaseSpec, ModelSpec
from ..physics.freeform import parametric_stiffness
from ..physics.instrument import instrument_name
from ..physics.spring_laws import SPRING_SETS
from . import dense
from .defects import (
    DefectSearch,
    FieldSettings,
    find_defects,
    fit_freeform,
    fitted_slack,
    shape_warnings,
    with_factors,
)
from .models import (
    BASE_RANGE,
    SHORT_REFIT,
    Context,
    DiagnosisError,
    DiagnosisOptions,
    Term,
    candidate_bounds,
    candidate_terms,
    fit_model,
    form_start,
    joint_spec,
)
from .positions import position_residuals
from .residuals import censor, find_unexplained, locate
from .result import Diagnosis, Mismatch, Screening, StateRecord
from .screening import SCREEN_STEPS, screen
from .selection import compare
from .summary import conclusion

__all__ = ["DiagnosisError", "DiagnosisOptions", "candidate_terms", "diagnose"]

#: candidates whose screening score is below this fraction of the step's best are
#: not refitted (to first order they explain less than that of the residual)
RELATIVE_SCORE = 0.05
#: a law's further forms are fitted when its first form's χ² is within this factor
#: of the best refit of the step so far (otherwise it is no contender in any form)
FORM_RANGE = 2.0
#: law candidate -> the spring family of its free-form law
LAW_SPRINGS = {
    "nonlinear_extension": "bars",
    "nonlinear_rotation": "pins",
    "nonlinear_bending": "bending",
}
#: spline intervals the free-form law chooses among by cross-validation (each is a refit)
FREEFORM_INTERVALS = (1, 2)


class _Stages:
    """Wall time per stage and progress reports."""

    def __init__(self, progress: bool | Callable[[str], None], total: int) -> None:
        self.times: dict[str, float] = {}
        self.callback = progress if callable(progress) else None
        self.bar = None
        if progress is True:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc="diagnose", unit="stage", leave=False)
        self._name, self._t = "", 0.0

    def start(self, name: str) -> None:
        self._name, self._t = name, time.perf_counter()
        if self.callback:
            self.callback(f"{name} ...")
        if self.bar is not None:
            self.bar.set_postfix_str(name)

    def stop(self, note: str = "") -> None:
        dt = time.perf_counter() - self._t
        self.times[self._name] = self.times.get(self._name, 0.0) + dt
        if self.callback:
            self.callback(f"{self._name}: {dt:.1f} s{'; ' + note if note else ''}")
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _locate(
    ds: DataSet, base: dense.DenseEval, alpha: float
) -> tuple[list[Mismatch], list[Mismatch]]:
    """Force mismatches per experiment and position mismatches where shapes exist."""
    found, pos = [], []
    for r in ds:
        e = base.experiments[r.name]
        found += locate(r.name, e.u, e.residual, e.sigma, alpha=alpha)
        if r.shapes is not None and e.positions is not None and e.positions.shape[0]:
            net = r.experiment().network
            su = np.unique(r.shapes.displacement[r.shapes.displacement > 0])
            idx = np.clip(np.searchsorted(e.path, su - 1e-9), 0, e.path.size - 1)
            kept = np.unique(idx)
            meas = np.full((su.size, net.n_nodes, 2), np.nan)
            origin = net.X[net.vertex(0, 0)]
            nodes = r.shapes.nodes(net)
            for k, u in enumerate(su):
                m = r.shapes.displacement == u
                meas[k, nodes[m]] = r.shapes.xy[m] + origin
            sim = e.positions[np.searchsorted(kept, idx)]
            pos.append(position_residuals(net, meas, sim, su, r.name).record)
    return found, pos


def _screen_all(ctx, cur, cur_dense, members, terms, mismatches):
    """Screening of every remaining term at the current model."""
    params = Parameters.for_spec(ctx.spec(members), cur.params)
    out = {}
    for t in terms:
        try:
            out[t.name] = screen(
                ctx.ds,
                cur_dense,
                params,
                ctx.spec([*members, t]),
                mismatches,
                ctx.executor,
                ctx.sigma,
                min(SCREEN_STEPS, ctx.opts.steps),
                t.name,
            )
        except Exception as err:  # screening is advisory: the refit still runs
            fail = f"{type(err).__name__}: {err}"
            out[t.name] = Screening(t.name, "", math.nan, math.nan, math.nan, failure=fail)
    return out


def _refit(ctx, cur, members, t, scr, best=math.inf):
    """``cur`` extended by ``t``; a law is refitted in every form, the data choose by χ²,
    when its first form comes within :data:`FORM_RANGE` of the step's ``best`` χ²."""
    start = {**cur.params, **(scr.start if not scr.failure else {})}
    short = SHORT_REFIT if not scr.failure and not scr.direction_ok else None
    res, de = ctx.extend(cur, [*members, t], start, short)
    if res.ok and short is not None:
        res.model.fit["note"] = (
            f"screening: the residual asks for the opposite direction; short refit ({short} steps)"
        )
    res.form, chosen = t.form, t
    if not (t.forms and res.ok and res.model.stats.chi2 <= FORM_RANGE * best):
        return res, de, chosen
    (coef,) = t.spec.extra_defaults
    tried = {t.form: res.model.stats.chi2}
    for alt in t.forms:
        c0 = form_start(alt, coef, res.model.params[coef])
        if c0 is None:
            continue
        at = Term(t.name, alt, "", t.forms)
        r2, d2 = ctx.extend(
            cur, [*members, at], {**res.model.params, coef: c0}, iterations=ctx.opts.form_iterations
        )
        if r2.ok:
            tried[alt.form] = r2.model.stats.chi2
            if r2.model.stats.chi2 < res.model.stats.chi2:
                (res, de, chosen), res.form = (r2, d2, at), alt.form
    res.model.fit["forms"] = tried
    return res, de, chosen


def _forward(ctx, terms, base, base_dense, mismatches, stages):
    """Forward selection of a joint model (see :func:`diagnose`)."""
    opts = ctx.opts
    members: list[Term] = []
    cur, cur_dense = base, base_dense
    records, screenings, steps = [], [], [_step(0, "", base, base)]
    remaining = list(terms)
    # step 1 always runs (a baseline near the floor can still miss an effect beyond
    # noise); later steps only while the joint fit is above the noise floor
    while (
        remaining
        and len(members) < opts.max_terms
        and (not members or cur.stats.rms_ratio > opts.floor)
    ):
        k = len(members) + 1
        stages.start(f"step {k}: screening")
        scr = _screen_all(ctx, cur, cur_dense, members, remaining, mismatches)
        for v in scr.values():
            v.step = k
        screenings += scr.values()
        stages.stop(", ".join(f"{n} S = {v.statistic:.3g}" for n, v in scr.items()))
        ok = sorted(
            (t for t in remaining if math.isfinite(scr[t.name].statistic)),
            key=lambda t: -scr[t.name].statistic,
        )
        # the strongest few, and any whose score explains at least RELATIVE_SCORE of
        # the best's to first order; failed screenings are refitted all the same
        top = scr[ok[0].name].statistic if ok else 0.0
        # (a score not significant even at α explains nothing beyond noise to first order)
        tried = [
            t
            for t in ok[: opts.refits]
            if scr[t.name].statistic >= RELATIVE_SCORE * top and scr[t.name].p_value < opts.alpha
        ]
        results = []
        for t in tried + [t for t in remaining if t not in ok]:
            if any(r.accepted and r.model.stats.rms_ratio <= opts.floor for r, _, _ in results):
                break  # a stronger candidate already reaches the noise floor
            stages.start(f"step {k}: refit {t.name}")
            best = min((r.model.stats.chi2 for r, _, _ in results if r.ok), default=math.inf)
            r, de, chosen = _refit(ctx, cur, members, t, scr[t.name], best)
            r.step = k
            results.append((r, de, chosen))
            stages.stop(
                f"RMS/σ = {r.model.stats.rms_ratio:.3g}, accepted = {r.accepted}"
                if r.ok
                else f"FAILED: {r.failure}"
            )
        records += [r for r, _, _ in results]
        acc = [x for x in results if x[0].accepted]
        if not acc:
            break
        best, cur_dense, chosen = min(acc, key=lambda x: x[0].criterion)
        best.needed = True
        prev, cur = cur, best.model
        members.append(chosen)
        remaining = [t for t in remaining if t.name != chosen.name]
        steps.append(_step(k, chosen.name, cur, prev, best))
        # an earlier member may be redundant once a later one is in: drop it unless
        # removing it makes the joint fit worse beyond noise
        for old in list(members[:-1]) if len(members) > 1 else []:
            rest = [x for x in members if x is not old]
            stages.start(f"step {k}: re-test {old.name}")
            r, de = ctx.extend(cur, rest, cur.params, iterations=opts.form_iterations)
            gone = [p for p in cur.varied if p not in r.model.varied] if r.ok else []
            drop = (
                r.ok
                and not compare(
                    r.model.stats, cur.stats, cur.params, gone, opts.alpha, ctx.m
                ).accepted
            )
            stages.stop(f"dropped: {drop}")
            if drop:
                members, cur, cur_dense = rest, r.model, de
                steps.append(_step(k, f"-{old.name}", cur, steps[-1]["model"]))
                for c in records:
                    if c.physics == old.name:
                        c.needed, c.note = False, f"dropped once {chosen.name} was in"
    return members, cur, cur_dense, records, screenings, steps


def _step(k, added, model, prev, res=None) -> dict:
    """One forward step in the record (the model is dropped before saving)."""
    st = model.stats
    return {
        "step": k,
        "added": added,
        "physics": model.physics,
        "cost": model.cost,
        "chi2": st.chi2,
        "rms_ratio": st.rms_ratio,
        "bic": st.bic,
        "delta_chi2": prev.stats.chi2 - st.chi2,
        "f_statistic": res.comparison.f_statistic if res else math.nan,
        "form": res.form if res else "",
        "model": model,
    }


def diagnose(
    dataset: DataSet | str | Path,
    options: DiagnosisOptions | None = None,
    *,
    candidates: Sequence[str | ModelSpec] | None = None,
    out: str | Path | None = None,
    progress: bool | Callable[[str], None] = False,
    workers: int = 1,
    dask: str | None = None,
) -> Diagnosis:
    """Diagnose what the baseline model misses in a data set (see module docstring).

    Parameters
    ----------
    dataset
        Recordings, or a data set directory.
    options
        Every setting of the fits and tests (:class:`~.models.DiagnosisOptions`).
    candidates
        Candidate names (default all of :data:`~.models.CANDIDATE_NAMES`) or
        :class:`~bipanto.modelspec.ModelSpec` objects.
    out
        Directory for ``diagnosis.json`` (every fit's parameters, statistics and
        optimiser summary), ``report.md`` and the PNG figures.
    progress
        ``True``: a tqdm bar over stages; a callable receives one line per stage.
    workers, dask
        Worker processes or a Dask scheduler for the solves.

    Returns
    -------
    Diagnosis
    """
    t0 = time.perf_counter()
    ds = dataset if isinstance(dataset, DataSet) else load_dataset(dataset)
    opts = options or DiagnosisOptions()
    if not isinstance(opts, DiagnosisOptions):
        raise TypeError(f"options must be a DiagnosisOptions, got {type(opts).__name__}")
    from .cyclic import CYCLIC_CANDIDATES, MONOTONE_NOTE, diagnose_cyclic

    if any(r.cyclic for r in ds):  # loading–unloading records: paths with memory; their
        # branches add up to ~4 u_max of travel, so half the increments per u_max
        return diagnose_cyclic(ds, candidates=candidates, workers=workers, dask=dask, out=out,
                               progress=progress, alpha=opts.alpha,
                               n_points=max(opts.steps // 2, 20), iterations=opts.iterations,
                               figures=opts.figures)  # fmt: skip
    if any(getattr(c, "name", c) in CYCLIC_CANDIDATES for c in candidates or ()):
        raise DiagnosisError(MONOTONE_NOTE)
    opts = replace(opts, fit_progress=opts.fit_progress or progress is True)
    terms = candidate_terms(candidates)
    stages = _Stages(progress, 4 + 4 * len(terms))
    executor = make_executor(workers, dask)
    try:
        sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
        bad = [n for n, s in sigma.items() if not (s > 0)]
        if bad:
            raise DiagnosisError(
                f"cannot estimate the noise of {', '.join(bad)} (fewer than 8 samples or "
                "no scatter): the dense χ² needs it"
            )
        stages.start("baseline fit")
        keep = {
            r.name: r.shapes.displacement[r.shapes.displacement > 0]
            for r in ds
            if r.shapes is not None
        }
        try:
            base, base_dense = fit_model(
                ds,
                BaseSpec(),
                dict(opts.start or PAPER_START),
                sigma,
                executor,
                opts,
                baseline=True,
                flag=True,
                keep=keep,
                contact=opts.contact,
            )
        except Exception as err:
            raise DiagnosisError(f"the baseline model cannot be fitted: {err}") from err
        stages.stop(f"K = {base.cost:.4g}, RMS/σ = {base.stats.rms_ratio:.3g}")
        stages.start("locate")
        mismatches, positions = _locate(ds, base_dense, opts.alpha)
        states = [
            StateRecord(f.experiment, f.kind, f.from_mm, f.to_mm, f.signal, f.value, f.threshold)
            for e in base_dense.experiments.values()
            for f in e.flags
        ]
        stages.stop(f"{len(mismatches)} mismatch findings")
        events: list[dict] = []
        while True:
            ctx = Context(ds, sigma, executor, opts, candidate_bounds(base.params), len(terms))
            members, improved, imp_dense, records, screening, steps = _forward(
                ctx, terms, base, base_dense, mismatches, stages
            )
            # a sudden event that the best smooth model leaves: compare the models
            # again, before it (once; the event is reported as unexplained)
            cut, events = (
                censor(ds, imp_dense, opts.alpha) if opts.censor and not events else (ds, events)
            )
            if cut is ds:
                break
            stages.start("baseline fit before the sudden events")
            ds = cut
            sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
            base, base_dense = fit_model(
                ds,
                BaseSpec(),
                base.params,
                sigma,
                executor,
                replace(opts, max_evaluations=opts.polish),
                baseline=True,
                keep=keep,
                contact=opts.contact,
            )
            stages.stop(f"RMS/σ = {base.stats.rms_ratio:.3g}")
        if not members:
            improved = replace(base, physics=[])
        verdict = [t.name for t in members]
        notes = [w for r in ds for w in shape_warnings(r)]
        search, specs = None, [joint_spec(members, ds.names)] if members else []
        if opts.defects:
            search, found, dropped = _local_defects(ctx, members, improved, steps, stages)
            notes += [w for w in search.warnings if w not in notes]
            if dropped is not None:  # a law accepted on the forces, a defect on the positions
                law, prev, note = dropped
                members = [t for t in members if t is not law]
                verdict = [t.name for t in members]
                steps.append(_step(steps[-1]["step"], f"-{law.name}", prev, improved))
                improved = prev
                for c in records:
                    if c.physics == law.name:
                        c.needed, c.note = False, note
            if found is not None:
                steps.append(_step(steps[-1]["step"] + 1, "local_defect", found[0], improved))
                improved, imp_dense, dspec = found
                specs = [dspec]
                verdict.append("local_defect")
        smooth = not events and "local_defect" not in verdict
        laws = []
        if opts.freeform:
            laws = _free_forms(ctx, members, improved, screening, smooth, stages)
        unexplained = events + find_unexplained(imp_dense, opts.alpha, positions, floor=opts.floor)
        partial = verdict if unexplained else []
        ranked = sorted(records, key=lambda c: (c.step, not c.ok, not c.accepted, c.criterion))
        first = [("baseline", base.stats.bic)] + [
            (c.physics, c.criterion) for c in ranked if c.step == 1
        ]
        ranking = [n for n, _ in sorted(first, key=lambda x: x[1])]
        diag = Diagnosis(
            str(ds.path or ""),
            ds.names,
            sigma,
            base,
            mismatches,
            positions,
            states,
            screening,
            ranked,
            ranking,
            verdict,
            improved,
            "",
            opts.alpha,
            {
                **opts.to_dict(),
                "workers": workers,
                "base_range": BASE_RANGE,
                "candidates": [t.name for t in terms],
            },
            dict(stages.times),
            time.perf_counter() - t0,
            _curves(base_dense, imp_dense),
            [{k: v for k, v in st.items() if k != "model"} for st in steps],
            _instrument(improved.params, ds.names),
            unexplained,
            {t.name: t.form for t in members if t.form},
            partial,
            _defect_records(search, ds),
            laws,
            notes,
            _search_record(search),
        )
        diag.conclusion = conclusion(diag)
        if out is not None:
            stages.start("report")
            from .report import write_outputs

            write_outputs(diag, Path(out), ds, specs, figures=opts.figures, search=search)
            stages.stop()
    finally:
        executor.close()
        stages.close()
    diag.stages = stages.times
    diag.wall_s = time.perf_counter() - t0
    if out is not None:
        diag.save(Path(out) / "diagnosis.json")
    return diag


def _local_defects(ctx, members, improved, steps, stages):
    """Print defects on the final joint model: ``(search, (model, dense, spec) or None)``.

    :func:`~.defects.find_defects` searches the residual the model leaves, refits the
    flagged cells with the shared base stiffnesses and every effect of the model, and
    tests them on forces and DIC positions (never by BIC against the dense-χ²
    candidates: another residual), Bonferroni over candidates × cells × families.
    """
    search, dropped = _search(ctx, members, improved.params, stages), None
    if search.accepted:
        alt = _law_given_defects(ctx, members, steps, stages, search)
    else:
        alt = _instead_of_law(ctx, members, improved, steps, stages)
    if alt is not None:
        members, search, dropped = alt
    if not search.accepted:
        return search, None, None
    spec = ctx.spec(members)
    fit, names = search.refit, [t.name for t in members]
    dspec = with_factors(spec, factors := [n for n in fit.varied if n not in spec.parameters])
    summary = {
        "method": "levenberg-marquardt (forces and DIC positions)",
        **{k: getattr(fit, k) for k in ("evaluations", "success", "message", "wall_s")},
        "field_rms_ratio": fit.statistics.rms_ratio,
    }
    try:  # polished on the dense force records as every model (factors at the refit's)
        model, de = fit_model(
            ctx.ds, dspec, fit.values, ctx.sigma, ctx.executor,
            replace(ctx.opts, iterations=ctx.opts.polish), bounds=ctx.bounds,
            physics=[*names, "local_defect"], fixed=factors,
        )  # fmt: skip
        model.fit["defect_refit"] = summary
        # the factors' errors are the refit's: forces alone hardly fix a cell's factor
        model.stats.stderr.update({n: fit.stderr.get(n, math.nan) for n in factors})
    except Exception as err:  # reported; the model without defects stands
        search.warnings.append(f"the defect model fails on the dense path ({err}); not accepted")
        search.accepted = False
        return search, None, None
    return search, (model, de, dspec), dropped


def _search(ctx, members, params, stages, what="", shape_sigma=None) -> DefectSearch:
    """:func:`~.defects.find_defects` on the joint model of ``members`` at ``params``."""
    stages.start(f"defect search{what}")
    with warnings.catch_warnings():  # missing DIC points go to the diagnosis' warnings
        warnings.simplefilter("ignore", RuntimeWarning)
        search = find_defects(
            ctx.ds, params, ctx.sigma, spec=ctx.spec(members), alpha=ctx.opts.alpha, m=ctx.m,
            executor=ctx.executor, shape_sigma=shape_sigma,
        )  # fmt: skip
    stages.stop(
        f"{len(search.flagged)} flagged, accepted: "
        + (", ".join(d.parameter for d in search.defects) or str(search.accepted))
    )
    return search


def _before_law(members, steps):
    """``(law, rest, model before it)`` when the last member is a law, else ``None``."""
    if not (members and members[-1].name in LAW_SPRINGS):
        return None
    law, rest = members[-1], members[:-1]
    key = [t.name for t in rest] if rest else "baseline"
    prev = next((s["model"] for s in reversed(steps) if s["physics"] == key), None)
    return None if prev is None else (law, rest, prev)


def _law_given_defects(ctx, members, steps, stages, search):
    """The last law accepted, re-tested once local defects are in: ``(rest, search
    without it, (law, model before it, note))`` when the defects explain it, else ``None``.

    A fused pin or a weak bar changes the force curve too, and the forward selection
    (on the forces, before the defect search) can take it for a global law. With the
    defects in, the defect model without the law is refitted on the same forces and DIC
    positions (same σ_x) and the law goes when it does not lower the BIC.
    """
    found = _before_law(members, steps)
    if found is None:
        return None
    law, rest, prev = found
    alt = _search(
        ctx, rest, prev.params, stages, f" without {law.name}", shape_sigma=search.shape_sigma
    )
    if not alt.accepted:
        return None
    a, b = search.refit.statistics.bic, alt.refit.statistics.bic
    if not b <= a:
        return None
    note = (
        f"not needed once the local defects are in: on the forces and DIC positions the "
        f"defect model without it has BIC {b:.6g}, with it {a:.6g}"
    )
    return rest, alt, (law, prev, note)


def _instead_of_law(ctx, members, improved, steps, stages):
    """Local defects instead of the last law accepted: ``(rest, search, (law, model
    before it, note))`` when they explain the forces and DIC positions better, else ``None``.

    A law candidate is accepted on the forces alone, where a defect of a specimen
    without DIC can pass for a global law (where every specimen has DIC, the search
    on the law model sees a defect in the positions); on the forces and DIC
    positions together the law model and the defect model of the model before it
    are fitted on the same residuals and compared by BIC.
    """
    found = _before_law(members, steps)
    if found is None or not any(r.shapes is None for r in ctx.ds):
        return None
    law, rest, prev = found
    search = _search(ctx, rest, prev.params, stages, f" instead of {law.name}")
    if not search.accepted:
        return None
    stages.start(f"{law.name} on forces and DIC positions")
    spec = ctx.spec(members)
    settings = FieldSettings(
        ctx.sigma, search.shape_sigma, shift=fitted_slack(improved.params, ctx.ds.names)
    )
    params = Parameters.for_spec(spec, improved.params, bounds=ctx.bounds)
    lm = LMOptions(max_iterations=ctx.opts.iterations, extra_step=1.5)
    kw = {"settings": settings, "lm": lm, "executor": ctx.executor}
    lfit = fit(ctx.ds, "levenberg-marquardt", params, spec=spec, **kw)
    a, b = lfit.statistics.bic, search.refit.statistics.bic
    stages.stop(f"BIC {law.name} {a:.6g}, local defects {b:.6g}")
    if not b < a:
        return None
    note = (
        f"replaced by local_defect: on the forces and DIC positions its BIC is {b:.6g}, "
        f"the law's {a:.6g}"
    )
    return rest, search, (law, prev, note)


def _free_forms(ctx, members, improved, screening, smooth, stages) -> list[dict]:
    """Free-form laws ``{family, strain, stiffness, band, parametric, ...}``.

    Beside every accepted law candidate (its family, on the joint model without it;
    ``parametric`` its tangent stiffness on the same strains), or, when no model
    reaches the floor and the residual is smooth (no sudden event, no defect), for
    the family of the law candidate the last screening scores highest.
    """
    todo = [(t, [x for x in members if x is not t]) for t in members if t.name in LAW_SPRINGS]
    if not todo and smooth and improved.stats.rms_ratio > ctx.opts.floor:
        last = [s for s in screening if s.physics in LAW_SPRINGS and math.isfinite(s.statistic)]
        last = [s for s in last if s.step == max(x.step for x in last)]
        if last:
            best = max(last, key=lambda s: s.statistic)
            todo = [(Term(best.physics), list(members))]
    out = []
    for t, rest in todo:
        springs = LAW_SPRINGS[t.name]
        stages.start(f"free-form law ({springs})")
        try:
            ff = fit_freeform(
                ctx.ds, springs, ctx.sigma, improved.params, spec=ctx.spec(rest),
                intervals=FREEFORM_INTERVALS, steps=max(ctx.opts.steps // 2, 20),
                iterations=ctx.opts.iterations, executor=ctx.executor,
            )  # fmt: skip
        except Exception as err:  # advisory: reported, the diagnosis stands
            stages.stop(f"FAILED: {type(err).__name__}: {err}")
            out.append({"family": springs, "failure": f"{type(err).__name__}: {err}"})
            continue
        rec, st = dict(ff.record), ff.fit.statistics
        if t.spec is not None:  # an accepted parametric law: its curve beside
            fam = SPRING_SETS[springs][0][0]  # the springs' first family: bar, pin, bend_cell
            exp, s = ctx.ds[ctx.ds.names[0]].experiment(), np.asarray(rec["strain"])
            rec["parametric"] = parametric_stiffness(t.spec, exp, improved.params, fam, s).tolist()
            rec["parametric_form"] = f"{t.name} ({t.form})"
        base = {k: ff.fit.values[k] for k in BASE_PARAMETERS}
        rec.update(intervals=ff.intervals, rms_ratio=st.rms_ratio, params=base)
        rec["wall_s"] = ff.fit.wall_s
        out.append(rec)
        stages.stop(f"{ff.intervals} intervals, RMS/σ = {st.rms_ratio:.3g}")
    return out


def _defect_records(search: DefectSearch | None, ds: DataSet) -> list[dict]:
    """``[{experiment, cell, family, factor, stderr, where}]`` of the accepted defects."""
    if search is None or not search.accepted:
        return []
    return [
        {**d.to_dict(), "where": d.where(ds[d.experiment].rows, ds[d.experiment].columns)}
        for d in search.defects
    ]


def _search_record(search: DefectSearch | None) -> dict:
    """The defect search in ``diagnosis.json``: flagged cells, findings, the test."""
    if search is None:
        return {}
    out = {k: v for k, v in search.to_dict().items() if k != "defects"}
    out["comparison"] = asdict(search.comparison) if search.comparison else None
    return out


def _instrument(params: Mapping[str, float], names: Sequence[str]) -> dict:
    """``{experiment: {u_slack, f_offset}}`` of the fitted instrument values (if any)."""
    out = {
        n: {
            k: max(params[instrument_name(k, n)], 0.0)
            if k == "u_slack"
            else params[instrument_name(k, n)]
            for k in ("u_slack", "f_offset")
            if instrument_name(k, n) in params
        }
        for n in names
    }
    return {n: v for n, v in out.items() if v}


def _curves(base: dense.DenseEval, improved: dense.DenseEval) -> dict[str, dict[str, list[float]]]:
    """Measured, baseline and improved forces at the recorded samples."""
    return {
        n: {
            "u": e.u.tolist(),
            "measured": e.measured.tolist(),
            "baseline": e.simulated.tolist(),
            "improved": improved.experiments[n].simulated.tolist(),
            "sigma": e.sigma,
        }
        for n, e in base.experiments.items()
    }
