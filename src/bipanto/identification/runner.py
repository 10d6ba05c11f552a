"""Sweeps of independent tasks (whole fits) on any executor, checkpointed per task.

A sweep is a list of ``(key, task)`` pairs. Finished tasks are stored in a
:class:`~bipanto.identification.checkpoint.ResultCheckpoint` as they complete
(in whatever order the executor finishes them) and replayed on a rerun, so a
killed sweep resumes with the same command. Every task is deterministic and
its result is stored and returned as the same JSON-ready record, so the
results are bit-identical whether a task ran now, in another process, on
Dask, or was replayed, and whatever the completion order.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..experiments.recordings import DataSet
from ..io.serial import round_trip
from ..modelspec import ModelSpec
from .checkpoint import ResultCheckpoint
from .cost import CostSettings
from .executors import Executor, completed
from .optimize import FitError, fit
from .parameters import Parameters


def run_tasks(
    keys: Sequence[str],
    tasks: Sequence[Any],
    fn: Callable[[Any], dict],
    executor: Executor,
    checkpoint: ResultCheckpoint | None = None,
    on_result: Callable[[int, dict, bool], None] | None = None,
) -> tuple[list[dict], int]:
    """Results of ``fn`` over ``tasks`` in task order, replaying finished ones.

    Parameters
    ----------
    keys : sequence of str
        Unique key of each task in the checkpoint.
    tasks : sequence
        Picklable tasks.
    fn : callable
        Top-level function ``task -> JSON-ready dict``.
    executor : Executor
        Where the tasks run.
    checkpoint : ResultCheckpoint, optional
        Finished results (replayed, and appended as tasks finish).
    on_result : callable, optional
        Called as ``on_result(index, record, replayed)`` for every task (progress bars).

    Returns
    -------
    results : list of dict
        One record per task, in task order.
    replayed : int
        Tasks taken from the checkpoint.
    """
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    out: list[dict | None] = [None] * len(tasks)
    todo = []
    for i, key in enumerate(keys):
        rec = checkpoint.get(key) if checkpoint is not None else None
        if rec is not None:
            out[i] = rec
            if on_result is not None:
                on_result(i, rec, True)
        else:
            todo.append(i)
    for j, rec in completed(executor, fn, [tasks[i] for i in todo]):
        i = todo[j]
        if checkpoint is not None:
            checkpoint.add(keys[i], rec)
            rec = checkpoint.get(keys[i])  # the stored (JSON round-tripped) record
        else:  # the same round trip, so results never depend on checkpointing
            rec = round_trip(rec)
        out[i] = rec
        if on_result is not None:
            on_result(i, rec, False)
    return out, len(tasks) - len(todo)  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class FitTask:
    """One complete fit, run serially wherever the task lands.

    Attributes
    ----------
    dataset : DataSet
        The recordings to fit.
    method : str
        ``"least-squares"`` or ``"nelder-mead"``.
    parameters : Parameters
        Start values, bounds and fixed flags.
    spec : ModelSpec
        Model specification.
    settings : CostSettings
        Cost settings.
    max_evaluations : int or None
        Evaluation budget.
    tolerances : dict or None
        Optimiser tolerances.
    checkpoint : str or None
        Evaluation checkpoint of this fit (only where the worker shares the
        caller's file system).
    restart : bool
        Ignore an existing evaluation checkpoint.
    """

    dataset: DataSet
    method: str
    parameters: Parameters
    spec: ModelSpec
    settings: CostSettings
    max_evaluations: int | None = None
    tolerances: Mapping[str, float] | None = None
    checkpoint: str | None = None
    restart: bool = False


def run_fit_task(task: FitTask) -> dict:
    """Run a :class:`FitTask`: ``{"fit": FitResult.to_dict() or None, "error": str}``.

    A fit that cannot start (:class:`~.optimize.FitError`, e.g. the model fails
    at the start point) is a result with ``fit = None``, not an exception.
    """
    t0 = time.perf_counter()
    try:
        res = fit(
            task.dataset,
            task.method,
            parameters=task.parameters,
            spec=task.spec,
            settings=task.settings,
            max_evaluations=task.max_evaluations,
            tolerances=task.tolerances,
            checkpoint=task.checkpoint,
            restart=task.restart,
        )
    except FitError as err:
        return {"fit": None, "error": str(err), "wall_s": time.perf_counter() - t0}
    return {"fit": res.to_dict(), "error": "", "wall_s": time.perf_counter() - t0}


def task_checkpoint(directory: Path | None, name: str, executor: Executor) -> str | None:
    """Path of a task's own evaluation checkpoint, when its worker can write there."""
    if directory is None or not getattr(executor, "local", False):
        return None
    directory.mkdir(parents=True, exist_ok=True)
    return str(directory / f"{name}.jsonl")


def sweep_fingerprint(
    kind: str,
    problem: Mapping,
    method: str,
    parameters: Parameters,
    max_evaluations: int | None,
    tolerances: Mapping | None,
    **extra: Any,
) -> dict:
    """What determines every task result of a sweep (checkpoint validity)."""
    limits = [
        {"name": p.name, "min": p.min, "max": p.max, "vary": p.vary, "log": p.log}
        for p in (parameters[n] for n in parameters)
    ]
    return {
        "sweep": kind,
        **dict(problem),
        "method": method,
        "limits": limits,
        "max_evaluations": max_evaluations,
        "tolerances": dict(tolerances or {}),
        **extra,
    }


def finite(v: Any) -> bool:
    """``v`` is a finite number (JSON's ``"nan"``/``"inf"`` strings are not)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_sweep_args(dataset: DataSet, n: int, seed: int) -> None:
    """Validate the arguments every sweep shares (``ValueError`` naming the argument)."""
    if len(dataset) == 0:
        raise ValueError("the data set has no recordings")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"the number of tasks must be an integer >= 1, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
