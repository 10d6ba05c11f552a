"""Equilibria along any displacement history: unloading, reloading, cycles.

:meth:`~bipanto.solver.newton.PathSolver.solve_path` follows monotone paths.
A loading–unloading test needs more: the displacement reverses, and a model
with memory (elastoplastic springs, :mod:`bipanto.physics.plasticity`) must
update its history variables only at converged states. This module drives a
:class:`~bipanto.solver.newton.PathSolver`'s Newton iterations along an
arbitrary history with that protocol:

* a model with history exposes ``commit(q)``, ``history()`` and
  ``restore(state)`` (:class:`HistoryModel`); trial states never change it;
* every accepted (sub)step is committed; a failed attempt is simply retried
  with half the step from the last committed state (nothing to undo);
* a step that overshoots a target (the zero-force point of an unloading
  branch) is undone with ``restore``;
* Newton starts from an extrapolation of the branch's last converged states
  (quadratic through three; no factorisation for a tangent predictor); the
  first step after a reversal starts from the last equilibrium (a model with
  memory unloads with another tangent than it loaded).

:func:`cycle_history` solves the laboratory protocol: load to each level,
unload until the reaction crosses zero (found by regula falsi on the solver's
reaction), reload to the next level. Energies are in N·mm = mJ.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .linear import SingularTangentError
from .newton import PathSolver
from .result import ConvergenceError, PathResult

log = logging.getLogger(__name__)

#: default displacement step of a cycle path, mm (five levels to 50 mm: ~600 states)
CYCLE_STEP_MM = 0.5
#: the zero-force point of an unloading branch is found to this fraction of the level's force
ZERO_FORCE_RTOL = 1e-6


@runtime_checkable
class HistoryModel(Protocol):
    """A model with history variables (see module docstring)."""

    def commit(self, q: np.ndarray) -> None:
        """Accept the converged coordinates ``q``: update the history variables."""
        ...

    def history(self) -> Any:
        """A copy of the committed history variables."""
        ...

    def restore(self, state: Any) -> None:
        """Go back to a state from :meth:`history`."""
        ...


@dataclass(frozen=True)
class CycleEnergy:
    """Energies of one cycle (a loading branch and the unloading that follows), mJ.

    Attributes
    ----------
    peak_mm, peak_force_N
        Largest displacement of the cycle and the force there.
    residual_mm
        Displacement at the end of the cycle (zero force after unloading).
    work_mJ
        Work of the reaction over the cycle, ``∫ F du``.
    dissipated_mJ
        Energy dissipated during the cycle.
    stored_mJ
        Stored energy at the end of the cycle.
    """

    peak_mm: float
    peak_force_N: float
    residual_mm: float
    work_mJ: float
    dissipated_mJ: float
    stored_mJ: float


@dataclass
class HistoryResult(PathResult):
    """Equilibria along a displacement history (see :class:`~bipanto.solver.result.PathResult`).

    Attributes
    ----------
    time : (n,) s
        Time of each state: the history's own times, or the travelled
        displacement at 1 mm/s (pseudo-time).
    branch : (n,) int
        Branch of each state (0 = first loading; a reversal starts a new branch).
    stored_energy, dissipated_energy, work : (n,) mJ
        Stored energy, dissipation since the start and work of the reaction
        ``∫ F du`` (trapezoidal rule over the recorded states).
    cycles : list of CycleEnergy
        One per loading branch with the branch after it.
    """

    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    branch: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stored_energy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dissipated_energy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    work: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cycles: list[CycleEnergy] = field(default_factory=list)

    def to_csv(self, path) -> None:
        """Write ``time_s,displacement_mm,force_N`` rows (atomically; a valid force.csv)."""
        from ..io.atomic import write_text

        rows = "".join(
            f"{t:.10g},{u:.10g},{f:.10g}\n"
            for t, u, f in zip(self.time, self.displacement, self.force)
        )
        write_text(path, "time_s,displacement_mm,force_N\n" + rows)

    def summary(self) -> dict[str, object]:
        """JSON-ready summary with the time column and the energy per cycle."""
        out = super().summary()
        out["time_s"] = self.time.tolist()
        out["branch"] = self.branch.tolist()
        out["cycles"] = [vars(c) for c in self.cycles]
        return out

    def report(self) -> str:
        """:meth:`PathResult.report` plus one line per cycle."""
        lines = [super().report()]
        for i, c in enumerate(self.cycles):
            lines.append(
                f"  cycle {i + 1}: peak {c.peak_mm:.4g} mm ({c.peak_force_N:.4g} N), "
                f"residual {c.residual_mm:.4g} mm, work {c.work_mJ:.4g} mJ, "
                f"dissipated {c.dissipated_mJ:.4g} mJ, stored {c.stored_mJ:.4g} mJ"
            )
        return "\n".join(lines)


class _Walker:
    """Moves a solver's equilibrium along displacement targets, committing as it goes."""

    def __init__(self, solver: PathSolver, name: str, sensitivities: bool = False) -> None:
        self.solver = solver
        self.sensitivities = sensitivities
        self.dF: dict[str, float] = {}  # dF/dp at the current equilibrium
        self.model = solver.model
        self.has_history = isinstance(self.model, HistoryModel)
        self.name = name
        red = solver.red
        self.z = red.z0()
        self.lam = np.zeros(solver.n_mult)
        self.u = 0.0
        self.dz_du: np.ndarray | None = None  # slope at the reference state (first step)
        self.pts: list[tuple[float, np.ndarray]] = [(0.0, self.z)]  # states of this branch
        self.direction = 0  # sign of the last accepted step
        self.state = None  # last converged State
        self.travel = 0.0
        self.rec: dict[str, list] = {
            k: []
            for k in ("u", "F", "x", "E", "it", "res", "cuts", "rot", "tr", "hist", "t", "b")
            + ("S", "D", "dF")
        }
        self.branch = 0
        self.rec_dir = 0  # direction of the current recorded branch
        s0 = solver._state(self.z, self.lam, 0.0)
        self.state = s0
        try:  # slope at the reference state: the first step's predictor
            solve0, _ = solver._factor(s0)
            self.dz_du = solver._tangent_direction(s0, solve0)
        except SingularTangentError:
            self.dz_du = None

    # -- snapshots (for overshoot) ---------------------------------------------
    def snapshot(self) -> tuple:
        hist = self.model.history() if self.has_history else None
        return (hist, self.z, self.lam, self.u, list(self.pts), self.direction, self.state) + (
            self.travel,
            self.dF,
        )

    def rewind(self, snap: tuple) -> None:
        hist, self.z, self.lam, self.u, pts, self.direction, self.state, self.travel, self.dF = snap
        self.pts = list(pts)
        if self.has_history:
            self.model.restore(hist)

    # -- one target ------------------------------------------------------------
    def advance(self, ut: float) -> tuple[int, int, list[float]]:
        """Reach ``ut`` from the current equilibrium; returns (iterations, cuts, residuals)."""
        sv, o = self.solver, self.solver.opt
        h_full = ut - self.u
        h = h_full
        its, cuts, hist = 0, 0, []
        while abs(ut - self.u) > 1e-12 * max(1.0, abs(ut)):
            du = h if abs(ut - self.u) > abs(h) * (1 + 1e-12) else ut - self.u
            sign = 1 if du > 0 else -1
            guess = self._predict(self.u + du, sign)
            ok, s, it, hh, _ = sv.newton(guess, self.lam, self.u + du)
            its += it
            hist.extend(hh)
            if ok and guess is not self.z and o.max_correction > 0 and cuts < o.max_cuts:
                corr = float(np.abs(s.z - guess).max())
                incr = float(np.abs(guess - self.z).max())
                ok = corr <= o.max_correction * max(incr, 1e-300)
            if ok:
                self.travel += abs(du)
                if sign != self.direction and self.direction != 0:
                    self.pts = [(self.u, self.z)]  # a reversal starts a new branch
                self.pts = [*self.pts[-2:], (s.u, s.z)]
                self.z, self.lam, self.u, self.state = s.z, s.lam, s.u, s
                self.dz_du = None
                if self.sensitivities:
                    self._sensitivity(s)
                if self.has_history:
                    self.model.commit(s.q)
                self.direction = sign
                h = h * 2 if abs(2 * h) <= abs(h_full) else h_full
                continue
            cuts += 1
            h = du / 2
            log.info("%s: step cut at u = %.6g mm, new step %.3g mm", self.name, self.u + du, h)
            if cuts > o.max_cuts:
                msg = (
                    f"{self.name or 'history'}: Newton failed to converge beyond "
                    f"u = {self.u:.6g} mm (attempted u = {self.u + du:.6g} mm after "
                    f"{cuts - 1} step cuts; residual {s.res:.3g} N)"
                )
                raise ConvergenceError(msg, self.u, self.u + du, s.res, self.result(msg))
        return its, cuts, hist

    def _sensitivity(self, s) -> None:
        """``dF/dp`` at a converged step; a model with memory carries ``d(history)/dp`` on."""
        solve, _ = self.solver._factor(s)
        d = self.solver._sensitivities(s, solve)
        self.dF = {p: v[0] for p, v in d.items()}
        if hasattr(self.model, "commit_sensitivity"):
            self.model.commit_sensitivity(s.q, {p: v[1].ravel() for p, v in d.items()})

    def _predict(self, ut: float, sign: int) -> np.ndarray:
        """Start of Newton at ``ut``: extrapolation of this branch's converged states.

        Quadratic (Lagrange) through the last three states of the branch, linear
        through two; the first step of a branch starts from the last equilibrium
        (after a reversal a model with memory responds with another tangent),
        the first step of the path from the slope at the reference state.
        """
        if self.solver.opt.predictor == "none" or (self.direction and sign != self.direction):
            return self.z
        pts = self.pts
        if len(pts) == 1:
            return self.z if self.dz_du is None else self.z + (ut - self.u) * self.dz_du
        if len(pts) == 2:
            (u0, z0), (u1, z1) = pts
            return z1 + (ut - u1) * (z1 - z0) / (u1 - u0)
        (u0, z0), (u1, z1), (u2, z2) = pts
        l0 = (ut - u1) * (ut - u2) / ((u0 - u1) * (u0 - u2))
        l1 = (ut - u0) * (ut - u2) / ((u1 - u0) * (u1 - u2))
        l2 = (ut - u0) * (ut - u1) / ((u2 - u0) * (u2 - u1))
        return l0 * z0 + l1 * z1 + l2 * z2

    @property
    def force(self) -> float:
        return self.solver.reaction(self.state)

    def record(self, its: int, cuts: int, hist: list[float], t: float | None = None) -> None:
        s, r = self.state, self.rec
        if r["u"]:
            step = np.sign(s.u - r["u"][-1])
            if step != 0 and self.rec_dir != 0 and step != self.rec_dir:
                self.branch += 1
            if step != 0:
                self.rec_dir = int(step)
        self.solver.record_state(r, s, its, cuts, hist)
        r["t"].append(self.travel if t is None else t)
        r["b"].append(self.branch)
        r["dF"].append(self.dF)
        m = self.model
        r["S"].append(m.stored_energy(s.q) if hasattr(m, "stored_energy") else s.energy)
        r["D"].append(m.dissipated_energy() if hasattr(m, "dissipated_energy") else 0.0)

    def drop_last(self) -> None:
        """Forget the last recorded state (an overshoot that is solved again)."""
        for v in self.rec.values():
            v.pop()

    # -- result ------------------------------------------------------------------
    def result(self, message: str = "", requested=None) -> HistoryResult:
        r, red = self.rec, self.solver.red
        n = len(r["u"])
        u = np.asarray(r["u"], float)
        F = np.asarray(r["F"], float)
        work = np.r_[0.0, np.cumsum(0.5 * (F[1:] + F[:-1]) * np.diff(u))] if n else np.zeros(0)
        if n:  # the path starts at the stress-free reference (u = 0, F = 0)
            work = work + 0.5 * F[0] * u[0]
        res = HistoryResult(
            displacement=u,
            force=F,
            positions=np.asarray(r["x"], float).reshape(n, red.n_dof // 2, 2),
            energy=np.asarray(r["E"], float),
            iterations=np.asarray(r["it"], dtype=np.int64),
            residual=np.asarray(r["res"], float),
            cuts=np.asarray(r["cuts"], dtype=np.int64),
            rotations=np.asarray(r["rot"], float).reshape(n, len(red.rigid)),
            residual_history=list(r["hist"]),
            complete=not message,
            message=message,
            requested=None if requested is None else np.asarray(requested, float),
            experiment=self.name,
            params=dict(self.model.params),
            extras={"translations": np.asarray(r["tr"], float).reshape(n, len(red.translating))}
            if red.translating
            else {},
            time=np.asarray(r["t"], float),
            branch=np.asarray(r["b"], dtype=np.int64),
            stored_energy=np.asarray(r["S"], float),
            dissipated_energy=np.asarray(r["D"], float),
            work=work,
        )
        if self.sensitivities:
            res.force_sensitivity = {p: np.array([d[p] for d in r["dF"]]) for p in self.dF}
        res.cycles = cycle_energies(res)
        return res


def cycle_energies(res: HistoryResult) -> list[CycleEnergy]:
    """Energies of each loading branch together with the branch after it (if any)."""
    b = res.branch
    out = []
    if not b.size:
        return out
    prev_end = None  # last state of the previous cycle
    for first in np.flatnonzero(np.r_[True, np.diff(b) != 0]):
        if res.displacement[first] < (res.displacement[first - 1] if first else 0.0):
            continue  # an unloading branch: part of the cycle before it
        nxt = np.flatnonzero(b > b[first] + 1)
        last = int(nxt[0] - 1) if nxt.size else b.size - 1
        seg = slice(first, last + 1)
        k = first + int(np.argmax(res.displacement[seg]))
        W0 = res.work[prev_end] if prev_end is not None else 0.0
        D0 = res.dissipated_energy[prev_end] if prev_end is not None else 0.0
        out.append(
            CycleEnergy(
                float(res.displacement[k]),
                float(res.force[k]),
                float(res.displacement[last]),
                float(res.work[last] - W0),
                float(res.dissipated_energy[last] - D0),
                float(res.stored_energy[last]),
            )
        )
        prev_end = last
    return out


def solve_history(
    solver: PathSolver,
    displacements: Sequence[float] | np.ndarray,
    times: Sequence[float] | np.ndarray | None = None,
    name: str = "",
    sensitivities: bool = False,
) -> HistoryResult:
    """Equilibria at each displacement of an arbitrary history starting from u = 0.

    Parameters
    ----------
    solver
        Path solver of the model (a :class:`HistoryModel` keeps its memory).
    displacements
        Load parameters in time order, mm (any sign of the steps; repeats allowed).
    times
        Time of each state, s (default: travelled displacement at 1 mm/s).
    name
        Experiment name for messages.
    sensitivities
        Also ``force_sensitivity`` (``dF/dp`` per state): implicit differentiation
        of every converged (sub)step; a model with memory carries the
        derivatives of its history variables along (``commit_sensitivity``), so
        these are derivatives of the whole path.

    Raises
    ------
    ConvergenceError
        If Newton fails for good; ``.result`` holds the states reached.
    """
    u = check_history(displacements)
    if times is not None and np.shape(times) != u.shape:
        raise ValueError(f"times must have one value per displacement ({u.size})")
    w = _Walker(solver, name, sensitivities)
    for k, ut in enumerate(u):
        its, cuts, hist = w.advance(float(ut))
        w.record(its, cuts, hist, None if times is None else float(times[k]))
    return w.result(requested=u)


def cycle_history(
    solver: PathSolver,
    levels: Sequence[float] | np.ndarray,
    step: float = CYCLE_STEP_MM,
    name: str = "",
    zero_tol: float = ZERO_FORCE_RTOL,
) -> HistoryResult:
    """Load to each level, unload until the reaction crosses zero, reload to the next.

    Parameters
    ----------
    solver
        Path solver of the model.
    levels
        Peak displacements, mm, increasing and > 0 (e.g. ``[10, 20, 30, 40, 50]``).
    step
        Displacement step between recorded states, mm.
    name
        Experiment name for messages.
    zero_tol
        Tolerance of the zero-force point, relative to the level's force.

    Returns
    -------
    HistoryResult
        The recorded states; each unloading branch ends at the zero-force
        displacement (to ``zero_tol`` of the level's force), or at
        u = 0 when the force does not cross zero before (an elastic model).
    """
    lv = check_levels(levels)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step must be a positive number of mm, got {step!r}")
    w = _Walker(solver, name)
    for level in lv:
        start = w.u
        n = max(1, math.ceil((level - start) / step - 1e-9))
        for ut in start + (level - start) * np.arange(1, n + 1) / n:
            w.record(*w.advance(float(ut)))
        _unload_to_zero_force(w, step, zero_tol)
    return w.result(requested=lv)


def _unload_to_zero_force(w: _Walker, step: float, zero_tol: float) -> None:
    """Unload in steps of ``step`` until the reaction changes sign (regula falsi)."""
    F_peak = w.force
    sgn = 1.0 if F_peak >= 0 else -1.0
    ftol = zero_tol * abs(F_peak)
    while w.u > 0:
        before = w.snapshot()
        u0, F0 = w.u, sgn * w.force
        w.record(*w.advance(max(0.0, u0 - step)))
        F1 = sgn * w.force
        if F1 > ftol:
            continue
        if F1 >= -ftol:
            return
        # crossed zero between u0 (F0 > 0) and u1 (F1 < 0): undo and find the root
        u1 = w.u
        w.drop_last()
        lo, hi, Flo, Fhi = u1, u0, F1, F0
        side = 0
        for _ in range(30):
            ut = hi - Fhi * (hi - lo) / (Fhi - Flo)
            w.rewind(before)
            got = w.advance(ut)
            Ft = sgn * w.force
            if abs(Ft) <= ftol:
                w.record(*got)
                return
            # Illinois modification: halve the retained end's value if it repeats
            if Ft > 0:
                hi, Fhi = ut, Ft
                if side == 1:
                    Flo *= 0.5
                side = 1
            else:
                lo, Flo = ut, Ft
                if side == -1:
                    Fhi *= 0.5
                side = -1
            if hi - lo <= 1e-12 * max(1.0, hi):
                break
            if Ft > 0:
                before = w.snapshot()  # the root lies further down: continue from here
        w.record(*got)  # bracket collapsed to round-off: the closest state found
        return


def check_history(displacements) -> np.ndarray:
    """Validate a displacement history: 1-D, non-empty, finite (mm)."""
    try:
        u = np.asarray(displacements, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("the history must be a 1-D array of displacements (mm)") from None
    u = u.reshape(1) if u.ndim == 0 else u
    if u.ndim != 1 or u.size == 0:
        raise ValueError(f"the history must be a non-empty 1-D array, got shape {u.shape}")
    bad = np.flatnonzero(~np.isfinite(u))
    if bad.size:
        raise ValueError(f"history[{bad[0]}] is {u[bad[0]]}: displacements must be finite (mm)")
    return u


def check_levels(levels) -> np.ndarray:
    """Validate cycle levels: finite, > 0, strictly increasing (mm)."""
    lv = check_history(levels)
    if np.any(lv <= 0) or np.any(np.diff(lv) <= 0):
        raise ValueError(
            f"cycle levels must be positive and strictly increasing (mm), got {lv.tolist()}"
        )
    return lv
