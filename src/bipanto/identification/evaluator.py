"""Cost evaluations of a data set through a :class:`~bipanto.modelspec.ModelSpec`.

The evaluator turns parameter sets into :class:`Evaluation` s: one solve task
per (parameter set, experiment) mapped over an executor (serial, processes or
Dask), analytic sensitivities where the spec provides them and finite
differences for the other parameters, and a checkpoint cache in front.

:class:`Evaluation` is one evaluation: residuals (and derivatives) of every
experiment at one parameter set.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from ..experiments.recordings import DataSet
from ..modelspec import BaseSpec, ModelSpec
from .cost import (
    CostSettings,
    DenseSettings,
    experiment_cost,
    jacobian_matrix,
    residual_vector,
    total_cost,
)
from .executors import Executor, SerialExecutor
from .tasks import Simulated, Task, run_task

if TYPE_CHECKING:  # the checkpoint stores evaluations: it imports this module
    from .checkpoint import Checkpoint


@dataclass
class Evaluation:
    """Residuals of all experiments at one parameter set.

    Attributes
    ----------
    params
        All parameter values.
    residuals
        Experiment name -> residuals: ``δ_i`` of the paper cost (dimensionless,
        force then shape terms), or the whitened ``r_i`` of the dense χ².
    jacobian
        Experiment name -> ``∂δ_i/∂p``, ``(n_i, len(jac_names))``, with respect
        to the physical parameters; ``None`` when not computed.
    jac_names
        Parameters the Jacobian columns belong to.
    failed
        Experiment name -> solver message, for paths that did not converge
        (their missing residuals are NaN and the cost is ``inf``).
    solves
        Path solves run for this evaluation (0 when replayed from a checkpoint).
    wall_s
        Wall time of the evaluation, s.
    replayed
        Taken from a checkpoint rather than computed.
    kind
        ``"paper"`` (eq. 20) or ``"dense"`` (χ²), see :mod:`.cost`.
    simulated
        Experiment name -> the model values the residuals compare (N; not
        checkpointed).
    simulations
        Experiment name -> the :class:`~.tasks.Simulated` solve behind them
        (not checkpointed).
    targets
        Experiment name -> the target of that solve (not checkpointed).
    """

    params: dict[str, float]
    residuals: dict[str, np.ndarray]
    jacobian: dict[str, np.ndarray] | None = None
    jac_names: tuple[str, ...] = ()
    failed: dict[str, str] = field(default_factory=dict)
    solves: int = 0
    wall_s: float = 0.0
    replayed: bool = False
    kind: str = "paper"
    simulated: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    simulations: dict = field(default_factory=dict, repr=False)
    targets: dict = field(default_factory=dict, repr=False)

    @property
    def names(self) -> list[str]:
        """Experiment names, in order."""
        return list(self.residuals)

    @property
    def cost(self) -> float:
        """``K`` of eq. 20 (paper) or ``χ² = Σ r²`` (dense); ``inf`` if a path failed."""
        if self.kind == "dense":
            return float(sum(self.costs.values()))
        return total_cost(list(self.residuals.values()))

    @property
    def costs(self) -> dict[str, float]:
        """``K_i = ½‖δ_i‖`` (paper) or ``χ²_i`` (dense) per experiment."""
        if self.kind == "dense":
            return {
                k: float(v @ v) if k not in self.failed and np.all(np.isfinite(v)) else math.inf
                for k, v in self.residuals.items()
            }
        return {k: experiment_cost(v) for k, v in self.residuals.items()}

    @property
    def objective(self) -> float:
        """``‖r‖²`` that least squares minimises (χ² dense; ``K²`` paper)."""
        return self.cost if self.kind == "dense" else self.cost**2

    @property
    def n(self) -> int:
        """Number of residuals."""
        return int(sum(v.size for v in self.residuals.values()))

    @property
    def ok(self) -> bool:
        """All residuals finite."""
        return math.isfinite(self.cost)

    def vector(self, experiments: Sequence[str] | None = None) -> np.ndarray:
        """Residual vector ``r`` with ``‖r‖ = K`` over ``experiments`` (default all)."""
        names = list(experiments) if experiments is not None else self.names
        if self.kind == "dense":
            return np.concatenate([self.residuals[n] for n in names])
        return residual_vector([self.residuals[n] for n in names])

    def matrix(self, params: Sequence[str], experiments: Sequence[str] | None = None) -> np.ndarray:
        """``∂r/∂p`` for the parameters ``params``, ``(len(r), len(params))``."""
        if self.jacobian is None:
            raise ValueError("this evaluation has no Jacobian")
        missing = [p for p in params if p not in self.jac_names]
        if missing:
            raise ValueError(f"the Jacobian lacks column(s) {', '.join(missing)}")
        idx = [self.jac_names.index(p) for p in params]
        names = list(experiments) if experiments is not None else self.names
        if self.kind == "dense":
            return np.vstack([self.jacobian[n][:, idx] for n in names])
        return jacobian_matrix([self.jacobian[n][:, idx] for n in names])

    def gradient(self, params: Sequence[str]) -> np.ndarray:
        """``∂K/∂p = Jᵀr / K``, ``(len(params),)``."""
        r = self.vector()
        return self.matrix(params).T @ r / float(np.linalg.norm(r))


class Evaluator:
    """Evaluates the cost of ``dataset`` for parameter sets.

    Parameters
    ----------
    dataset
        The recordings (all are used).
    spec
        Model specification (default :class:`~bipanto.modelspec.BaseSpec`).
    settings
        Residual kind and its settings: :class:`~.cost.CostSettings` (the
        paper's cost, default 20 points, force only) or
        :class:`~.cost.DenseSettings` (χ² over every recorded sample).
    executor
        Where solves run (default serial).
    checkpoint
        Evaluation cache replayed before solving and appended after.
    on_evaluation
        Called with every finished :class:`Evaluation` (progress bars).

    Attributes
    ----------
    targets
        One target per experiment (:class:`~.cost.Target` or :class:`~.cost.DenseTarget`).
    evaluations, solves, replayed
        Counters: evaluations returned, path solves run, evaluations replayed.
    """

    def __init__(
        self,
        dataset: DataSet,
        spec: ModelSpec | None = None,
        settings: CostSettings | DenseSettings | None = None,
        executor: Executor | None = None,
        checkpoint: Checkpoint | None = None,
        on_evaluation: Callable[[Evaluation], None] | None = None,
    ) -> None:
        if len(dataset) == 0:
            raise ValueError("the data set has no recordings")
        self.dataset = dataset
        self.spec = spec if spec is not None else BaseSpec()
        if not isinstance(self.spec, ModelSpec):
            raise TypeError(f"spec must implement bipanto.modelspec.ModelSpec, got {spec!r}")
        self.settings = settings or CostSettings()
        self.executor = executor or SerialExecutor()
        self.checkpoint = checkpoint
        self.on_evaluation = on_evaluation
        self.targets = [self.settings.target(r) for r in dataset]
        self.names = tuple(self.spec.parameters)
        self.evaluations = self.solves = self.replayed = 0

    @property
    def experiments(self) -> list[str]:
        """Experiment names."""
        return [t.name for t in self.targets]

    def _check(self, params: Mapping[str, float]) -> dict[str, float]:
        missing = [n for n in self.names if n not in params]
        if missing:
            raise ValueError(
                f"parameters missing: {', '.join(missing)} (model "
                f"{self.spec.name!r} needs {', '.join(self.names)})"
            )
        return {n: float(params[n]) for n in self.names}

    def _task(self, t, params: dict[str, float], sens: bool) -> Task:
        if sens and not (t.weight > 0 and t.shape_nodes.size):
            sens = "force"  # no position derivatives: one adjoint column per state
        return Task(
            self.spec,
            t.build_args,
            params,
            t.path,
            sens,
            self.settings.options,
            t.shape_nodes,
            t.shape_index,
            t.keep,
            t.inspect,
        )

    def evaluate(self, params: Mapping[str, float], jacobian: Sequence[str] = ()) -> Evaluation:
        """One evaluation; ``jacobian`` names the parameters to differentiate by."""
        return self.evaluate_many([params], jacobian)[0]

    def evaluate_many(
        self, params_list: Sequence[Mapping[str, float]], jacobian: Sequence[str] = ()
    ) -> list[Evaluation]:
        """Evaluations of several parameter sets; all their solves go to the executor at once."""
        jac = tuple(jacobian)
        unknown = [p for p in jac if p not in self.names]
        if unknown:
            raise ValueError(f"cannot differentiate by unknown parameter(s) {', '.join(unknown)}")
        plist = [self._check(p) for p in params_list]
        out: list[Evaluation | None] = [None] * len(plist)
        todo = []
        for k, p in enumerate(plist):
            hit = self.checkpoint.lookup(p, jac) if self.checkpoint is not None else None
            if hit is not None:
                out[k] = hit
            else:
                todo.append(k)
        t0 = time.perf_counter()
        jobs = [(plist[k], t, bool(jac)) for k in todo for t in self.targets]
        done = list(zip([t for _, t, _ in jobs], self._run(jobs)))
        # a failed path may depend on the increments: retry once on a finer one
        retry = [(i, t.finer()) for i, (t, sim) in enumerate(done) if not sim.complete]
        retry = [(i, t) for i, t in retry if t is not None]
        if retry:
            sims = self._run([(jobs[i][0], t, bool(jac)) for i, t in retry])
            for (i, t), sim in zip(retry, sims):
                if sim.complete:
                    done[i] = (t, sim)
        nt = len(self.targets)
        base = {k: done[i * nt : (i + 1) * nt] for i, k in enumerate(todo)}
        fd = self._finite_differences({k: plist[k] for k in todo}, base, jac)
        wall = (time.perf_counter() - t0) / max(len(todo), 1)
        for k in todo:
            out[k] = self._assemble(plist[k], base[k], fd.get(k, {}), jac, wall)
        for ev in out:
            self.evaluations += 1
            if ev.replayed:
                self.replayed += 1
            elif self.checkpoint is not None:
                self.checkpoint.add(ev)
            if self.on_evaluation is not None:
                self.on_evaluation(ev)
        return out  # type: ignore[return-value]

    def _run(self, jobs: list[tuple[dict[str, float], object, bool]]) -> list[Simulated]:
        self.solves += len(jobs)
        return self.executor.map(run_task, [self._task(t, p, s) for p, t, s in jobs])

    def _finite_differences(self, plist: dict[int, dict[str, float]], base: dict, jac: tuple):
        """``{k: {(experiment, param): (dF (p,), dxy (s, 2))}}`` for derivatives not analytic."""
        s = self.settings
        skip = set(getattr(self.spec, "instrument_parameters", ()))  # mapped, not solved
        jobs, keys = [], []
        for k, p in plist.items():
            for i, (t, sim) in enumerate(base[k]):
                need_shape = t.weight > 0 and t.shape_nodes.size > 0
                for name in jac:
                    if name in skip or (
                        name in sim.dforce and (not need_shape or name in sim.dshape)
                    ):
                        continue
                    h = s.fd_step * max(abs(p[name]), s.fd_floor)
                    steps = (h, -h) if s.fd_scheme == "central" else (h,)
                    for st in steps:
                        jobs.append(({**p, name: p[name] + st}, t, False))
                    keys.append((k, i, name, h, len(steps)))
        sims = self._run(jobs) if jobs else []
        out: dict[int, dict] = {}
        j = 0
        for k, i, name, h, ns in keys:
            t, sim0 = base[k][i]
            if ns == 2:
                a, b = sims[j], sims[j + 1]
                d = ((a.force - b.force) / (2 * h), (a.shape_xy - b.shape_xy) / (2 * h))
            else:
                a = sims[j]
                d = ((a.force - sim0.force) / h, (a.shape_xy - sim0.shape_xy) / h)
            out.setdefault(k, {})[(t.name, name)] = d
            j += ns
        return out

    def _assemble(
        self, params: dict[str, float], done: list, fd: dict, jac: tuple[str, ...], wall: float
    ) -> Evaluation:
        residuals, jacobian, failed, simulated = {}, {}, {}, {}
        for t, sim in done:
            if not sim.complete:
                failed[t.name] = sim.message
            dF = {n: fd[(t.name, n)][0] if (t.name, n) in fd else sim.dforce.get(n) for n in jac}
            dX = {
                n: fd[(t.name, n)][1]
                if (t.name, n) in fd
                else sim.dshape.get(n, np.zeros((t.shape_nodes.size, 2)))
                for n in jac
            }
            # a spec behind each test's instrument (grip slack, load-cell offset) maps
            # the specimen's record to the recorded one (physics.instrument)
            compare = (
                partial(self.spec.compare, t, params)
                if hasattr(self.spec, "instrument_parameters")
                else t.compare
            )
            simulated[t.name], residuals[t.name], J = compare(sim.force, sim.shape_xy, dF, dX, jac)
            if jac:
                jacobian[t.name] = J
        nsolve = len(done) + len(fd) * (2 if self.settings.fd_scheme == "central" else 1)
        return Evaluation(
            params,
            residuals,
            jacobian if jac else None,
            jac,
            failed,
            nsolve,
            wall,
            kind=self.settings.kind,
            simulated=simulated,
            simulations={t.name: sim for t, sim in done},
            targets={t.name: t for t, _ in done},
        )

    def subset(self, names: Sequence[str]) -> Evaluator:
        """An evaluator on some experiments, sharing spec, settings and executor."""
        return Evaluator(self.dataset.subset(list(names)), self.spec, self.settings, self.executor)
