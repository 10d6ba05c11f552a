"""The dense χ² view of a model: every recorded sample, noise from the record itself.

The evaluations are the identification evaluator's with the dense residual
kind (:class:`~bipanto.identification.cost.DenseSettings`); this module only
names what the diagnosis reads from them, per experiment.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..experiments.recordings import DataSet
from ..identification.cost import DENSE_STEPS, DenseSettings
from ..identification.evaluator import Evaluation, Evaluator
from ..identification.executors import Executor
from ..modelspec import ModelSpec
from ..physics.contact import ContactSettings
from .states import StateInspector


@dataclass(frozen=True)
class ExperimentDense:
    """One experiment's record against a model (a view of a dense :class:`Evaluation`).

    Attributes
    ----------
    name
        Experiment name.
    u, measured, simulated : (n,)
        Recorded displacement (mm), recorded and simulated force (N).
    sigma
        Noise σ of the record, N.
    jacobian : (n, p)
        ``dF_sim/dp`` at the recorded displacements for the evaluation's ``jac_names``.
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
    flags: list = field(default_factory=list)
    min_gap: np.ndarray | None = None
    n_crossing: np.ndarray | None = None
    positions: np.ndarray | None = None

    @classmethod
    def of(cls, ev: Evaluation, name: str) -> ExperimentDense:
        t, sim = ev.targets[name], ev.simulations[name]
        x = sim.extra
        jac = ev.jacobian[name] * t.sigma if ev.jacobian else np.zeros((t.u.size, 0))
        return cls(
            name,
            t.u,
            t.measured,
            ev.simulated[name],
            t.sigma,
            jac,
            t.path,
            sim.force,
            sim.complete,
            sim.message,
            x.get("flags", []),
            x.get("min_gap"),
            x.get("n_crossing"),
            sim.positions,
        )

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


class DenseEval:
    """A model at one parameter set against every sample of a data set.

    Attributes
    ----------
    evaluation
        The dense :class:`~bipanto.identification.evaluator.Evaluation`.
    experiments
        Name -> :class:`ExperimentDense`.
    """

    def __init__(self, evaluation: Evaluation) -> None:
        self.evaluation = evaluation
        self.params = evaluation.params
        self.names = list(evaluation.jac_names)
        self.experiments = {n: ExperimentDense.of(evaluation, n) for n in evaluation.names}

    @property
    def chi2(self) -> float:
        """``Σ_i Σ_k (e_ik / σ_i)²`` over all experiments."""
        return self.evaluation.cost

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.evaluation.n

    @property
    def ok(self) -> bool:
        """Every path complete."""
        return math.isfinite(self.chi2)

    @property
    def failures(self) -> dict[str, str]:
        """Experiment -> solver message of the incomplete paths."""
        return dict(self.evaluation.failed)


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
    keep: Mapping[str, Sequence[float]] | None = None,
) -> DenseEval:
    """Dense evaluation of ``spec`` at ``params`` with ``dF/dp`` for ``names``.

    ``flag`` runs :func:`~.states.flag_states` on every path (touch rule
    ``contact``); ``keep`` maps experiments to displacements whose node
    positions are returned.
    """
    inspect = StateInspector(contact) if flag else None
    settings = DenseSettings(sigma, steps, keep=keep, inspect=inspect)
    ev = Evaluator(dataset, spec, settings, executor)
    return DenseEval(ev.evaluate({k: float(v) for k, v in params.items()}, names))
