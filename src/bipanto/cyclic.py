"""Scripting and command-line entry points for loading–unloading simulations.

:func:`simulate_cycles` (load to each level, unload to zero force, reload) and
:func:`simulate_history` (any displacement history) are to paths with memory
what :func:`bipanto.simulate` is to monotone paths. :func:`read_history` reads a
history file (``displacement_mm`` column, optional ``time_s``).
``bipanto simulate A1 --cycles 10,20,30,40,50`` and ``--history FILE.csv`` run
through :func:`add_arguments` and :func:`run_cli`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .experiments import Experiment
from .model import SpringModel
from .solver.history import CYCLE_STEP_MM, HistoryResult, cycle_history
from .solver.history import solve_history as _solve_history
from .solver.newton import PathSolver
from .solver.options import NewtonOptions


def _model(exp: Experiment, params: Mapping[str, float], plastic: Sequence[str]) -> SpringModel:
    if plastic:
        from .physics.plasticity import plastic_model

        return plastic_model(exp.network, params, plastic)
    return SpringModel(exp.network, params)


def simulate_cycles(
    experiment: str | Experiment,
    params: Mapping[str, float],
    levels: Sequence[float],
    *,
    plastic: Sequence[str] = (),
    step: float = CYCLE_STEP_MM,
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """Load to each of ``levels`` (mm), unload until the force crosses zero, reload.

    Parameters
    ----------
    experiment
        Preset name or :class:`~bipanto.experiments.Experiment`.
    params
        ``k_e``, ``k_r1``, ``k_r2`` and, for ``plastic`` families, ``M_y``,
        ``H_p`` (pins) / ``N_y``, ``H_e`` (bars).
    levels
        Increasing peak displacements, mm.
    plastic
        Spring families that yield (``"pin"``, ``"bar"``); empty: elastic.
    step
        Displacement step between recorded states, mm.
    options
        Newton options.
    """
    from .simulate import as_experiment

    exp = as_experiment(experiment)
    solver = PathSolver(_model(exp, params, plastic), exp.reduction(), options)
    return cycle_history(solver, levels, step, exp.name)


def simulate_history(
    experiment: str | Experiment,
    params: Mapping[str, float],
    displacements: Sequence[float] | np.ndarray,
    *,
    times: Sequence[float] | np.ndarray | None = None,
    plastic: Sequence[str] = (),
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """Equilibria at each displacement of a history (mm, time order) from u = 0.

    Parameters as :func:`simulate_cycles`; ``times`` (s) label the states.
    """
    from .simulate import as_experiment

    exp = as_experiment(experiment)
    solver = PathSolver(_model(exp, params, plastic), exp.reduction(), options)
    return _solve_history(solver, displacements, times, exp.name)


def simulate_spec_history(
    spec,
    experiment: Experiment,
    params: Mapping[str, float],
    displacements: np.ndarray,
    sensitivities: bool = False,
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """A model spec's machine force along a displacement history (unloading included).

    For specs without memory of their own (:class:`~bipanto.modelspec.BaseSpec`
    and the :class:`~bipanto.physics.spec_base.PhysicsSpec` candidates without
    a compliant clamp); :func:`~bipanto.identification.tasks.run_task` sends
    every path that reverses here.
    """
    from .modelspec import BASE_PARAMETERS, BaseSpec
    from .physics.spec_base import PhysicsSpec

    if isinstance(spec, BaseSpec):
        model = SpringModel(experiment.network, {k: params[k] for k in BASE_PARAMETERS})
    elif isinstance(spec, PhysicsSpec):
        sim, model, setup = spec.prepare(experiment, params)
        if setup is not None:
            raise ValueError(f"{spec.name}: a compliant clamp cannot follow an unloading path")
    else:
        raise TypeError(f"{getattr(spec, 'name', spec)!r} cannot follow an unloading path")
    solver = PathSolver(model, experiment.reduction(), options)
    return _solve_history(solver, displacements, None, experiment.name, sensitivities)


def read_history(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(displacement, time)`` of a history CSV (``displacement_mm``, optional ``time_s``).

    Raises
    ------
    RecordingError
        Naming the file and line of the first problem.
    """
    from .experiments.validation import TIME_COLUMN, Problem, RecordingError, read_table

    P: list[Problem] = []
    got = read_table(Path(path), ("displacement_mm",), P, optional=(TIME_COLUMN,))
    if got is None:
        raise RecordingError(P)
    lines, a = got
    t = a[:, 1].copy() if a.shape[1] > 1 else None
    if t is not None:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0])
            raise RecordingError(
                [
                    Problem(
                        str(path),
                        f"column {TIME_COLUMN}: {t[k + 1]:g} s after {t[k]:g} s "
                        "(time must increase strictly)",
                        line=int(lines[k + 1]),
                    )
                ]
            )
    return a[:, 0].copy(), t
