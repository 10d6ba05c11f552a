"""A model against the *whole* record: residuals at every recorded displacement.

The paper's cost compares 20 interpolated points per experiment; a diagnosis
needs every sample. Each experiment is simulated on a fine path (``steps``
equal increments up to ``u_max`` plus the ``shapes.csv`` displacements) with
analytic force sensitivities, and force and ``dF/dp`` are interpolated at the
recorded displacements by a cubic spline through ``(0, 0)`` and the path
(interpolation error ``O(h⁴)``, far below load-cell noise for ``h ≈ 0.5 mm``).
Parameters without analytic sensitivities get forward finite differences.

:func:`record_noise` estimates the load-cell noise from the record itself.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from ..experiments.recordings import DataSet, Recording
from ..identification.executors import Executor, SerialExecutor
from ..identification.tasks import experiment_for
from ..modelspec import ModelSpec
from ..physics.contact import ContactSettings
from ..solver.options import NewtonOptions
from ..solver.result import ConvergenceError
from .residuals import MAD_TO_SD
from .states import StateFlag, flag_states, state_measures

#: equal path increments per experiment of a dense evaluation
DENSE_STEPS = 100


def record_noise(u: np.ndarray, f: np.ndarray, window: int = 20) -> float:
    """Load-cell noise σ of a dense record, N, from local cubic fits.

    The record is cut into consecutive windows of ``window`` samples; a cubic
    in ``u`` is fitted to each and ``σ² = Σ SSE / Σ (w − 4)``. A smooth curve
    is a cubic to within ``O(h⁴ F⁗)`` over a few millimetres, so this is
    unbiased for white noise and uses ~80 % of the samples' degrees of
    freedom (the interpolation-based MAD estimate uses ~37 %). Samples beyond
    5 robust standard deviations (MAD) of their window's fit are outliers:
    they are dropped and the windows refitted.
    """
    u, f = np.asarray(u, float), np.asarray(f, float)
    if u.size < 8:
        raise ValueError("record_noise needs at least 8 samples")
    window = max(6, min(int(window), u.size))
    edges = np.arange(0, u.size + 1, window)
    edges[-1] = u.size
    keep = np.ones(u.size, bool)
    for _ in range(3):
        e = np.full(u.size, np.nan)
        dof = 0
        for a, b in zip(edges[:-1], edges[1:]):
            m = np.flatnonzero(keep[a:b]) + a
            if m.size < 6:
                continue
            x = (u[m] - u[m].mean()) / max(float(np.ptp(u[m])), 1e-12)
            V = np.vander(x, 4)
            coef, *_ = np.linalg.lstsq(V, f[m], rcond=None)
            e[m] = f[m] - V @ coef
            dof += m.size - 4
        ok = np.isfinite(e)
        robust = MAD_TO_SD * float(np.median(np.abs(e[ok]))) * math.sqrt(ok.sum() / max(dof, 1))
        out = ok & (np.abs(np.where(ok, e, 0.0)) > 5.0 * robust)
        if not out.any():
            break
        keep &= ~out
    ok = np.isfinite(e) & keep
    return math.sqrt(float(np.sum(e[ok] ** 2)) / max(dof, 1))


def dense_path(rec: Recording, steps: int = DENSE_STEPS) -> np.ndarray:
    """Fine solver path of a recording: ``steps`` increments and the shape displacements."""
    u = rec.u_max * np.arange(1, steps + 1) / steps
    if rec.shapes is not None:
        su = np.unique(rec.shapes.displacement[rec.shapes.displacement > 0])
        u = np.union1d(u, su)
        u = u[np.r_[True, np.diff(u) > 1e-9 * rec.u_max]]
    return u


@dataclass(frozen=True, eq=False)
class DenseJob:
    """One experiment along a fine path (a picklable task).

    Attributes
    ----------
    spec, build_args, params, path, sensitivities, options
        What to solve (see :class:`~bipanto.identification.tasks.Task`).
    keep : (k,) int
        Path indices whose node positions are returned.
    flag
        Also run :func:`~bipanto.diagnosis.states.flag_states` on the path.
    contact
        Touch rule and gap tolerance (``thickness``) for the state flags.
    """

    spec: ModelSpec
    build_args: tuple
    params: dict[str, float]
    path: np.ndarray
    sensitivities: bool = True
    options: NewtonOptions | None = None
    keep: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    flag: bool = False
    contact: ContactSettings | None = None


@dataclass
class DenseSim:
    """What a :class:`DenseJob` returns (arrays along the path; NaN where not reached)."""

    force: np.ndarray
    dforce: dict[str, np.ndarray]
    positions: np.ndarray
    complete: bool
    message: str
    flags: list[StateFlag] = field(default_factory=list)
    min_gap: np.ndarray | None = None
    n_crossing: np.ndarray | None = None
    wall_s: float = 0.0


def run_dense(job: DenseJob) -> DenseSim:
    """Solve a :class:`DenseJob` (top-level: picklable for process pools)."""
    exp = experiment_for(job.build_args)
    t0 = time.perf_counter()
    message = ""
    try:
        res = job.spec.simulate(
            exp, dict(job.params), np.asarray(job.path, float), job.sensitivities, job.options
        )
    except ConvergenceError as err:
        res, message = err.result, str(err)
    p, n = job.path.size, 0 if res is None else res.n_steps
    force = np.full(p, np.nan)
    dforce: dict[str, np.ndarray] = {}
    nn = exp.network.n_nodes
    pos = np.full((job.keep.size, nn, 2), np.nan)
    flags, gap, cross = [], None, None
    if n:
        force[:n] = res.force
        for k, v in (res.force_sensitivity or {}).items():
            dforce[k] = np.full(p, np.nan)
            dforce[k][:n] = v
        ok = job.keep < n
        pos[ok] = res.positions[job.keep[ok], :nn]
        if job.flag:
            m = state_measures(exp.network, res.positions, job.contact)
            flags = flag_states(
                exp.network,
                res,
                contact=job.contact,
                measures=m,
                gap_tol=job.contact.thickness if job.contact else 0.05,
            )
            gap, cross = np.full(p, np.nan), np.full(p, -1)
            gap[:n], cross[:n] = m.min_gap, m.n_crossing
    if res is not None and not res.complete:
        message = message or res.message
    if n < p and not message:
        message = f"{job.build_args[0]}: the solver stopped after {n} of {p} states"
    return DenseSim(
        force, dforce, pos, n == p, message, flags, gap, cross, time.perf_counter() - t0
    )


@dataclass
class ExperimentDense:
    """One experiment's record against a model.

    Attributes
    ----------
    name
        Experiment name.
    u, measured, simulated : (n,)
        Recorded displacement (mm), recorded and simulated force (N).
    sigma
        Noise σ of the record, N.
    jacobian : (n, p)
        ``dF_sim/dp`` at the recorded displacements for ``DenseEval.names``.
    path, path_force : (m,)
        The fine solver path and its force.
    complete, message
        Solver status.
    flags, min_gap, n_crossing
        State flags and per-state measures along the path (when asked for).
    positions : (k, n_nodes, 2)
        Node positions at the requested path states.
    """

    name: str
    u: np.ndarray
    measured: np.ndarray
    simulated: np.ndarray
    sigma: float
    jacobian: np.ndarray
    path: np.ndarray
    path_force: np.ndarray
    complete: bool
    message: str
    flags: list[StateFlag] = field(default_factory=list)
    min_gap: np.ndarray | None = None
    n_crossing: np.ndarray | None = None
    positions: np.ndarray | None = None

    @property
    def residual(self) -> np.ndarray:
        """``measured − simulated``, N."""
        return self.measured - self.simulated

    @property
    def chi2(self) -> float:
        """``Σ (residual/σ)²`` (``inf`` if the path failed)."""
        e = self.residual / self.sigma
        return float(e @ e) if self.complete and np.all(np.isfinite(e)) else math.inf

    @property
    def rms(self) -> float:
        """RMS residual, N."""
        return math.sqrt(self.chi2 / self.u.size) * self.sigma


@dataclass
class DenseEval:
    """A model at one parameter set against every sample of a data set."""

    spec: str
    params: dict[str, float]
    names: list[str]
    experiments: dict[str, ExperimentDense]
    wall_s: float = 0.0

    @property
    def chi2(self) -> float:
        """``Σ_i Σ_k (e_ik / σ_i)²`` over all experiments."""
        return float(sum(e.chi2 for e in self.experiments.values()))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(sum(e.u.size for e in self.experiments.values()))

    @property
    def ok(self) -> bool:
        """Every path complete."""
        return math.isfinite(self.chi2)

    @property
    def failures(self) -> dict[str, str]:
        """Experiment -> solver message of the incomplete paths."""
        return {k: e.message for k, e in self.experiments.items() if not e.complete}

    def whitened(self) -> tuple[np.ndarray, np.ndarray]:
        """``(F_sim − F_meas)/σ`` ``(n,)`` and ``J/σ`` ``(n, p)`` stacked over experiments."""
        r = np.concatenate([-e.residual / e.sigma for e in self.experiments.values()])
        J = np.vstack([e.jacobian / e.sigma for e in self.experiments.values()])
        return r, J


def evaluate(
    dataset: DataSet,
    spec: ModelSpec,
    params: Mapping[str, float],
    sigma: Mapping[str, float],
    executor: Executor | None = None,
    *,
    names: Sequence[str] = (),
    steps: int = DENSE_STEPS,
    flag: bool = False,
    contact: ContactSettings | None = None,
    options: NewtonOptions | None = None,
    fd_step: float = 1e-5,
    keep: Mapping[str, Sequence[float]] | None = None,
) -> DenseEval:
    """Dense evaluation of ``spec`` at ``params`` with ``dF/dp`` for ``names``.

    ``keep`` maps experiments to displacements whose node positions are
    returned (the path states nearest to them). An experiment whose path fails
    is solved once more with ``2·steps + 1`` increments (near a limit point
    the solver's path can depend on the increments).
    """
    t0 = time.perf_counter()
    ex = executor or SerialExecutor()
    params = {k: float(v) for k, v in params.items()}
    paths: dict[str, np.ndarray] = {}

    def job(r: Recording, n: int) -> DenseJob:
        path = dense_path(r, n)
        want = np.asarray((keep or {}).get(r.name, ()), float)
        kidx = np.unique(np.clip(np.searchsorted(path, want - 1e-9), 0, path.size - 1))
        paths[r.name] = path
        return DenseJob(spec, r.build_args, params, path, bool(names), options, kidx, flag, contact)

    sims = ex.map(run_dense, [job(r, steps) for r in dataset])
    failed = [k for k, sim in enumerate(sims) if not sim.complete]
    if failed:  # near a limit point the path may depend on the increments: retry finer once
        first = {k: paths[dataset.recordings[k].name] for k in failed}
        retry = ex.map(run_dense, [job(dataset.recordings[k], 2 * steps + 1) for k in failed])
        for k, sim in zip(failed, retry):
            if sim.complete:
                sims[k] = sim
            else:
                paths[dataset.recordings[k].name] = first[k]
    fd_jobs, fd_keys = [], []
    for r, sim in zip(dataset, sims):
        for nm in names:
            if nm not in sim.dforce:
                h = fd_step * max(abs(params[nm]), 1e-3)
                fd_jobs.append(
                    DenseJob(
                        spec,
                        r.build_args,
                        {**params, nm: params[nm] + h},
                        paths[r.name],
                        False,
                        options,
                    )
                )
                fd_keys.append((r.name, nm, h))
    if fd_jobs:
        by_name = {r.name: s for r, s in zip(dataset, sims)}
        for (ename, nm, h), s in zip(fd_keys, ex.map(run_dense, fd_jobs)):
            by_name[ename].dforce[nm] = (s.force - by_name[ename].force) / h
    out = {}
    for r, sim in zip(dataset, sims):
        path = paths[r.name]
        cols = [sim.force] + [sim.dforce[nm] for nm in names]
        Y = np.stack(cols, axis=1)
        if sim.complete and np.all(np.isfinite(Y)):
            spline = CubicSpline(
                np.r_[0.0, path], np.vstack([np.zeros((1, Y.shape[1])), Y]), axis=0
            )
            Z = spline(r.displacement)
        else:
            Z = np.full((r.displacement.size, Y.shape[1]), np.nan)
        out[r.name] = ExperimentDense(
            r.name,
            r.displacement,
            r.force,
            Z[:, 0],
            float(sigma[r.name]),
            Z[:, 1:],
            path,
            sim.force,
            sim.complete,
            sim.message,
            sim.flags,
            sim.min_gap,
            sim.n_crossing,
            sim.positions,
        )
    return DenseEval(
        getattr(spec, "name", type(spec).__name__),
        params,
        list(names),
        out,
        time.perf_counter() - t0,
    )
