"""The scripting entry point: :func:`simulate`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .experiments import Experiment, preset
from .model import SpringModel
from .solver.arclength import ArcLengthSolver
from .solver.newton import PathSolver, check_path
from .solver.options import ArcLengthOptions, NewtonOptions
from .solver.result import PathResult


def as_experiment(experiment: str | Experiment) -> Experiment:
    """A preset name or an :class:`Experiment`, as an :class:`Experiment`."""
    if isinstance(experiment, Experiment):
        return experiment
    if isinstance(experiment, str):
        return preset(experiment)
    raise TypeError(f"experiment must be a preset name or an Experiment, got {experiment!r}")


def simulate(
    experiment: str | Experiment,
    params: Mapping[str, float],
    displacements: Sequence[float] | np.ndarray,
    options: NewtonOptions | None = None,
    *,
    model: SpringModel | None = None,
    sensitivities: bool | str = False,
    progress: bool = False,
    control: str = "displacement",
    arc_length: ArcLengthOptions | None = None,
) -> PathResult:
    """Equilibrium path of an experiment.

    Parameters
    ----------
    experiment
        Preset name (``"A1"``, ``"B1"``, ``"A2"``, ``"B2"``, ``"A3"``) or an
        :class:`~bipanto.experiments.Experiment`.
    params
        ``k_e`` (N/mm), ``k_r1`` and ``k_r2`` (N·mm/rad), all > 0.
    displacements
        Strictly monotone load parameters, mm, starting away from 0.
    options
        Newton options (defaults: quintic predictor, line search, step cutting,
        raise :class:`~bipanto.solver.result.ConvergenceError` on failure).
    model
        A prepared model for ``experiment.network`` (extensions such as contact
        or nonlinear laws); its parameters are replaced by ``params``.
    sensitivities
        Also compute ``dF/dp`` and ``dx/dp`` by implicit differentiation
        (``"force"``: ``dF/dp`` only, cheaper).
    progress
        Show a progress bar (tqdm) over the recorded states.
    control
        ``"displacement"`` (one equilibrium per requested displacement) or
        ``"arc-length"`` (Riks continuation from the reference state until
        ``u`` first reaches ``displacements[-1]``, through limit points and
        snap-backs, with the inertia of the tangent at every state and the
        critical points located; the step starts at ``|u_end| / len(displacements)``).
    arc_length
        Options of the arc-length control (step lengths, branch switching).

    Returns
    -------
    PathResult
        ``.displacement`` (mm), ``.force`` (N), ``.positions`` ``(n, n_nodes, 2)``
        (mm), ``.iterations`` and more.
    """
    exp = as_experiment(experiment)
    path = check_path(displacements)
    if control not in ("displacement", "arc-length"):
        raise ValueError(f"control must be 'displacement' or 'arc-length', got {control!r}")
    if control == "arc-length" and sensitivities:
        raise ValueError("sensitivities are computed under displacement control only")
    if model is None:
        model = SpringModel(exp.network, params)
    else:
        if model.network is not exp.network:
            raise ValueError("model was built for another network than the experiment's")
        model = model.with_params({**model.params, **dict(params)})
    solver = PathSolver(model, exp.reduction(), options)
    if control == "arc-length":
        opt = arc_length or ArcLengthOptions(ds=abs(float(path[-1])) / len(path))
        arc = ArcLengthSolver(solver, opt)
        if progress:
            from tqdm.auto import tqdm

            with tqdm(desc=exp.name, unit="state", leave=False) as bar:
                return arc.solve(path[-1], exp.name, bar.update)
        return arc.solve(path[-1], exp.name)
    if progress:
        from tqdm.auto import tqdm

        with tqdm(total=len(path), desc=exp.name, unit="state", leave=False) as bar:
            return solver.solve_path(path, sensitivities, bar.update, exp.name)
    return solver.solve_path(path, sensitivities, None, exp.name)
