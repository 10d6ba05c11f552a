"""Arc-length path following (Riks) through limit points, with a stability monitor.

The equilibria ``R(x, u) = 0`` of :class:`~bipanto.solver.newton.PathSolver`
(``x = (z, λ)``: reduced coordinates and multipliers, ``u`` the prescribed
displacement) form curves in ``(x, u)``. Displacement control parametrises
them by ``u`` and stops where ``u`` turns back (a snap-back of the force–
displacement curve). Here they are parametrised by the arc length ``s`` in
``(z, u)`` with weight ``ψ`` on ``u``::

    ‖Δz‖² + ψ² Δu² = Δs²

Each step predicts along the unit tangent ``t = (t_z, t_u)`` (from
``K_r t_x = -R_u t_u``, oriented like the previous one) and corrects on
the hyperplane ``t · (x - x_pred) = 0`` (Riks) by Newton's method on the
bordered system, which reuses the factorisation of ``K_r`` for two
right-hand sides::

    K_r a = -R,  K_r b = -R_u,  δu = -(N + t_z·a_z) / (t_z·b_z + ψ² t_u),  δx = a + δu b

(quadratically convergent: the exact Jacobian of the extended system). The
step length adapts to the Newton iterations spent (``√(target / its)``,
within ×½…×2) and halves on failure.

Every converged state is factorised afresh: its inertia (negative
eigenvalues of ``K_r``) is the stability verdict. Where the count changes,
the singular point is located by the Illinois variant of regula falsi on the
signed eigenvalue nearest zero (corrector solves at intermediate arc
lengths from the last state); where ``dF/ds`` changes sign, the force
extremum (the limit load under force control) likewise. At a bifurcation the
path can switch onto the crossing branch (predictor along the null vector).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .linear import Factorizer
from .newton import PathSolver
from .options import ArcLengthOptions
from .result import ConvergenceError, PathResult
from .stability import BIFURCATION_TOL, CriticalPoint, count_negative, smallest_eigenpair
from .state import State

log = logging.getLogger(__name__)


@dataclass
class _Point:
    """A converged state with its factorisation, tangent and stability data."""

    s: State
    solve: Callable
    A: object
    tz: np.ndarray  # unit tangent, reduced part (also multipliers appended)
    tu: float
    n_negative: int | None
    arc: float
    dF_ds: float


class ArcLengthSolver:
    """Riks arc-length continuation of the equilibria of a :class:`PathSolver`.

    Parameters
    ----------
    solver
        Provides the model, the reduction (constraints eliminated, rigid-body
        coordinates), Newton options (tolerances, ``max_iter``, linear solver).
    options
        Arc-length options.
    """

    def __init__(self, solver: PathSolver, options: ArcLengthOptions | None = None) -> None:
        if solver.single:
            # the bordered corrector uses its solves unrefined: double precision
            solver.single = False
            solver.factorizer = Factorizer(solver.opt.linear_solver)
        self.ps = solver
        self.opt = options or ArcLengthOptions()
        self.n_steps_tried = 0

    # -- pieces ---------------------------------------------------------------
    def _ru(self, s: State) -> np.ndarray:
        """``∂R/∂u`` at fixed ``(z, λ)``: ``[J^T (K + Σλg_qq) q_u; G_q q_u]``."""
        Kqu, gu = self.ps._load_tangent(s)
        ru = self.ps.red.JT(Kqu, s.w)
        return np.concatenate([ru, gu]) if s.c.size else ru

    def _dF(self, s: State, tz: np.ndarray, tu: float) -> float:
        """``dF/ds`` along the tangent: ``(K q_u) · (J t_z + q_u t_u)`` (+ multiplier part)."""
        red = self.ps.red
        Kqu, gu = self.ps._load_tangent(s)
        nz = red.nz
        dq = red.Jv(tz[:nz], s.w) + red.q_u * tu
        out = float(Kqu @ dq)
        if gu.size:
            out += float(gu @ tz[nz:])
        return out

    def _point(self, s: State, arc: float, t_prev: tuple[np.ndarray, float] | None) -> _Point:
        """Factorise at ``s``, get inertia and the unit tangent oriented like ``t_prev``."""
        ps, psi, nz = self.ps, self.opt.psi, self.ps.red.nz
        solve, A = ps._factor(s)
        neg = ps.factorizer.n_negative
        if neg is None and s.G is None:
            neg = count_negative(A, solve)
        b = -solve(self._ru(s))
        ps.n_solves += 1
        norm = math.sqrt(float(b[:nz] @ b[:nz]) + psi * psi)
        tz, tu = b / norm, 1.0 / norm
        if t_prev is not None:
            if float(tz[:nz] @ t_prev[0][:nz]) + psi * psi * tu * t_prev[1] < 0:
                tz, tu = -tz, -tu
        return _Point(s, solve, A, tz, tu, neg, arc, self._dF(s, tz, tu))

    def _correct(self, p: _Point, ds: float, tz: np.ndarray | None = None, tu: float | None = None):
        """Riks corrector from ``p`` at arc step ``ds``; ``(ok, state, iterations, history)``."""
        ps, o, psi = self.ps, self.ps.opt, self.opt.psi
        nz = ps.red.nz
        tz = p.tz if tz is None else tz
        tu = p.tu if tu is None else tu
        x0 = np.concatenate([p.s.z, p.s.lam])
        xp = x0 + ds * tz
        up = p.s.u + ds * tu
        x, u = xp.copy(), up
        hist = []
        for it in range(o.max_iter + 1):
            s = ps._state(x[:nz], x[nz:], u)
            hist.append(s.res)
            if not np.isfinite(s.res):
                return False, s, it, hist
            if ps._converged(s):
                # branch-jump guard: the state must lie near the sphere of radius ds
                dist = math.sqrt(
                    float((x[:nz] - x0[:nz]) @ (x[:nz] - x0[:nz])) + psi**2 * (u - p.s.u) ** 2
                )
                if dist > self.opt.max_distance * abs(ds):
                    log.info("arc-length: converged %.3g away for a step of %.3g: cut", dist, ds)
                    return False, s, it, hist
                return True, s, it, hist
            if it == o.max_iter:
                break
            try:
                solve, _ = ps._factor(s)
                R = np.concatenate([s.r, s.c]) if s.c.size else s.r
                X = solve(np.column_stack([R, self._ru(s)]))
            except Exception as exc:  # singular or failed factorisation: cut the step
                log.info("arc-length corrector: %s", exc)
                return False, s, it, hist
            ps.n_solves += 1
            a, b = -X[:, 0], -X[:, 1]
            N = float(tz[:nz] @ (x[:nz] - xp[:nz])) + psi * psi * tu * (u - up)
            den = float(tz[:nz] @ b[:nz]) + psi * psi * tu
            if den == 0 or not np.isfinite(den):
                return False, s, it, hist
            du = -(N + float(tz[:nz] @ a[:nz])) / den
            x = x + a + du * b
            u = u + du
        return False, s, o.max_iter, hist

    # -- locating critical points -------------------------------------------
    def _eig(self, q: _Point) -> tuple[float, np.ndarray]:
        return smallest_eigenpair(q.A, q.solve if q.s.G is None else None)

    def _locate(self, p0: _Point, p1: _Point, ds: float, which: str):
        """Regula falsi (Illinois) on ``g(Δ)`` between ``p0`` (Δ = 0) and ``p1`` (Δ = ds).

        ``which``: ``"eig"`` (signed eigenvalue nearest zero) or ``"force"`` (``dF/ds``).
        Returns the located :class:`_Point` and its eigenpair, or ``None``.
        """

        def g(q: _Point) -> float:
            return self._eig(q)[0] if which == "eig" else q.dF_ds

        a, b = 0.0, ds
        ga, gb = g(p0), g(p1)
        if not (np.isfinite(ga) and np.isfinite(gb)) or ga * gb > 0:
            return None
        best = p1 if abs(gb) < abs(ga) else p0
        side = 0
        scale = max(abs(ga), abs(gb))
        for _ in range(self.opt.locate_iterations):
            c = (a * gb - b * ga) / (gb - ga) if gb != ga else 0.5 * (a + b)
            if not (min(a, b) < c < max(a, b)):
                c = 0.5 * (a + b)
            ok, s, _, _ = self._correct(p0, c)
            if not ok:
                c = 0.5 * (a + b)
                ok, s, _, _ = self._correct(p0, c)
                if not ok:
                    break
            q = self._point(s, p0.arc + c, (p0.tz, p0.tu))
            gc = g(q)
            best = q
            if abs(gc) <= self.opt.locate_tol * scale or abs(b - a) <= 1e-13 * abs(ds):
                break
            if gc * gb < 0:
                a, ga = b, gb
                b, gb = c, gc
                side = 0
            else:
                b, gb = c, gc
                ga = ga * 0.5 if side == -1 else ga  # Illinois: halve the stale end
                side = -1
        return best

    def _critical(self, p0: _Point, q: _Point, step: int, kind: str, n1) -> CriticalPoint:
        ps = self.ps
        red = ps.red
        lam, v = self._eig(q)
        mode = None
        align = float("nan")
        nz = red.nz
        if kind == "eig":
            ru = self._ru(q.s)[:nz]
            vz = v[:nz]
            align = abs(float(vz @ ru)) / max(
                float(np.linalg.norm(vz) * np.linalg.norm(ru)), 1e-300
            )
            kind = "bifurcation" if align < BIFURCATION_TOL else "limit point"
            m = red.Jv(vz, q.s.w).reshape(-1, 2)
            mode = m / max(float(np.abs(m).max()), 1e-300)
        else:
            kind = "force maximum" if p0.dF_ds > 0 else "force minimum"
        return CriticalPoint(
            kind=kind,
            displacement=float(q.s.u),
            force=ps.reaction(q.s),
            arc_length=float(q.arc),
            step=step,
            eigenvalue=lam,
            negative_before=p0.n_negative,
            negative_after=n1,
            mode=mode,
            positions=q.s.q.reshape(-1, 2).copy(),
            load_alignment=align,
            extras={"z": q.s.z.copy(), "vz": v[:nz].copy(), "lam": q.s.lam.copy()},
        )

    # -- the path -----------------------------------------------------------
    def solve(
        self,
        u_end: float,
        name: str = "",
        progress: Callable[[int], None] | None = None,
    ) -> PathResult:
        """Follow the equilibrium branch from the reference state until ``u`` reaches ``u_end``.

        Parameters
        ----------
        u_end
            Displacement (mm, ≠ 0) where the path ends; the last state is at
            exactly ``u_end`` (the first time the branch reaches it).
        name
            Experiment name for messages.
        progress
            Called with 1 after each recorded state.

        Returns
        -------
        PathResult
            States in path order (``displacement`` may decrease along snap-backs),
            with ``arc_length``, ``negative_eigenvalues`` and ``critical_points``.
        """
        ps, opt, red = self.ps, self.opt, self.ps.red
        u_end = float(u_end)
        if not (math.isfinite(u_end) and u_end != 0):
            raise ValueError(f"arc-length path needs a finite end displacement != 0, got {u_end}")
        ds = opt.ds if opt.ds is not None else abs(u_end) / 20.0
        ds_max = opt.ds_max if opt.ds_max is not None else 10.0 * ds
        ds_min = opt.ds_min if opt.ds_min is not None else 1e-8 * ds
        s0 = ps._state(red.z0(), np.zeros(ps.n_mult), 0.0)
        p = self._point(s0, 0.0, None)
        if p.tu * u_end < 0:
            p.tz, p.tu, p.dF_ds = -p.tz, -p.tu, -p.dF_ds
        rec: dict[str, list] = {k: [] for k in ("u", "F", "x", "E", "it", "res", "cuts", "rot")}
        rec.update({"tr": [], "hist": [], "arc": [], "neg": [], "eig": []})
        critical: list[CriticalPoint] = []
        switched = False
        complete, message = True, ""
        steps = 0

        def record(q: _Point, its: int, cuts: int, hist: list[float]) -> None:
            s = q.s
            if hasattr(ps.model, "commit"):  # history variables (plasticity), as solve_path
                ps.model.commit(s.q)
            ps.record_state(rec, s, its, cuts, hist)
            rec["arc"].append(q.arc)
            rec["neg"].append(-1 if q.n_negative is None else q.n_negative)
            if ps.opt.stability:
                rec["eig"].append(self._eig(q)[0])
            if progress is not None:
                progress(1)

        while True:
            if steps >= opt.max_steps:
                complete = False
                message = (
                    f"{name or 'path'}: arc-length stopped after {steps} steps at "
                    f"u = {p.s.u:.6g} mm before reaching {u_end:.6g} mm"
                )
                break
            cuts, its, hist = 0, 0, []
            while True:
                self.n_steps_tried += 1
                ok, s, it, hh = self._correct(p, ds)
                its += it
                hist.extend(hh)
                if ok:
                    break
                cuts += 1
                ds *= 0.5
                if abs(ds) < ds_min:
                    break
            if not ok:
                complete = False
                message = (
                    f"{name or 'path'}: arc-length corrector failed beyond u = {p.s.u:.6g} mm "
                    f"(arc length {p.arc:.6g} mm; step length fell below {ds_min:.3g} mm, "
                    f"residual {s.res:.3g} N)"
                )
                break
            q = self._point(s, p.arc + ds, (p.tz, p.tu))
            steps += 1
            # end of the path: the first crossing of u_end, landed on exactly
            if (q.s.u - u_end) * np.sign(u_end) >= 0 and (p.s.u - u_end) * np.sign(u_end) < 0:
                f = (u_end - p.s.u) / (q.s.u - p.s.u)
                x0 = np.concatenate([p.s.z, p.s.lam])
                x1 = np.concatenate([q.s.z, q.s.lam])
                xg = x0 + f * (x1 - x0)
                ok, s_end, it, hh, _ = ps.newton(xg[: red.nz], xg[red.nz :], u_end)
                if ok:
                    dist = math.sqrt(float((s_end.z - p.s.z) @ (s_end.z - p.s.z)))
                    q_end = self._point(s_end, p.arc + dist, (p.tz, p.tu))
                    self._events(p, q_end, f * ds, steps - 1, critical)
                    record(q_end, its + it, cuts, hist + hh)
                    break
            new = self._events(p, q, ds, steps - 1, critical)
            bif = [c for c in new if c.kind == "bifurcation"]
            if opt.switch_branch and not switched and bif:
                # the state past the bifurcation on the fundamental path is dropped; the
                # path goes on from the bifurcation point along its mode
                q = self._switch(bif[0], q)
                switched = True
            record(q, its, cuts, hist)
            # adapt the step to the work the corrector did
            factor = math.sqrt(opt.target_iterations / max(its, 1))
            ds = float(np.clip(ds * min(max(factor, 0.5), 2.0), -ds_max, ds_max))
            p = q
        n_nodes = red.n_dof // 2
        n = len(rec["u"])
        result = PathResult(
            displacement=np.asarray(rec["u"], float),
            force=np.asarray(rec["F"], float),
            positions=np.asarray(rec["x"], float).reshape(-1, n_nodes, 2),
            energy=np.asarray(rec["E"], float),
            iterations=np.asarray(rec["it"], dtype=np.int64),
            residual=np.asarray(rec["res"], float),
            cuts=np.asarray(rec["cuts"], dtype=np.int64),
            rotations=np.asarray(rec["rot"], float).reshape(n, len(red.rigid)),
            residual_history=rec["hist"],
            min_eigenvalue=np.asarray(rec["eig"], float) if ps.opt.stability else None,
            complete=complete,
            message=message,
            requested=np.array([u_end]),
            experiment=name,
            params=dict(ps.model.params),
            extras={"translations": np.asarray(rec["tr"], float).reshape(n, len(red.translating))}
            if red.translating
            else {},
            control="arc-length",
            arc_length=np.asarray(rec["arc"], float),
            negative_eigenvalues=np.asarray(rec["neg"], dtype=np.int64),
            critical_points=critical,
        )
        if not complete:
            if ps.opt.on_failure == "raise":
                raise ConvergenceError(message, p.s.u, p.s.u + ds * p.tu, s.res, result)
            warnings.warn(message, RuntimeWarning, stacklevel=2)
        return result

    def _events(self, p0: _Point, p1: _Point, ds: float, step: int, out: list) -> list:
        """Locate the critical points between two consecutive states; append to ``out``."""
        if not self.opt.locate:
            return []
        found = []
        n0, n1 = p0.n_negative, p1.n_negative
        if n0 is not None and n1 is not None and n0 != n1:
            q = self._locate(p0, p1, ds, "eig")
            if q is not None:
                found.append(self._critical(p0, q, step, "eig", n1))
        if p0.dF_ds * p1.dF_ds < 0:
            q = self._locate(p0, p1, ds, "force")
            if q is not None:
                found.append(self._critical(p0, q, step, "force", n1))
        for c in found:
            log.info("%s at u = %.8g mm, F = %.8g N", c.kind, c.displacement, c.force)
        out.extend(found)
        return found

    def _switch(self, c: CriticalPoint, q: _Point) -> _Point:
        """Step onto the branch crossing at bifurcation ``c``: the next tangent is its mode."""
        ps, nz = self.ps, self.ps.red.nz
        s = ps._state(c.extras["z"], c.extras["lam"], c.displacement)
        vz = np.asarray(c.extras["vz"], float)
        tz = np.concatenate([vz / np.linalg.norm(vz), np.zeros(s.lam.size)])
        pt = self._point(s, c.arc_length, None)
        # the critical state itself is singular: no events are sought from it
        pt.tz, pt.tu, pt.dF_ds, pt.n_negative = tz, 0.0, 0.0, None
        log.info("branch switching at u = %.8g mm along the buckling mode", c.displacement)
        del nz, q
        return pt
