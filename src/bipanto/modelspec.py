"""Model specifications: what is simulated for a given parameter set.

Identification and diagnosis never call the solver directly; they go through a
:class:`ModelSpec`, so that model extensions (contact, nonlinear laws,
compliant clamps, ...) are usable in simulation and fitting alike. A spec is a
small picklable object (it is sent to worker processes).

Contract
--------
* ``parameters``: the names the spec understands, base stiffnesses first
  (``k_e``, ``k_r1``, ``k_r2``) then the spec's own extras;
* ``extra_defaults``: ``name -> (start value, lower bound, upper bound)`` of the
  extras (bounds may be ``-inf``/``inf``);
* ``simulate(experiment, params, displacements, sensitivities, options)``
  returns a :class:`~bipanto.solver.result.PathResult` whose ``force`` is the
  force the machine records at each requested (machine) displacement.
  ``force_sensitivity`` may hold analytic ``dF/dp`` for some parameters; callers
  fall back to finite differences for the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .experiments import Experiment
from .solver.options import NewtonOptions
from .solver.result import PathResult

BASE_PARAMETERS = ("k_e", "k_r1", "k_r2")


@runtime_checkable
class ModelSpec(Protocol):
    """What identification needs from a model (see module docstring)."""

    name: str

    @property
    def parameters(self) -> tuple[str, ...]:
        """All parameter names, base stiffnesses first."""
        ...

    @property
    def extra_defaults(self) -> dict[str, tuple[float, float, float]]:
        """Start value and bounds of each extra parameter."""
        ...

    def simulate(
        self,
        experiment: Experiment,
        params: dict[str, float],
        displacements: np.ndarray,
        sensitivities: bool = False,
        options: NewtonOptions | None = None,
    ) -> PathResult:
        """Machine force at the machine displacements (see module docstring)."""
        ...


@dataclass(frozen=True)
class BaseSpec:
    """The paper's model: Hookean bars, pins and fibre bending, perfect clamps."""

    name: str = "baseline"
    extra: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    @property
    def parameters(self) -> tuple[str, ...]:
        return BASE_PARAMETERS

    @property
    def extra_defaults(self) -> dict[str, tuple[float, float, float]]:
        return {}

    def simulate(
        self,
        experiment: Experiment,
        params: dict[str, float],
        displacements: np.ndarray,
        sensitivities: bool = False,
        options: NewtonOptions | None = None,
    ) -> PathResult:
        from .simulate import simulate

        base = {k: params[k] for k in BASE_PARAMETERS}
        return simulate(experiment, base, displacements, options, sensitivities=sensitivities)
