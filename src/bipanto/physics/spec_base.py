"""The base of the candidate model specs, and :class:`Combined` to stack them.

A :class:`PhysicsSpec` turns an experiment and parameters into the experiment
to solve (augmented for a compliant clamp), a
:class:`~bipanto.physics.model.PhysicsModel` with the candidate's laws and
extra terms, and solves it (the :class:`~bipanto.modelspec.ModelSpec`
contract). Subclasses override the hooks ``extra_defaults``,
``parametric_laws``, ``extra_terms`` and ``augment``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..experiments import Experiment
from ..modelspec import BASE_PARAMETERS
from ..solver.options import NewtonOptions
from ..solver.result import ConvergenceError, PathResult
from .clamp import ClampSetup
from .laws import ParametricLaw
from .model import PhysicsModel

Bounds = tuple[float, float, float]


class PhysicsSpec:
    """Base of the candidate specs: ``prepare`` an experiment and model, then solve."""

    name: str = "physics"

    # -- hooks (overridden by candidates) ------------------------------------
    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        """``name -> (start, lower, upper)`` of the extra parameters."""
        return {}

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        """Spring family -> parametric law."""
        return {}

    def extra_terms(self, experiment: Experiment) -> list:
        """Parametric extra energy terms on ``experiment.network``."""
        return []

    def augment(self, experiment: Experiment) -> ClampSetup | None:
        """An augmented experiment (compliant clamp), or ``None``."""
        return None

    # -- contract --------------------------------------------------------------
    @property
    def parameters(self) -> tuple[str, ...]:
        """Base stiffnesses, then the extras."""
        return (*BASE_PARAMETERS, *self.extra_defaults)

    def resolve(self, params: Mapping[str, float]) -> dict[str, float]:
        """Base stiffnesses and extras; missing extras take their start value.

        Bounds are a fitting aid and are not enforced here (finite-difference
        steps may cross them); physically invalid values (e.g. ``k_c < 0``)
        are rejected by the extension that uses them. Non-finite values raise.
        """
        missing = [k for k in BASE_PARAMETERS if k not in params]
        if missing:
            raise ValueError(f"{self.name}: params is missing {missing}")
        out = {k: float(params[k]) for k in BASE_PARAMETERS}
        for k, (start, _, _) in self.extra_defaults.items():
            v = float(params.get(k, start))
            if np.isnan(v):
                raise ValueError(f"{self.name}: parameter {k} is NaN")
            out[k] = v
        return out

    def prepare(
        self, experiment: str | Experiment, params: Mapping[str, float]
    ) -> tuple[Experiment, PhysicsModel, ClampSetup | None]:
        """The experiment to solve (augmented if needed), its model and the clamp set-up."""
        from ..simulate import as_experiment

        exp = as_experiment(experiment)
        p = self.resolve(params)
        setup = self.augment(exp)
        sim = setup.experiment if setup is not None else exp
        terms = self.extra_terms(sim) + ([setup.spring] if setup is not None else [])
        model = PhysicsModel(
            sim.network, p, extra_terms=terms, parametric_laws=self.parametric_laws(sim)
        )
        return sim, model, setup

    def simulate(
        self,
        experiment: str | Experiment,
        params: Mapping[str, float],
        displacements: Sequence[float] | np.ndarray,
        sensitivities: bool = False,
        options: NewtonOptions | None = None,
    ) -> PathResult:
        """Machine force at the machine displacements (see :mod:`bipanto.modelspec`).

        ``force_sensitivity`` holds ``dF/dp`` for the base stiffnesses and the
        extras with analytic derivatives (``k_c``, ``c_e``, ``c_r``, ``k_clamp``).
        With a compliant clamp, positions are the specimen's own nodes and the
        result carries ``specimen_displacement`` (mm) as an extra attribute.
        """
        from ..simulate import simulate

        sim, model, setup = self.prepare(experiment, params)
        try:
            res = simulate(
                sim, model.params, displacements, options, model=model, sensitivities=sensitivities
            )
        except ConvergenceError as err:
            if setup is not None and err.result is not None:
                _strip(err.result, setup)
            raise
        if setup is not None:
            _strip(res, setup)
        return res


def _strip(res: PathResult, setup: ClampSetup) -> None:
    """Specimen nodes only in ``res`` (in place), with ``specimen_displacement`` (mm)."""
    res.specimen_displacement = setup.specimen_displacement(res.positions)
    res.positions = res.positions[:, : setup.n_nodes]
    if res.position_sensitivity:
        res.position_sensitivity = {
            k: v[:, : setup.n_nodes] for k, v in res.position_sensitivity.items()
        }


@dataclass(frozen=True)
class Combined(PhysicsSpec):
    """Several candidates at once (e.g. contact and a compliant clamp).

    Attributes
    ----------
    parts
        Candidate specs; their extra parameter names must differ, at most one
        may augment the experiment, and no two may set a law on one family.
    """

    parts: tuple[PhysicsSpec, ...] = ()

    @property
    def name(self) -> str:  # type: ignore[override]
        return "+".join(p.name for p in self.parts) or "baseline"

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        out: dict[str, Bounds] = {}
        for p in self.parts:
            for k, v in p.extra_defaults.items():
                if k in out:
                    raise ValueError(f"parameter {k!r} appears in two combined specs")
                out[k] = v
        return out

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        out: dict[str, ParametricLaw] = {}
        for p in self.parts:
            for fam, law in p.parametric_laws(experiment).items():
                if fam in out:
                    raise ValueError(f"two combined specs set a law on family {fam!r}")
                out[fam] = law
        return out

    def extra_terms(self, experiment: Experiment) -> list:
        return [t for p in self.parts for t in p.extra_terms(experiment)]

    def augment(self, experiment: Experiment) -> ClampSetup | None:
        setups = [s for s in (p.augment(experiment) for p in self.parts) if s is not None]
        if len(setups) > 1:
            raise ValueError("at most one combined spec may augment the experiment")
        return setups[0] if setups else None
