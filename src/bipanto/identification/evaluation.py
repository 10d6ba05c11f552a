"""One evaluation of the cost: residuals (and derivatives) of every experiment."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .cost import experiment_cost, jacobian_matrix, residual_vector, total_cost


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
