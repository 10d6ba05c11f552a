"""One simulation of one experiment, as a picklable task for any executor.

Workers build each experiment once (cache keyed by its build arguments) and
return only what the residuals need: forces along the path, positions of the
tracked vertices and their parameter derivatives; on request all node
positions at some states and what an ``inspect`` callable finds on the path
(e.g. the diagnosis's unphysical-state flags), computed in the worker.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..experiments import Experiment, build
from ..modelspec import ModelSpec
from ..solver.options import NewtonOptions
from ..solver.result import ConvergenceError

_EXPERIMENTS: dict[tuple, Experiment] = {}


def experiment_for(build_args: tuple) -> Experiment:
    """The experiment of ``build_args`` (built once per process)."""
    exp = _EXPERIMENTS.get(build_args)
    if exp is None:
        if len(_EXPERIMENTS) > 64:
            _EXPERIMENTS.clear()
        exp = _EXPERIMENTS[build_args] = build(*build_args)
    return exp


@dataclass(frozen=True, eq=False)
class Task:
    """Simulate one experiment along ``path`` at ``params``.

    Attributes
    ----------
    spec
        The model specification.
    build_args
        :func:`~bipanto.experiments.build` arguments of the experiment.
    params
        All parameters of ``spec``.
    path : (p,) mm
        Displacements.
    sensitivities
        Ask the spec for analytic derivatives (``"force"``: of the force only).
    options
        Newton options.
    shape_nodes, shape_index : (s,) int
        Node ids and path positions of the tracked vertices to return.
    keep : (k,) int
        Path positions whose node positions are returned.
    inspect
        Picklable ``inspect(experiment, result, n_path) -> dict`` run on the
        solved path (its output is :attr:`Simulated.extra`).
    """

    spec: ModelSpec
    build_args: tuple
    params: dict[str, float]
    path: np.ndarray
    sensitivities: bool | str = False
    options: NewtonOptions | None = None
    shape_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    shape_index: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    keep: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    inspect: Callable | None = None


@dataclass
class Simulated:
    """What a task returns.

    Attributes
    ----------
    force : (p,) N
        Machine force along the path (NaN beyond the last converged state).
    shape_xy : (s, 2) mm
        Simulated positions of the tracked vertices (NaN where not reached).
    dforce : dict name -> (p,)
        Analytic ``dF/dp`` the spec provided.
    dshape : dict name -> (s, 2)
        Analytic position derivatives at the tracked vertices.
    complete : bool
        Whether the whole path converged.
    message : str
        Solver message when incomplete.
    wall_s : float
        Time of the solve, s.
    positions : (k, n_nodes, 2) mm
        Node positions at the ``keep`` states (NaN where not reached).
    extra : dict
        What ``inspect`` returned.
    """

    force: np.ndarray
    shape_xy: np.ndarray
    dforce: dict[str, np.ndarray]
    dshape: dict[str, np.ndarray]
    complete: bool
    message: str
    wall_s: float
    positions: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def run_task(task: Task) -> Simulated:
    """Solve one task (top-level function: picklable for process pools and Dask)."""
    exp = experiment_for(task.build_args)
    t0 = time.perf_counter()
    message = ""
    path = np.asarray(task.path, float)
    try:
        if path.size > 1 and np.any(np.diff(path) < 0) and not getattr(task.spec, "history", False):
            # a path that reverses is a loading–unloading history (paths with memory)
            from ..cyclic import simulate_spec_history

            simulate = partial(simulate_spec_history, task.spec)
        else:
            simulate = task.spec.simulate
        res = simulate(exp, dict(task.params), path, task.sensitivities, task.options)
    except ConvergenceError as err:
        res, message = err.result, str(err)
    p, s = task.path.size, task.shape_nodes.size
    force = np.full(p, np.nan)
    xy = np.full((s, 2), np.nan)
    dforce: dict[str, np.ndarray] = {}
    dshape: dict[str, np.ndarray] = {}
    n = 0 if res is None else res.n_steps
    nn = exp.network.n_nodes
    positions = np.full((task.keep.size, nn, 2), np.nan)
    extra: dict = {}
    if res is not None and not res.complete:
        message = message or res.message
    if n:
        force[:n] = res.force
        ok = task.shape_index < n
        if s:
            xy[ok] = res.positions[task.shape_index[ok], task.shape_nodes[ok]]
        for name, v in (res.force_sensitivity or {}).items():
            dforce[name] = np.full(p, np.nan)
            dforce[name][:n] = v
        for name, v in (res.position_sensitivity or {}).items():
            dshape[name] = np.full((s, 2), np.nan)
            if s:
                dshape[name][ok] = v[task.shape_index[ok], task.shape_nodes[ok]]
        reached = task.keep < n
        positions[reached] = res.positions[task.keep[reached], :nn]
        if task.inspect is not None:
            extra = task.inspect(exp, res, p)
    complete = n == p
    if not complete and not message:
        message = f"{task.build_args[0]}: the solver stopped after {n} of {p} states"
    wall = time.perf_counter() - t0
    return Simulated(force, xy, dforce, dshape, complete, message, wall, positions, extra)
