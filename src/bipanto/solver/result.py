"""Results of a path solve and the solver's typed error."""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field

import numpy as np

from ..io.atomic import write_text


@dataclass
class PathResult:
    """Equilibria along a displacement path.

    Attributes
    ----------
    displacement : (n,) mm
        Load parameter at each recorded equilibrium.
    force : (n,) N
        Reported force ``dE*/du`` (sum over driven dofs of the internal force
        along the driving direction).
    positions : (n, n_nodes, 2) mm
        Node positions.
    energy : (n,) N·mm
        Total stored energy.
    iterations : (n,) int
        Newton iterations spent to reach each equilibrium (all sub-steps).
    residual : (n,) N
        Final residual ``‖r‖∞``.
    cuts : (n,) int
        Step halvings spent on each interval.
    rotations : (n, n_rigid) rad
        Rigid-body rotation angles.
    residual_history : list of lists
        ``‖r‖∞`` at every Newton iteration, per recorded equilibrium.
    min_eigenvalue : (n,) N/mm or None
        Smallest-magnitude eigenvalue of the reduced tangent (stability monitor).
    force_sensitivity : dict name -> (n,) or None
        ``dF/dp`` for every stiffness parameter (implicit differentiation).
    position_sensitivity : dict name -> (n, n_nodes, 2) or None
        ``dx/dp`` of all nodes.
    complete : bool
        False when the solver stopped before the last requested displacement.
    message : str
        Why it stopped, when it stopped early.
    requested : (n_requested,) mm
        The path that was asked for.
    experiment : str
        Experiment name.
    params : dict
        Parameters used.
    extras : dict name -> (n, ...) array
        Further per-state outputs: ``"translations"`` (amplitudes of
        :class:`~bipanto.constraints.Translating` sets, mm) and whatever model
        extensions add (e.g. ``"specimen_displacement"``).
    control : str
        ``"displacement"`` or ``"arc-length"`` (then ``displacement`` may turn back).
    arc_length : (n,) mm or None
        Arc length of each state along the path (arc-length control).
    negative_eigenvalues : (n,) int or None
        Inertia of the reduced tangent at each state: its number of negative
        eigenvalues (0: stable; -1: not known for this state).
    critical_points : list of CriticalPoint
        Located limit points, bifurcations and force extrema (arc-length control).
    """

    displacement: np.ndarray
    force: np.ndarray
    positions: np.ndarray
    energy: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    cuts: np.ndarray
    rotations: np.ndarray
    residual_history: list[list[float]] = field(default_factory=list)
    min_eigenvalue: np.ndarray | None = None
    force_sensitivity: dict[str, np.ndarray] | None = None
    position_sensitivity: dict[str, np.ndarray] | None = None
    complete: bool = True
    message: str = ""
    requested: np.ndarray | None = None
    experiment: str = ""
    params: dict[str, float] = field(default_factory=dict)
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    control: str = "displacement"
    arc_length: np.ndarray | None = None
    negative_eigenvalues: np.ndarray | None = None
    critical_points: list = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        """Number of recorded equilibria."""
        return int(self.displacement.shape[0])

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write ``displacement_mm,force_N`` rows (atomically)."""
        buf = io.StringIO()
        buf.write("displacement_mm,force_N\n")
        for u, f in zip(self.displacement, self.force):
            buf.write(f"{u:.10g},{f:.10g}\n")
        write_text(path, buf.getvalue())

    def summary(self) -> dict[str, object]:
        """JSON-ready summary (no per-node data)."""
        return {
            "experiment": self.experiment,
            "params": dict(self.params),
            "complete": self.complete,
            "message": self.message,
            "steps": self.n_steps,
            "displacement_mm": self.displacement.tolist(),
            "force_N": self.force.tolist(),
            "newton_iterations": self.iterations.tolist(),
            "step_cuts": self.cuts.tolist(),
            "control": self.control,
            **(
                {"negative_eigenvalues": self.negative_eigenvalues.tolist()}
                if self.negative_eigenvalues is not None
                else {}
            ),
            **(
                {"critical_points": [c.summary() for c in self.critical_points]}
                if self.critical_points
                else {}
            ),
        }

    def to_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`summary` as JSON (atomically)."""
        write_text(path, json.dumps(self.summary(), indent=2) + "\n")

    def report(self) -> str:
        """Short human-readable summary."""
        lines = [f"experiment {self.experiment or '?'}: {self.n_steps} equilibria"]
        if self.n_steps:
            lines.append(
                f"  u = {self.displacement[0]:.4g} … {self.displacement[-1]:.4g} mm, "
                f"F = {self.force[0]:.4g} … {self.force[-1]:.4g} N, "
                f"max |F| = {np.abs(self.force).max():.4g} N"
            )
            lines.append(
                f"  Newton iterations {int(self.iterations.sum())} "
                f"(max {int(self.iterations.max())} per state), step cuts {int(self.cuts.sum())}"
            )
        if self.negative_eigenvalues is not None and self.n_steps:
            unstable = int(np.count_nonzero(self.negative_eigenvalues > 0))
            lines.append(f"  unstable states (negative tangent eigenvalues): {unstable}")
        for c in self.critical_points:
            lines.append(
                f"  {c.kind} at u = {c.displacement:.6g} mm, F = {c.force:.6g} N "
                f"(after state {c.step})"
            )
        if not self.complete:
            lines.append(f"  INCOMPLETE: {self.message}")
        return "\n".join(lines)


class ConvergenceError(RuntimeError):
    """Newton's method failed for good along a path.

    Attributes
    ----------
    displacement : float
        Last converged load parameter, mm.
    attempted : float
        Load parameter at which the last attempt failed, mm.
    residual : float
        Residual ``‖r‖∞`` of that attempt, N.
    result : PathResult
        The converged part of the path.
    """

    def __init__(
        self,
        message: str,
        displacement: float,
        attempted: float,
        residual: float,
        result: PathResult | None = None,
    ) -> None:
        super().__init__(message)
        self.displacement = displacement
        self.attempted = attempted
        self.residual = residual
        self.result = result
