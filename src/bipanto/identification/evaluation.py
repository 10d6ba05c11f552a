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
        Experiment name -> ``δ_i`` (dimensionless, force then shape terms).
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
    """

    params: dict[str, float]
    residuals: dict[str, np.ndarray]
    jacobian: dict[str, np.ndarray] | None = None
    jac_names: tuple[str, ...] = ()
    failed: dict[str, str] = field(default_factory=dict)
    solves: int = 0
    wall_s: float = 0.0
    replayed: bool = False

    @property
    def names(self) -> list[str]:
        """Experiment names, in order."""
        return list(self.residuals)

    @property
    def cost(self) -> float:
        """``K`` of eq. 20 over all experiments (``inf`` if a path failed)."""
        return total_cost(list(self.residuals.values()))

    @property
    def costs(self) -> dict[str, float]:
        """``K_i = ½‖δ_i‖`` per experiment."""
        return {k: experiment_cost(v) for k, v in self.residuals.items()}

    @property
    def ok(self) -> bool:
        """All residuals finite."""
        return math.isfinite(self.cost)

    def vector(self, experiments: Sequence[str] | None = None) -> np.ndarray:
        """Residual vector ``r`` with ``‖r‖ = K`` over ``experiments`` (default all)."""
        names = list(experiments) if experiments is not None else self.names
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
        return jacobian_matrix([self.jacobian[n][:, idx] for n in names])

    def gradient(self, params: Sequence[str]) -> np.ndarray:
        """``∂K/∂p = Jᵀr / K``, ``(len(params),)``."""
        r = self.vector()
        return self.matrix(params).T @ r / float(np.linalg.norm(r))
