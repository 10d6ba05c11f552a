"""When simulation and recordings differ: locate, name the missing physics, refit, compare.

:func:`diagnose` runs, on a data set:

a. the **baseline fit** (the paper's model, :class:`~bipanto.modelspec.BaseSpec`);
b. **locate**: every recorded sample against the simulated curve
   (:mod:`~.dense`), the noise σ from the record itself, :func:`~.residuals.locate`
   per experiment, node-wise position residuals where ``shapes.csv`` exists,
   and :func:`~.states.flag_states` on the baseline path;
c. **screening** of each candidate by its force signature (:mod:`~.screening`);
d. a **refit** with each candidate from the baseline parameters (a failing
   candidate is reported with its reason; the others still run);
e. **ranking** by BIC on the dense records, with held-out predictions;
f. **acceptance** only beyond noise (:mod:`~.selection`: F test at ``α/m``,
   Wald z of the extra parameter, better hold-out), verdict best first.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..experiments import PAPER_START
from ..experiments.recordings import DataSet, load_dataset
from ..identification.cost import DENSE_STEPS, CostSettings
from ..identification.executors import make_executor
from ..identification.parameters import Parameters
from ..identification.stats import estimate_noise
from ..modelspec import BaseSpec, ModelSpec
from ..physics import ContactSettings
from . import dense
from .models import (
    BASE_RANGE,
    MAX_EVALUATIONS,
    DiagnosisError,
    DiagnosisOptions,
    candidate_specs,
    fit_model,
    refit_candidate,
)
from .positions import position_residuals
from .residuals import locate
from .result import Diagnosis, Mismatch, Screening, StateRecord
from .screening import screen
from .summary import conclusion, rank, select

__all__ = ["DiagnosisError", "candidate_specs", "diagnose"]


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


def diagnose(
    dataset: DataSet | str | Path,
    *,
    candidates: Sequence[str | ModelSpec] | None = None,
    method: str = "least-squares",
    workers: int = 1,
    out: str | Path | None = None,
    progress: bool | Callable[[str], None] = False,
    alpha: float = 0.01,
    tail: float = 0.25,
    steps: int = DENSE_STEPS,
    polish_steps: int = 6,
    iterations: int = 12,
    settings: CostSettings | None = None,
    start: Mapping[str, float] | None = None,
    contact: ContactSettings | None = None,
    dask: str | None = None,
    max_evaluations: int | None = None,
    figures: bool = True,
    floor: float = 1.2,
) -> Diagnosis:
    """Diagnose what the baseline model misses in a data set (see module docstring).

    Parameters
    ----------
    dataset
        Recordings, or a data set directory.
    candidates
        Candidate names (default all four of :data:`~bipanto.physics.CANDIDATES`)
        or :class:`~bipanto.modelspec.ModelSpec` objects.
    method
        Optimiser of the baseline fit (``"least-squares"`` or ``"nelder-mead"``).
    workers, dask
        Worker processes or a Dask scheduler for the solves.
    out
        Directory for ``diagnosis.json`` (every fit's parameters, statistics and
        optimiser summary), ``report.md`` and the PNG figures.
    progress
        ``True``: a tqdm bar over stages; a callable receives one line per stage.
    alpha
        Family-wise level of the acceptance tests (Bonferroni over candidates).
    tail
        Fraction of each experiment's largest displacements held out.
    steps
        Path increments of the dense evaluations.
    polish_steps
        Levenberg–Marquardt steps on the dense χ² after the baseline's paper-cost fit.
    iterations
        Levenberg–Marquardt steps of each candidate refit (dense χ²).
    settings
        Paper-cost settings of the fits (default: 20 points, eq. 20).
    start
        Start of the baseline fit (default the paper's start 20, 10, 50).
    contact
        Touch rule for crossings and gaps of the state flags (default all pairs;
        its ``thickness`` is the near-contact gap, default 1 mm).
    max_evaluations
        Evaluation budget of the baseline fit (default :data:`MAX_EVALUATIONS`).
    figures
        Write PNG figures with the report (``out`` only).
    floor
        RMS/σ up to which the best accepted candidate counts as fitting to noise
        (the other accepted ones are then not needed, :func:`~.summary.select`).

    Returns
    -------
    Diagnosis
    """
    t0 = time.perf_counter()
    ds = dataset if isinstance(dataset, DataSet) else load_dataset(dataset)
    from .cyclic import CYCLIC_CANDIDATES, MONOTONE_NOTE, diagnose_cyclic

    if any(r.cyclic for r in ds):  # loading–unloading records: paths with memory; their
        # branches add up to ~4 u_max of travel, so half the increments per u_max
        return diagnose_cyclic(ds, candidates=candidates, workers=workers, dask=dask, out=out,
                               progress=progress, alpha=alpha, n_points=max(steps // 2, 20),
                               iterations=iterations, figures=figures)  # fmt: skip
    if any(getattr(c, "name", c) in CYCLIC_CANDIDATES for c in candidates or ()):
        raise DiagnosisError(MONOTONE_NOTE)
    specs = candidate_specs(candidates)
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    settings = settings or CostSettings()
    contact = contact or ContactSettings(thickness=1.0)
    opts = DiagnosisOptions(
        method,
        settings,
        max_evaluations or MAX_EVALUATIONS,
        progress is True,
        steps,
        polish_steps,
        tail,
        iterations,
    )
    stages = _Stages(progress, 4 + len(specs))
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
                dict(start or PAPER_START),
                sigma,
                executor,
                opts,
                baseline=True,
                flag=True,
                keep=keep,
                contact=contact,
            )
        except Exception as err:
            raise DiagnosisError(f"the baseline model cannot be fitted: {err}") from err
        stages.stop(f"K = {base.cost:.4g}, RMS/σ = {base.stats.rms_ratio:.3g}")
        stages.start("locate")
        mismatches, positions = _locate(ds, base_dense, alpha)
        states = [
            StateRecord(f.experiment, f.kind, f.from_mm, f.to_mm, f.signal, f.value, f.threshold)
            for e in base_dense.experiments.values()
            for f in e.flags
        ]
        stages.stop(f"{len(mismatches)} mismatch findings")
        base_params = Parameters.for_spec(BaseSpec(), base.params)
        screening: list[Screening] = []
        stages.start("screening")
        for spec in specs:
            try:
                screening.append(
                    screen(ds, base_dense, base_params, spec, mismatches, executor, sigma)
                )
            except Exception as err:  # screening is advisory: the refit still runs
                screening.append(
                    Screening(
                        getattr(spec, "name", "?"),
                        "",
                        math.nan,
                        math.nan,
                        math.nan,
                        failure=f"{type(err).__name__}: {err}",
                    )
                )
        stages.stop(", ".join(f"{s.physics} S = {s.statistic:.3g}" for s in screening))
        results, dense_fits = [], {"baseline": base_dense}
        for spec, scr in zip(specs, screening):
            name = getattr(spec, "name", type(spec).__name__)
            stages.start(f"refit {name}")
            r, dense_fits[name] = refit_candidate(
                ds, spec, scr, base, sigma, executor, opts, alpha, len(specs)
            )
            results.append(r)
            stages.stop(
                f"RMS/σ = {r.model.stats.rms_ratio:.3g}, accepted = {r.accepted}"
                if r.ok
                else f"FAILED: {r.failure}"
            )
        ranked, ranking = rank(base, results)
        verdict = select(ranked, floor)
        improved = ranked[[c.physics for c in ranked].index(verdict[0])].model if verdict else base
        curves = _curves(base_dense, dense_fits[improved.physics])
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
            conclusion(base, ranked, verdict, mismatches, screening, sigma, alpha),
            alpha,
            {
                "method": method,
                "workers": workers,
                "tail": tail,
                "steps": steps,
                "polish_steps": polish_steps,
                "iterations": iterations,
                "settings": settings.to_dict(),
                "candidates": [getattr(s, "name", "?") for s in specs],
                "contact_gap_mm": contact.thickness,
                "floor": floor,
                "max_evaluations": opts.max_evaluations,
                "base_range": BASE_RANGE,
            },
            dict(stages.times),
            time.perf_counter() - t0,
            curves,
        )
        if out is not None:
            stages.start("report")
            from .report import write_outputs

            write_outputs(diag, Path(out), ds, specs, figures=figures)
            stages.stop()
    finally:
        executor.close()
        stages.close()
    diag.stages = stages.times
    diag.wall_s = time.perf_counter() - t0
    if out is not None:
        diag.save(Path(out) / "diagnosis.json")
    return diag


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
