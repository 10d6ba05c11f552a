"""Sensitivity of the cost: loss surfaces (paper Fig. 9), profiles, train/test.

The paper evaluates ``K`` on a grid of ±30 % around its optimum β*: over
``(k_r1, k_r2)`` at fixed ``k_e``, and over ``k_e`` alone.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..experiments.recordings import DataSet
from ..io.atomic import write_csv
from ..io.serial import save_json
from .evaluator import Evaluator
from .optimize import fit
from .parameters import Parameters
from .result import FitResult

FORMAT = "bipanto-loss-surface/1"


@dataclass
class LossSurface:
    """``K`` on a grid around ``center``.

    Attributes
    ----------
    center
        All parameter values at the grid centre.
    span
        Relative half width (0.3: ±30 %).
    pair
        The two parameters of the surface (``x``, ``y``).
    x, y : (n,)
        Their grid values.
    cost : (n, n)
        ``cost[i][j] = K(x[i], y[j])`` with the other parameters at ``center``
        (``inf`` where a path failed).
    line
        The parameter of the 1-D curve.
    line_values, line_cost : (n,)
        ``K`` along ``line`` with the others at ``center``.
    per_experiment
        Name -> ``(n, n)`` ``K_i`` on the surface.
    """

    center: dict[str, float]
    span: float
    pair: tuple[str, str]
    x: list[float]
    y: list[float]
    cost: list[list[float]]
    line: str
    line_values: list[float]
    line_cost: list[float]
    per_experiment: dict[str, list[list[float]]] = field(default_factory=dict)

    def to_json(self, path: str | os.PathLike) -> None:
        """Write all fields as JSON (atomically)."""
        save_json(path, FORMAT, asdict(self))

    def to_csv(self, path: str | os.PathLike) -> None:
        """Long-format CSV: one row per evaluated point (atomically)."""
        names = list(self.center)
        rows: list[list] = [["kind", *names, "K"]]
        for i, xv in enumerate(self.x):
            for j, yv in enumerate(self.y):
                p = {**self.center, self.pair[0]: xv, self.pair[1]: yv}
                rows.append(
                    ["surface", *[f"{p[n]:.10g}" for n in names], f"{self.cost[i][j]:.10g}"]
                )
        for v, k in zip(self.line_values, self.line_cost):
            p = {**self.center, self.line: v}
            rows.append(["line", *[f"{p[n]:.10g}" for n in names], f"{k:.10g}"])
        write_csv(path, rows)


def grid_values(center: float, span: float, n: int) -> np.ndarray:
    """``n`` values from ``center·(1−span)`` to ``center·(1+span)``."""
    if not (0 < span < 1 and n >= 2):
        raise ValueError(f"need 0 < span < 1 and n >= 2, got span={span}, n={n}")
    return center * np.linspace(1 - span, 1 + span, n)


def _evaluate_batched(ev: Evaluator, plist: list[dict], batch: int):
    """Evaluations in batches (each batch is checkpointed before the next starts)."""
    out = []
    for k in range(0, len(plist), batch):
        out += ev.evaluate_many(plist[k : k + batch])
    return out


def loss_surface(
    ev: Evaluator,
    center: Mapping[str, float],
    span: float = 0.3,
    n: int = 9,
    pair: tuple[str, str] = ("k_r1", "k_r2"),
    line: str = "k_e",
    batch: int = 4,
) -> LossSurface:
    """``K`` over ``pair`` (others at ``center``) and over ``line`` (paper Fig. 9).

    ``n×n + n`` evaluations, sent to the evaluator's executor ``batch`` points
    at a time: serially, on processes or on Dask (``Evaluator(..., executor=
    make_executor(workers, dask))`` with ``dask="local"`` for a ``LocalCluster``
    or a scheduler address). Each point is a deterministic set of solves, so the
    surface is bit-identical on every executor; with a checkpoint on the
    evaluator, finished batches are replayed on a rerun.
    """
    center = {k: float(v) for k, v in center.items()}
    xs, ys = grid_values(center[pair[0]], span, n), grid_values(center[pair[1]], span, n)
    ls = grid_values(center[line], span, n)
    pts = [{**center, pair[0]: a, pair[1]: b} for a in xs for b in ys]
    pts += [{**center, line: v} for v in ls]
    evs = _evaluate_batched(ev, pts, batch)
    grid, curve = evs[: n * n], evs[n * n :]
    per = {
        name: [[grid[i * n + j].costs[name] for j in range(n)] for i in range(n)]
        for name in ev.experiments
    }
    return LossSurface(
        center,
        span,
        tuple(pair),
        xs.tolist(),
        ys.tolist(),
        [[grid[i * n + j].cost for j in range(n)] for i in range(n)],
        line,
        ls.tolist(),
        [e.cost for e in curve],
        per,
    )


@dataclass
class Profile:
    """``K`` along one parameter.

    Attributes
    ----------
    name
        The parameter.
    values, cost : (n,)
        Its values and the cost there.
    optimised
        Whether the other parameters were re-fitted at each value (profile
        in the likelihood sense) or held at the centre (a slice).
    others
        Re-fitted values of the other parameters per point (``optimised`` only).
    """

    name: str
    values: list[float]
    cost: list[float]
    optimised: bool
    others: list[dict[str, float]] = field(default_factory=list)


def profiles(
    ev: Evaluator,
    center: Mapping[str, float],
    span: float = 0.3,
    n: int = 9,
    names: Sequence[str] | None = None,
    optimise: bool = False,
) -> dict[str, Profile]:
    """Cost profiles of each parameter (slices, or re-optimised by least squares)."""
    names = list(names or ev.names)
    out = {}
    for name in names:
        vals = grid_values(float(center[name]), span, n)
        if not optimise:
            evs = ev.evaluate_many([{**center, name: v} for v in vals])
            out[name] = Profile(name, vals.tolist(), [e.cost for e in evs], False)
            continue
        costs, others = [], []
        for v in vals:
            r = fit(
                ev.dataset,
                "least-squares",
                Parameters.for_spec(ev.spec, {**center, name: v}, fixed=(name,)),
                spec=ev.spec,
                settings=ev.settings,
            )
            costs.append(r.cost)
            others.append({k: x for k, x in r.values.items() if k != name})
        out[name] = Profile(name, vals.tolist(), costs, True, others)
    return out


def train_test(
    dataset: DataSet, train: Sequence[str], method: str = "least-squares", **kwargs
) -> FitResult:
    """Fit on ``train`` and predict the other experiments (``FitResult.test``)."""
    unknown = [n for n in train if n not in dataset.names]
    if unknown:
        raise ValueError(
            f"train: unknown experiment(s) {', '.join(unknown)} "
            f"(data set has {', '.join(dataset.names)})"
        )
    if set(train) == set(dataset.names):
        raise ValueError("train uses every experiment; nothing is left to predict")
    return fit(dataset, method, train=list(train), **kwargs)


def leave_one_out(
    dataset: DataSet, method: str = "least-squares", **kwargs
) -> dict[str, FitResult]:
    """For each experiment: fit on the others and predict it."""
    return {
        n: train_test(dataset, [m for m in dataset.names if m != n], method, **kwargs)
        for n in dataset.names
    }
