"""Results of the sweeps: :class:`MultiStartResult` and :class:`BootstrapResult`.

Both write JSON and CSV atomically. The JSON holds only what the inputs and
the seed determine, plus wall times (keys ``wall_s``) and the executor
description: two runs of the same command give the same file apart from the
wall times, whether they ran serially, on processes, on Dask, or resumed
from a checkpoint.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import ClassVar

from ..io.atomic import write_csv
from ..io.serial import json_ready, save_json
from .result import FitResult

MULTISTART_FORMAT = "bipanto-multistart/1"
BOOTSTRAP_FORMAT = "bipanto-bootstrap/1"
#: percentiles reported by the bootstrap (95 % and ±1σ-equivalent intervals, median)
PERCENTILES = (2.5, 16.0, 50.0, 84.0, 97.5)


#: per-fit run statistics: they depend on checkpoint replays, not on the inputs
RUN_STATISTICS = ("solves", "replayed", "wall_s", "workers")


def fit_record(fit: FitResult) -> dict:
    """``fit.to_dict()`` without run statistics (solves, replays, wall times, workers)."""
    d = {k: v for k, v in fit.to_dict().items() if k not in RUN_STATISTICS}
    d["history"] = [
        {k: v for k, v in h.items() if k not in ("replayed", "wall_s")} for h in d["history"]
    ]
    return d


def _g(v: float) -> str:
    return f"{v:.10g}" if isinstance(v, (int, float)) else str(v)


class SweepFile:
    """What both sweep results share: a JSON file with a format tag and a CSV table."""

    FORMAT: ClassVar[str] = ""

    def save(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dict` as JSON (atomically)."""
        save_json(path, self.FORMAT, self.to_dict())

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write :meth:`table` as CSV (atomically)."""
        write_csv(path, self.table())

    def run_info(self) -> dict:
        """Where the sweep's data, model and cost settings came from and where it ran."""
        keys = ("dataset", "spec", "settings", "executor", "wall_s")
        return {k: getattr(self, k) for k in keys}


@dataclass
class MultiStartResult(SweepFile):
    """Fits from random starts around a centre (:func:`~.sweeps.multistart`).

    Attributes
    ----------
    method : str
        Optimiser of every fit.
    seed : int
        Start ``k`` is drawn from ``numpy.random.default_rng([seed, k])``.
    box : float
        Varied parameters were drawn log-uniformly in ``[centre/box, centre·box]``.
    center : dict of str to float
        Centre of the box (all parameters; fixed ones stay there).
    varied : list of str
        Varied parameters.
    starts : list of dict
        Start values of every fit (all parameters).
    fits : list of FitResult or None
        The fit from each start (``None``: it could not start, see ``errors``). Their
        run statistics (``solves``, ``replayed``, wall times) depend on checkpoint
        replays and are left out of :meth:`to_dict`.
    errors : list of str
        Why a fit could not start (empty string otherwise).
    wall : list of float
        Wall time of each fit, s.
    best : int or None
        Index of the fit with the lowest cost (``None``: no fit finished).
    minima : list of dict
        Distinct end points, best first: ``{"params", "cost", "starts"}`` with
        the indices of the starts that reached it.
    dataset, spec, settings, executor : str, str, dict, str
        What was fitted, with which model and cost settings, where it ran.
    wall_s : float
        Wall time of the whole sweep, s.
    """

    method: str
    seed: int
    box: float
    center: dict[str, float]
    varied: list[str]
    starts: list[dict[str, float]]
    fits: list[FitResult | None]
    errors: list[str]
    wall: list[float]
    best: int | None
    minima: list[dict] = field(default_factory=list)
    dataset: str = ""
    spec: str = "baseline"
    settings: dict = field(default_factory=dict)
    executor: str = "serial"
    wall_s: float = math.nan
    FORMAT: ClassVar[str] = MULTISTART_FORMAT

    @property
    def n_starts(self) -> int:
        """Number of starts."""
        return len(self.starts)

    @property
    def best_fit(self) -> FitResult | None:
        """The fit with the lowest cost."""
        return None if self.best is None else self.fits[self.best]

    def rows(self) -> list[dict]:
        """One JSON-ready summary per start."""
        out = []
        for k, (s, f, e, w) in enumerate(zip(self.starts, self.fits, self.errors, self.wall)):
            row = {
                "index": k,
                "start": s,
                "params": None,
                "cost": math.inf,
                "success": False,
                "message": e,
                "evaluations": 0,
                "stderr": {},
                "wall_s": w,
                "error": e,
            }
            if f is not None:
                row.update(
                    params=f.values,
                    cost=f.cost,
                    success=f.success,
                    message=f.message,
                    evaluations=f.evaluations,
                    stderr=f.stderr,
                )
            out.append(row)
        return out

    def to_dict(self) -> dict:
        """JSON-ready dictionary (non-finite numbers as strings)."""
        best = self.best_fit
        d = {
            "format": MULTISTART_FORMAT,
            "method": self.method,
            "seed": self.seed,
            "n_starts": self.n_starts,
            "box": self.box,
            "center": self.center,
            "varied": self.varied,
            "best": self.best,
            "best_params": best.values if best else None,
            "best_cost": best.cost if best else math.inf,
            "minima": self.minima,
            "starts": self.rows(),
            "best_fit": fit_record(best) if best else None,
            **self.run_info(),
        }
        return json_ready(d)

    def table(self) -> list[list]:
        """CSV rows, one per start: start values, end values, cost, status (header first)."""
        names = list(self.center)
        head = ["index", *[f"start_{n}" for n in names], *names, "K", "success", "evaluations"]
        out = [head + ["minimum"]]
        where = {k: m for m, mi in enumerate(self.minima) for k in mi["starts"]}
        for r in self.rows():
            end = r["params"] or {}
            out.append(
                [
                    r["index"],
                    *[_g(r["start"][n]) for n in names],
                    *[_g(end.get(n, math.nan)) for n in names],
                    _g(r["cost"]),
                    int(bool(r["success"])),
                    r["evaluations"],
                    where.get(r["index"], ""),
                ]
            )
        return out

    def report(self) -> str:
        """Human-readable summary."""
        ok = sum(1 for f in self.fits if f is not None and f.success)
        lines = [
            f"multi-start ({self.method}, {self.n_starts} starts, seed {self.seed}, box "
            f"×/÷{self.box:g} around "
            + ", ".join(f"{k}={v:.4g}" for k, v in self.center.items())
            + f"): "
            f"{ok} converged, {sum(1 for e in self.errors if e)} could not start"
        ]
        for m, mi in enumerate(self.minima):
            pv = ", ".join(f"{k}={v:.5g}" for k, v in mi["params"].items() if k in self.varied)
            lines.append(
                f"  minimum {m}: K = {mi['cost']:.6g} at {pv}  (reached from "
                f"{len(mi['starts'])} start(s))"
            )
        if self.best is not None:
            lines.append(f"  best: start {self.best}, K = {self.fits[self.best].cost:.6g}")
        lines.append(f"  {self.wall_s:.1f} s on {self.executor}")
        return "\n".join(lines)


@dataclass
class BootstrapResult(SweepFile):
    """Parametric bootstrap of a fit (:func:`~.sweeps.bootstrap`).

    Attributes
    ----------
    method : str
        Optimiser of every refit.
    seed : int
        Replicate ``b`` draws its noise from ``numpy.random.default_rng([seed, b])``.
    n : int
        Replicates.
    noise : str
        ``"estimated"`` (each record's own noise level) or ``"sigma"`` (one given σ).
    noise_N : dict of str to float
        σ of the Gaussian force noise added to each experiment's curve, N.
    params : dict of str to float
        The parameters whose model curves were resampled (the fitted values).
    varied : list of str
        Refitted parameters.
    samples : list of dict or None
        Refitted values of the varied parameters per replicate (``None``: the
        refit could not start).
    costs : list of float
        Cost of each refit on its replicate.
    success, evaluations, errors, wall : list
        Optimiser status, evaluations, error message and wall time (s) per replicate.
    mean, std : dict of str to float
        Mean and standard deviation (ddof = 1) over the usable replicates.
    percentiles : dict of str to dict
        ``"2.5"``, ``"16"``, ``"50"``, ``"84"``, ``"97.5"`` -> parameter values.
    correlation : list of list of float
        Correlation matrix of the replicates (order of ``varied``).
    stderr : dict of str to float
        Jacobian (linearised) standard errors at ``params`` for the same noise.
    ratio : dict of str to float
        ``std / stderr``: ≈ 1 where the linearisation holds.
    dataset, spec, settings, executor : str, str, dict, str
        What was fitted, with which model and cost settings, where it ran.
    wall_s : float
        Wall time of the whole bootstrap, s.
    """

    method: str
    seed: int
    n: int
    noise: str
    noise_N: dict[str, float]
    params: dict[str, float]
    varied: list[str]
    samples: list[dict[str, float] | None]
    costs: list[float]
    success: list[bool]
    evaluations: list[int]
    errors: list[str]
    wall: list[float]
    mean: dict[str, float]
    std: dict[str, float]
    percentiles: dict[str, dict[str, float]]
    correlation: list[list[float]]
    stderr: dict[str, float]
    ratio: dict[str, float]
    dataset: str = ""
    spec: str = "baseline"
    settings: dict = field(default_factory=dict)
    executor: str = "serial"
    wall_s: float = math.nan
    FORMAT: ClassVar[str] = BOOTSTRAP_FORMAT

    @property
    def used(self) -> list[int]:
        """Replicates entering the statistics (refit ran and its cost is finite)."""
        return [
            b
            for b, (s, k) in enumerate(zip(self.samples, self.costs))
            if s is not None and isinstance(k, (int, float)) and math.isfinite(k)
        ]

    def to_dict(self) -> dict:
        """JSON-ready dictionary (non-finite numbers as strings)."""
        reps = [
            {
                "index": b,
                "params": s,
                "cost": k,
                "success": ok,
                "evaluations": ne,
                "error": e,
                "wall_s": w,
            }
            for b, (s, k, ok, ne, e, w) in enumerate(
                zip(
                    self.samples, self.costs, self.success, self.evaluations, self.errors, self.wall
                )
            )
        ]
        d = {
            "format": BOOTSTRAP_FORMAT,
            "method": self.method,
            "seed": self.seed,
            "n": self.n,
            "noise": self.noise,
            "noise_N": self.noise_N,
            "params": self.params,
            "varied": self.varied,
            "used": len(self.used),
            "mean": self.mean,
            "std": self.std,
            "percentiles": self.percentiles,
            "correlation": self.correlation,
            "stderr_jacobian": self.stderr,
            "ratio_std_to_stderr": self.ratio,
            "replicates": reps,
            **self.run_info(),
        }
        return json_ready(d)

    def table(self) -> list[list]:
        """CSV rows, one per replicate: refitted values, cost, status (header first)."""
        out: list[list] = [["replicate", *self.varied, "K", "success", "evaluations"]]
        for b, (s, k, ok, ne) in enumerate(
            zip(self.samples, self.costs, self.success, self.evaluations)
        ):
            vals = [_g((s or {}).get(n, math.nan)) for n in self.varied]
            out.append([b, *vals, _g(k), int(bool(ok)), ne])
        return out

    def report(self) -> str:
        """Human-readable summary: spread of the refits against the Jacobian errors."""
        sig = ", ".join(f"{k} {v:.3g}" for k, v in self.noise_N.items())
        lines = [
            f"bootstrap ({self.method}, {self.n} replicates, seed {self.seed}, noise "
            f"{self.noise}: σ = {sig} N): {len(self.used)} refits used"
        ]
        for n in self.varied:
            lo, hi = self.percentiles["2.5"][n], self.percentiles["97.5"][n]
            lines.append(
                f"  {n:6s} = {self.params[n]:.6g}: bootstrap mean {self.mean[n]:.6g}, "
                f"std {self.std[n]:.3g} (Jacobian stderr {self.stderr[n]:.3g}, ratio "
                f"{self.ratio[n]:.3g}); 95 % interval [{lo:.5g}, {hi:.5g}]"
            )
        bad = [b for b, e in enumerate(self.errors) if e]
        if bad:
            lines.append(f"  {len(bad)} replicate(s) could not be refitted: {bad}")
        lines.append(f"  {self.wall_s:.1f} s on {self.executor}")
        return "\n".join(lines)
