"""Results of a fit: :class:`FitResult` (JSON round trip, written atomically)."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields

from ..io.serial import json_ready, load_json, restore, save_json
from .evaluator import Evaluation
from .parameters import Parameters
from .stats import FitStatistics

FORMAT = "bipanto-fit/1"


@dataclass
class ExperimentFit:
    """One experiment at the fitted parameters.

    Attributes
    ----------
    cost
        ``K_i = ½‖δ_i‖`` (eq. 20 for this experiment alone).
    u_mm, measured_N, simulated_N, residuals
        Cost displacements, interpolated record, simulated force and ``δ_ij``
        (20 values each for the paper's settings).
    f_max_N
        Largest measured |force|.
    shape_rms_mm
        RMS vertex position error of the full-field samples used (``None``: none).
    failed
        Solver message if the path did not converge.
    """

    cost: float
    u_mm: list[float]
    measured_N: list[float]
    simulated_N: list[float]
    residuals: list[float]
    f_max_N: float
    shape_rms_mm: float | None = None
    failed: str = ""

    @classmethod
    def from_evaluation(cls, ev: Evaluation, t) -> ExperimentFit:
        """Experiment ``t`` (a target of ``ev``'s evaluator) at ``ev``."""
        d = ev.residuals[t.name]
        n = t.u.size
        sim = ev.simulated[t.name] if ev.kind == "dense" else t.measured + d[:n] * t.f_max
        rms = None
        if d.size > n:
            rms = float(math.sqrt(float((d[n:] ** 2).mean()) * 2) * t.length / math.sqrt(t.weight))
        return cls(
            ev.costs[t.name],
            t.u.tolist(),
            t.measured.tolist(),
            sim.tolist(),
            d[:n].tolist(),
            t.f_max,
            rms,
            ev.failed.get(t.name, ""),
        )


@dataclass
class FitResult:
    """Outcome of :func:`~bipanto.identification.optimize.fit`.

    Attributes
    ----------
    method
        ``"nelder-mead"`` or ``"least-squares"``.
    params
        The fitted :class:`~.parameters.Parameters`: values (k_e N/mm, k_r1/k_r2
        N·mm/rad, extras), bounds, vary flags and standard errors;
        :attr:`values` gives ``name -> value``.
    start
        Start values.
    varied
        Names of the varied parameters.
    cost
        ``K`` (eq. 20) over the fitted experiments.
    per_experiment
        Name -> :class:`ExperimentFit` of the fitted experiments.
    evaluations
        Cost evaluations requested by the optimiser (including replayed ones
        and the final Jacobian evaluation).
    solves
        Path solves actually run (replayed evaluations cost none).
    replayed
        Evaluations taken from the checkpoint.
    wall_s
        Wall time, s.
    success, message
        Optimiser status and message.
    history
        One entry per evaluation: ``{"params", "cost", "replayed", "wall_s"}``.
    stderr, stderr_residual, correlation, noise_N, residual_ratio
        Uncertainty (see :class:`~bipanto.identification.stats.Uncertainty`);
        ``correlation`` is ordered as ``varied``.
    test
        Train/test split: ``{"experiments", "cost", "per_experiment"}`` of the
        experiments not fitted, predicted at ``params``; ``None`` without split.
    dataset, spec, settings, workers
        What was fitted, with which model and cost settings, where it ran.
    statistics
        χ², AIC, BIC, standard errors and hold-outs of a dense-χ² fit
        (:func:`~.stats.dense_statistics`; ``None`` for the paper cost).
    """

    method: str
    params: Parameters
    start: dict[str, float]
    varied: list[str]
    cost: float
    per_experiment: dict[str, ExperimentFit]
    evaluations: int
    solves: int
    replayed: int
    wall_s: float
    success: bool
    message: str
    history: list[dict] = field(default_factory=list)
    stderr: dict[str, float] = field(default_factory=dict)
    stderr_residual: dict[str, float] = field(default_factory=dict)
    correlation: list[list[float]] = field(default_factory=list)
    noise_N: dict[str, float] = field(default_factory=dict)
    residual_ratio: float = math.nan
    test: dict | None = None
    dataset: str = ""
    spec: str = "baseline"
    settings: dict = field(default_factory=dict)
    workers: str = "serial"
    statistics: FitStatistics | None = None

    @property
    def values(self) -> dict[str, float]:
        """``name -> fitted value`` of every parameter."""
        return self.params.values

    def to_dict(self) -> dict:
        """JSON-ready dictionary (non-finite numbers as strings)."""
        return {"format": FORMAT, **json_ready(asdict(self, dict_factory=_no_params))}

    @classmethod
    def from_dict(cls, d: dict) -> FitResult:
        """Inverse of :meth:`to_dict`."""
        known = {f.name for f in fields(cls)} | {"parameters"}
        kw = {k: restore(v) for k, v in d.items() if k in known}
        rows = kw.pop("parameters", None) or [
            {"name": k, "value": v, "min": -math.inf, "max": math.inf}
            for k, v in kw["params"].items()
        ]
        kw["params"] = Parameters.from_dict(rows)
        kw["per_experiment"] = {k: ExperimentFit(**v) for k, v in kw["per_experiment"].items()}
        if kw.get("statistics"):
            kw["statistics"] = FitStatistics(**kw["statistics"])
        if kw.get("test"):
            t = kw["test"]
            t["per_experiment"] = {k: ExperimentFit(**v) for k, v in t["per_experiment"].items()}
        return cls(**kw)

    def save(self, path: str | os.PathLike) -> None:
        """Write JSON atomically."""
        save_json(path, FORMAT, asdict(self, dict_factory=_no_params))

    @classmethod
    def load(cls, path: str | os.PathLike) -> FitResult:
        """Read a file written by :meth:`save`."""
        return cls.from_dict(load_json(path, FORMAT, "fit result"))

    def report(self) -> str:
        """Human-readable summary."""
        lines = [
            f"fit ({self.method}, model {self.spec}) of {', '.join(self.per_experiment)}:"
            f" K = {self.cost:.6g}"
        ]
        for n, v in self.values.items():
            se = self.stderr.get(n)
            tag = "" if n in self.varied else " (fixed)"
            err = f" ± {se:.3g}" if se is not None and math.isfinite(se) else ""
            lines.append(f"  {n:6s} = {v:.6g}{err}  (start {self.start.get(n, math.nan):.4g}){tag}")
        if self.residual_ratio > 2 and self.stderr_residual:
            lines.append(
                "  misfit exceeds the record noise (model error): residual-based "
                "stderr " + ", ".join(f"{k} ± {v:.3g}" for k, v in self.stderr_residual.items())
            )
        for n, e in self.per_experiment.items():
            extra = f", shape RMS {e.shape_rms_mm:.3g} mm" if e.shape_rms_mm is not None else ""
            lines.append(
                f"  {n}: K_i = {e.cost:.4g}, f_max = {e.f_max_N:.4g} N{extra}"
                + (f"  FAILED: {e.failed}" if e.failed else "")
            )
        if self.test:
            lines.append(
                f"  test prediction on {', '.join(self.test['experiments'])}: "
                f"K = {self.test['cost']:.4g}"
            )
        if len(self.varied) > 1 and self.correlation:
            i, j = max(
                ((i, j) for i in range(len(self.varied)) for j in range(i)),
                key=lambda ij: abs(_f(self.correlation[ij[0]][ij[1]])),
            )
            lines.append(
                f"  largest correlation {self.varied[i]}–{self.varied[j]}: "
                f"{_f(self.correlation[i][j]):+.3f}; residual/noise ratio "
                f"{self.residual_ratio:.3g}"
            )
        lines.append(
            f"  {self.evaluations} evaluations ({self.replayed} replayed), "
            f"{self.solves} path solves, {self.wall_s:.1f} s on {self.workers}; "
            f"{'converged' if self.success else 'NOT converged'}: {self.message}"
        )
        return "\n".join(lines)


def _no_params(items: list[tuple[str, object]]) -> dict:
    """``asdict`` factory: :class:`~.parameters.Parameters` as ``params`` (name -> value,
    what readers of the file use) and ``parameters`` (bounds, flags, errors)."""
    d = dict(items)
    if isinstance(d.get("params"), Parameters):
        p = d.pop("params")
        d = {"params": p.values, "parameters": p.to_dict(), **d}
    return d


def _f(v) -> float:
    return float(v)  # "nan" strings of a loaded result too
