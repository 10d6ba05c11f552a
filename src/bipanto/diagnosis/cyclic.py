"""Diagnosis of loading–unloading records: elastic, or do the pins or the bars yield?

:func:`diagnose_cyclic` (what :func:`~bipanto.diagnosis.pipeline.diagnose` runs on
a data set with loading–unloading records) fits, through the one
identification engine (:func:`~bipanto.identification.fit`, Levenberg–Marquardt
on the dense χ² along branches, :class:`~bipanto.identification.cost.CycleSettings`,
path sensitivities of :func:`~bipanto.solver.history.solve_history`):

a. the **baseline** (elastic springs) from the paper's start (or, where that
   path cannot be followed, from the paper's identified stiffnesses);
b. each **candidate** of :data:`CYCLIC_CANDIDATES` — ``plasticity`` (pins,
   ``M_y``, ``H_p``) and ``plasticity_bars`` (bars, ``N_y``, ``H_e``) — from the
   best of a few starts (baseline and paper stiffnesses × three yield values);
c. **signatures** per cycle (:func:`signatures`) of the record and of every
   fitted model run through the laboratory protocol (load to the record's peaks,
   unload to zero force): residual displacement at zero force, loop area
   ``∮F du`` and the unloading slope over the loading slope at the peak;
d. **acceptance** beyond noise by :func:`~.selection.compare` (F test at
   ``α/m``, Wald z of the yield value, better prediction of the last cycle
   from the others); the verdict is the accepted candidate of lowest BIC.

On records without unloading plasticity and elastic softening give the same
curve: :data:`MONOTONE_NOTE` is what the diagnosis says there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..cyclic import simulate_cycles
from ..experiments import PAPER_PARAMS, PAPER_START
from ..experiments.branches import Branches, split_branches
from ..experiments.cycles import cycle_noise
from ..experiments.recordings import DataSet
from ..identification.cost import CycleSettings
from ..identification.evaluator import Evaluator
from ..identification.executors import make_executor
from ..identification.optimize import FitError, LMOptions, fit
from ..identification.parameters import Parameters
from ..identification.stats import dense_statistics, gn_predict
from ..modelspec import BASE_PARAMETERS, BaseSpec
from ..physics.plasticity import PLASTIC_PARAMETERS, PlasticitySpec
from .models import DiagnosisError
from .result import CandidateResult, ModelFit
from .selection import compare

#: candidate name -> plastic spring family
CYCLIC_CANDIDATES = {"plasticity": "pin", "plasticity_bars": "bar"}
#: what a diagnosis of records without unloading says about plasticity
MONOTONE_NOTE = (
    "Records without unloading cannot tell plasticity from elastic softening (both give "
    "the same loading curve); plasticity is diagnosed on loading–unloading records only."
)
#: yield values tried as starts of a candidate refit (N·mm for pins, N for bars)
YIELD_STARTS = (0.5, 1.5, 4.0)
#: evaluation budget of a candidate refit (from its best start a candidate that
#: explains the records converges in 5–8; one that does not only crawls)
CANDIDATE_EVALUATIONS = 10


@dataclass(frozen=True)
class CycleSignature:
    """One cycle (a loading branch and the unloading after it) of a curve.

    Attributes
    ----------
    peak_mm, peak_N
        Turning point at the top.
    residual_mm
        Displacement where the unloading ends (zero force in a record).
    loop_mJ
        ``∫F du`` over the cycle (the hysteresis loop's area when it closes).
    slope_ratio
        Unloading slope over loading slope, fitted within ``max(1 mm, 10 %)`` of the peak.
    """

    peak_mm: float
    peak_N: float
    residual_mm: float
    loop_mJ: float
    slope_ratio: float


def signatures(u: np.ndarray, f: np.ndarray, br: Branches | None = None) -> list[CycleSignature]:
    """Signatures of every loading branch followed by an unloading, ``u``/``f`` in time order."""
    br = br if br is not None else split_branches(u)
    out = []
    for b in range(len(br) - 1):
        if br.direction[b] < 0:
            continue
        up = slice(int(br.start[b]), int(br.stop[b]) + 1)
        down = slice(int(br.start[b + 1]), int(br.stop[b + 1]) + 1)
        top = int(br.stop[b])
        w = max(1.0, 0.1 * u[top])
        slopes = []
        for s in (down, up):
            m = np.abs(u[s] - u[top]) <= w
            slopes.append(np.polyfit(u[s][m], f[s][m], 1)[0] if m.sum() >= 2 else math.nan)
        cyc = slice(up.start, down.stop)
        loop = float(np.sum(0.5 * (f[cyc][1:] + f[cyc][:-1]) * np.diff(u[cyc])))
        out.append(
            CycleSignature(
                float(u[top]), float(f[top]), float(u[down.stop - 1]), loop, slopes[0] / slopes[1]
            )
        )
    return out


def _spec(name: str):
    return BaseSpec() if name == "baseline" else PlasticitySpec(CYCLIC_CANDIDATES[name])


def protocol_signatures(name: str, params: Mapping[str, float], ds: DataSet):
    """Signatures of a fitted model under the laboratory protocol at each record's peaks."""
    plastic = () if name == "baseline" else (CYCLIC_CANDIDATES[name],)
    out = {}
    for r in ds:
        levels = [s.peak_mm for s in signatures(r.displacement, r.force, r.branches)]
        if not levels:
            continue
        h = simulate_cycles(r.name, params, levels, plastic=plastic, step=0.5)
        out[r.name] = signatures(h.displacement, h.force, split_branches(h.displacement))
    return out


def _last_cycle_holdout(ev, params: Parameters) -> float:
    """Mean ``r²`` of each record's last cycle predicted (Gauss–Newton) from the rest."""
    r, J = ev.vector(), ev.matrix(params.varying) * params.chain_factors(ev.params)[None, :]
    train = np.concatenate(
        [t.branch < max(int(t.branch.max()) - 1, 1) for t in ev.targets.values()]
    )
    return float(np.mean(gn_predict(r, J, train) ** 2)) if (~train).any() else math.nan


def fit_cyclic(ds, spec, start, sigma, executor, settings, iterations, budget=None):
    """Fit ``spec`` on the dense χ² along branches; ``(ModelFit, final Evaluation)``.

    ``iterations``: Levenberg–Marquardt steps; ``budget``: evaluations (default 3 per step).
    """
    t0 = time.perf_counter()
    params = Parameters.for_spec(spec, start)
    fr = fit(
        ds,
        "levenberg-marquardt",
        params,
        spec=spec,
        settings=settings,
        lm=LMOptions(max_iterations=iterations),
        executor=executor,
        max_evaluations=budget,
    )
    ev = Evaluator(ds, spec, settings, executor).evaluate(fr.values, params.varying)
    st = dense_statistics(ev, params, tail=0.0)
    st.holdout_tail = _last_cycle_holdout(ev, params) if ev.ok else math.nan
    summary = {
        "method": "levenberg-marquardt (dense χ² along branches)",
        "start": dict(params.values),
        "evaluations": fr.evaluations,
        "solves": fr.solves,
        "success": fr.success,
        "message": fr.message,
    }
    name = "baseline" if isinstance(spec, BaseSpec) else spec.name
    fit_ = ModelFit(
        name,
        dict(ev.params),
        list(params.varying),
        ev.cost,
        dict(ev.costs),
        st,
        summary,
        time.perf_counter() - t0,
    )
    return fit_, ev


def _starts(spec: PlasticitySpec, base: Mapping[str, float]) -> list[dict[str, float]]:
    """Refit starts: the paper's stiffnesses with each of :data:`YIELD_STARTS`, and the
    baseline's with the middle one (a baseline that compensates yielding is often far off)."""
    py, ph = PLASTIC_PARAMETERS[spec.family]
    h = spec.extra_defaults[ph][0]
    paper = [{**PAPER_PARAMS, py: y, ph: h} for y in YIELD_STARTS]
    return [*paper, {**{k: base[k] for k in BASE_PARAMETERS}, py: YIELD_STARTS[1], ph: h}]


@dataclass
class CyclicDiagnosis:
    """What :func:`diagnose_cyclic` found.

    Attributes
    ----------
    dataset, experiments, sigma
        Data set path, experiment names, noise σ per record (N).
    baseline
        The elastic fit.
    candidates
        Candidate refits and their tests, best BIC first (failed ones last).
    verdict
        Accepted candidates, best first (``[]``: the sheet is elastic).
    improved
        The best accepted candidate's fit, or the baseline.
    signatures
        ``"measured"`` / model name -> experiment -> list of :class:`CycleSignature`.
    curves
        Experiment -> ``{"u", "measured", "baseline", "improved"}`` at the samples.
    conclusion, alpha, settings, stages, wall_s
        Verdict in words, test level, options, wall time per stage and total (s).
    notes
        Remarks (e.g. candidates that need monotone records).
    """

    dataset: str
    experiments: list[str]
    sigma: dict[str, float]
    baseline: ModelFit
    candidates: list[CandidateResult]
    verdict: list[str]
    improved: ModelFit
    signatures: dict[str, dict[str, list[CycleSignature]]]
    curves: dict[str, dict[str, list[float]]]
    conclusion: str
    alpha: float
    settings: dict = field(default_factory=dict)
    stages: dict[str, float] = field(default_factory=dict)
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def fits_to_noise(self) -> bool:
        """No candidate accepted and the baseline within 20 % of the noise."""
        return not self.verdict and self.baseline.stats.rms_ratio <= 1.2

    def candidate(self, physics: str) -> CandidateResult:
        """One candidate's result by name."""
        return next(c for c in self.candidates if c.physics == physics)

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        from ..io.serial import json_ready

        d = {k: v for k, v in vars(self).items() if k not in ("candidates",)}
        d["baseline"], d["improved"] = asdict(self.baseline), asdict(self.improved)
        d["candidates"] = [c.to_dict() for c in self.candidates]
        d["signatures"] = {
            m: {e: [asdict(s) for s in v] for e, v in per.items()}
            for m, per in self.signatures.items()
        }
        return {"format": "bipanto-cyclic-diagnosis-1", **json_ready(d)}

    def report(self) -> str:
        """Markdown summary: fits, tests, cycle signatures, verdict."""
        L = [f"# Diagnosis of loading–unloading records: {self.dataset or '(data set)'}", ""]
        L += [
            self.conclusion,
            "",
            "| model | parameters | RMS/σ | BIC | accepted |",
            "|---|---|---|---|---|",
        ]
        for m, acc in [(self.baseline, "—")] + [
            (c.model, "yes" if c.accepted else "no: " + "; ".join(c.comparison.reasons))
            for c in self.candidates
            if c.ok
        ]:
            ps = ", ".join(f"{k} = {v:.4g}" for k, v in m.params.items())
            L.append(
                f"| {m.physics} | {ps} | {m.stats.rms_ratio:.3g} | {m.stats.bic:.1f} | {acc} |"
            )
        L += [
            f"| {c.physics} | failed: {c.failure} | | | no |" for c in self.candidates if not c.ok
        ]
        L += ["", "Cycle signatures (record, then each fitted model under the same protocol):", ""]
        L += ["| experiment | curve | peak mm | residual mm | loop mJ | unload/load slope |"]
        L.append("|---|---|---|---|---|---|")
        for e in self.experiments:
            for m, per in self.signatures.items():
                for s in per.get(e, []):
                    L.append(
                        f"| {e} | {m} | {s.peak_mm:.3g} | {s.residual_mm:.3g} | "
                        f"{s.loop_mJ:.3g} | {s.slope_ratio:.3g} |"
                    )
        L += ["", *self.notes, f"Wall time {self.wall_s:.1f} s."]
        return "\n".join(L)

    def save(self, path) -> None:
        """Write JSON atomically."""
        from ..io.serial import save_json

        d = self.to_dict()
        save_json(path, d.pop("format"), d)


def _conclusion(base: ModelFit, cands: list[CandidateResult], verdict: list[str]) -> str:
    if verdict:
        c = next(c for c in cands if c.physics == verdict[0])
        ps = ", ".join(
            f"{k} = {v:.4g} ± {c.model.stats.stderr.get(k, math.nan):.2g}"
            for k, v in c.model.extras.items()
        )
        return (
            f"Missing physics: **{verdict[0]}** ({ps}); RMS/σ {base.stats.rms_ratio:.3g} → "
            f"{c.model.stats.rms_ratio:.3g}, F test p = {c.comparison.f_p:.2g}."
        )
    return (
        f"No plasticity: no candidate improves on the elastic model beyond noise "
        f"(baseline RMS/σ {base.stats.rms_ratio:.3g})."
    )


def diagnose_cyclic(
    dataset: DataSet,
    *,
    candidates: Sequence[str] | None = None,
    workers: int = 1,
    dask: str | None = None,
    out: str | Path | None = None,
    progress: Callable[[str], None] | bool = False,
    alpha: float = 0.01,
    n_points: int = 50,
    iterations: int = 10,
    figures: bool = True,
) -> CyclicDiagnosis:
    """Diagnose loading–unloading records (see the module docstring).

    Parameters
    ----------
    dataset
        Recordings, at least one with unloading.
    candidates
        Names (or specs) among :data:`CYCLIC_CANDIDATES`; others are noted as
        candidates of monotone records. None of them (default): both.
    workers, dask
        Worker processes or a Dask scheduler for the solves.
    out
        Directory for ``diagnosis.json``, ``report.md`` and the PNG figures.
    progress
        A callable receiving one line per stage.
    alpha
        Family-wise level of the acceptance tests (Bonferroni over candidates).
    n_points
        Path points per ``u_max`` along every branch (step ``u_max/n_points``).
    iterations
        Levenberg–Marquardt steps of each fit.
    figures
        Write the hysteresis figures (``out`` only).
    """
    t0 = time.perf_counter()
    say = progress if callable(progress) else (lambda _line: None)
    asked = [getattr(c, "name", c) for c in candidates or ()]
    names = [n for n in asked if n in CYCLIC_CANDIDATES] or list(CYCLIC_CANDIDATES)
    other = [n for n in asked if n not in CYCLIC_CANDIDATES]
    notes = [f"Not fitted (candidates of monotone records): {', '.join(other)}."] if other else []
    sigma = {r.name: cycle_noise(r) for r in dataset}
    settings = CycleSettings(sigma, n_points)
    stages: dict[str, float] = {}
    executor = make_executor(workers, dask)
    try:
        ts = time.perf_counter()
        for k, start in enumerate((PAPER_START, PAPER_PARAMS)):
            try:  # an elastic path can end at a fold on unloading (the start of the
                # paper is stiff in bending): then from the paper's identified values
                base, base_ev = fit_cyclic(
                    dataset, BaseSpec(), dict(start), sigma, executor, settings, iterations
                )
                break
            except FitError as err:
                if k:
                    raise DiagnosisError(f"the baseline model cannot be fitted: {err}") from err
        stages["baseline fit"] = time.perf_counter() - ts
        say(f"baseline fit: RMS/σ = {base.stats.rms_ratio:.3g} ({stages['baseline fit']:.1f} s)")
        results, evs = [], {"baseline": base_ev}
        for name in names:
            ts = time.perf_counter()
            spec = _spec(name)
            try:
                starts = _starts(spec, base.params)
                probe = Evaluator(dataset, spec, settings, executor).evaluate_many(starts)
                best = starts[int(np.argmin([e.cost for e in probe]))]
                model, evs[name] = fit_cyclic(
                    dataset, spec, best, sigma, executor, settings, iterations,
                    CANDIDATE_EVALUATIONS,
                )  # fmt: skip
                comp = compare(
                    base.stats, model.stats, model.params, list(model.extras), alpha, len(names)
                )
                results.append(
                    CandidateResult(
                        name,
                        True,
                        "",
                        model,
                        comp,
                        comp.accepted,
                        model.stats.bic,
                        time.perf_counter() - ts,
                    )
                )
            except Exception as err:  # a failing candidate is reported; the others still run
                results.append(
                    CandidateResult(
                        name, False, f"{type(err).__name__}: {err}", wall_s=time.perf_counter() - ts
                    )
                )
            stages[f"refit {name}"] = time.perf_counter() - ts
            say(f"refit {name}: {stages[f'refit {name}']:.1f} s")
        results.sort(key=lambda c: (not c.ok, c.criterion))
        verdict = [c.physics for c in results if c.accepted][:1]
        improved = next(c.model for c in results if c.physics == verdict[0]) if verdict else base
        ts = time.perf_counter()
        sigs = {
            "measured": {r.name: signatures(r.displacement, r.force, r.branches) for r in dataset}
        }
        for m in [base] + [c.model for c in results if c.ok]:
            try:
                sigs[m.physics] = protocol_signatures(m.physics, m.params, dataset)
            except Exception as err:  # advisory: a protocol that does not converge is noted
                notes.append(f"{m.physics}: protocol simulation failed ({err})")
        stages["signatures"] = time.perf_counter() - ts
        curves = {
            t.name: {
                "u": t.u.tolist(),
                "measured": t.measured.tolist(),
                "baseline": base_ev.simulated[t.name].tolist(),
                "improved": evs[improved.physics].simulated[t.name].tolist(),
            }
            for t in base_ev.targets.values()
        }
    finally:
        executor.close()
    d = CyclicDiagnosis(
        str(dataset.path or ""),
        dataset.names,
        sigma,
        base,
        results,
        verdict,
        improved,
        sigs,
        curves,
        _conclusion(base, results, verdict),
        alpha,
        {"n_points": n_points, "iterations": iterations, "candidates": names, "workers": workers},
        stages,
        time.perf_counter() - t0,
        notes,
    )
    if out is not None:
        from ..io.atomic import write_text

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if figures:
            from ..plotting.cycles import hysteresis_loops, residual_displacements

            hysteresis_loops(d, out / "hysteresis.png")
            residual_displacements(d, out / "residual_displacement.png")
        write_text(out / "report.md", d.report() + "\n")
        d.save(out / "diagnosis.json")
    return d
