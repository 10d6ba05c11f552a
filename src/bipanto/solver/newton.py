"""Newton–Raphson along a prescribed displacement path.

Equilibrium in reduced coordinates ``z`` (see :mod:`bipanto.constraints`)::

    r(z, u) = J(z)^T f(q(z, u)) (+ G^T λ) = 0,   g(q(z, u)) = 0

with the reduced tangent ``K_r = J^T K J + Σ f_i ∂²q_i/∂z²`` (+ multiplier
terms). Each recorded displacement is reached from the previous one with a
tangent predictor, Newton iterations with a residual line search, and step
halving on failure followed by re-growth.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..assembly import assemble_coo, assemble_vector, reduced_pattern
from ..constraints import Reduction
from ..elements.springs import ElementValues
from ..model import SpringModel
from .krylov import KrylovResult, pcg
from .linear import Factorizer, SingularTangentError
from .options import NewtonOptions
from .result import ConvergenceError, PathResult
from .stability import count_negative

log = logging.getLogger(__name__)

#: relative residual at which :meth:`PathSolver.refined_solve` accepts (a direct solve
#: of the A1 tangent reaches ~1e-16; sensitivities are compared with FD to 1e-8)
REFINE_TOL = 1e-13
#: a converged state whose load level exceeds the last one's by this factor is rejected
LEVEL_JUMP = 1e3
#: relative residual to which the predictor's slope is refined (a predictor needs no more)
SLOPE_TOL = 1e-10
#: an iterate's slope further than this fraction of the secant from it is refined
SLOPE_CHECK = 0.5
#: the same for large systems (:data:`LARGE_SYSTEM`), solved by CG: 1e-10 took CG 25 solves
#: on a 100×100-cell sheet's tangent where 1e-8 takes a few, and the predictor's start
#: residual is set by the extrapolation (≈ 1e-3 of the load level), not by the slope
LARGE_SLOPE_TOL = 1e-8
#: refinement solves before :meth:`PathSolver.refined_solve` factorises after all
REFINE_STEPS = 4
#: the same for the sensitivities (``patient``): a refactorisation also makes the next
#: step's chord try rebuild the old factor (a new PARDISO analysis, ~4 ms on A1), so slow
#: refinements (A1, B1: ×0.03 per solve, 6-7 solves of 0.1 ms) are let run
PATIENT_STEPS = 8
#: systems of at least this many reduced unknowns without multipliers (large sheets) take
#: the large-system strategy: predictor chosen by energy, energy line search, slopes by
#: CG on the converged tangent (see :meth:`PathSolver._large_guess`); a factorisation
#: costs ≈ 10 s there (300×300 cells, docs/benchmarks.md) and small systems stay as they were
LARGE_SYSTEM = 100_000
#: preconditioned CG solves (:mod:`.krylov`) before a refined solve of a large system
#: factorises after all
KRYLOV_MAXITER = 25
#: a large system's Newton correction by CG on its own tangent, preconditioned by the last
#: factorisation, is accepted when its linear residual is below this fraction of the
#: nonlinear one (inexact Newton); else, or after :data:`NEWTON_KRYLOV_MAXITER` solves,
#: the tangent is factorised
KRYLOV_FORCING = 1e-3
#: … raised to ``0.9 (r_k / r_{k-1})²`` up to this while the nonlinear residual contracts
#: slowly (Eisenstat–Walker: far from the solution a tight linear solve buys nothing; the
#: 300×300-cell steps with indefinite predictors factorised 3-4 times when CG had gained
#: 10× of the 1000× asked)
KRYLOV_FORCING_MAX = 0.1
NEWTON_KRYLOV_MAXITER = 12
#: the ``"quintic"`` predictor's slopes (see :meth:`PathSolver._exact_slope`) are corrected
#: by a one-sided difference of the residual along the path, at ``(z + ε dz/du, u + ε)``,
#: with ε this fraction of the reference geometry's extent. A1 (160 mm), a start 1e-3
#: off: the difference's error is 0.3 ε/mm (truncation) + 1.2e-11 mm/ε (round-off) of
#: ``A m + b``, least near ε = 5e-6 mm; corrected slopes within 2e-8 of the direct
#: solve's, as with central differences (which cost a second force evaluation). Not a
#: fraction of the step: a path of 1e-6 mm steps (a grip's slack) gave ε of 1e-12 mm
SLOPE_FD_STEP = 3e-8
#: a slope correction is followed by another while the error it leaves, estimated as the
#: correction times the contraction of the factorised iterate's Newton correction
#: (1e-7-1e-4 once the quintic runs, 1e-2 on the first step), exceeds this fraction of
#: the slope: one correction mid-path, two or three on the first steps
SLOPE_FD_AGAIN = 1e-8
#: the quintic (cubic) Hermite predictor extrapolates at most this many times its last
#: knot interval; a longer step drops knots down to the tangent (a step of 0.29 mm after
#: one of 0.01 mm took a chain of two bars onto its folded branch). A regular path has 1,
#: the re-growth after a step cut 2
HERMITE_REACH = 2.0
#: a quintic guess whose residual exceeds this fraction of its load level is compared
#: with the lower-order ones (cubic through two knots, tangent) and the one of least
#: residual taken: over large steps near a contact's onset (the open-world generator's
#: 14 mm steps between shape states) the quintic started at 5-100 times the load level
#: and failed after ten step cuts; mid-path on the presets it is 1e-6-1e-4
HERMITE_CHECK = 1e-2
#: the quintic predictor applies from this many reduced unknowns on: below, a
#: factorisation costs microseconds and the quintic saves nothing, and chains of a few
#: bars keep the cubic's tested behaviour at singular states (a compressed column's
#: exact straight-branch guess lands on its zero-length bars)
QUINTIC_MIN = 200
#: CG solves before its rate may stop it early (:func:`.krylov.pcg`): a solve is ≈ 0.3 s
#: against ≈ 9 s per factorisation at 300×300 cells, and CG gains slowly over its first
#: solves (4 of them stopped it at 3e-4 where 1e-8 was asked, on steps 1, 2, 9 and 10)
KRYLOV_PATIENCE = 10
#: elements per chunk of a large system's element tangents (:meth:`PathSolver.reduced_tangent`):
#: a chunk of 6×6 hinge blocks is 72 MB, against ≈ 1 GB for all of a 300×300-cell sheet's
TANGENT_CHUNK = 250_000


@dataclass
class _State:
    z: np.ndarray
    lam: np.ndarray
    u: float
    q: np.ndarray
    #: total energy, N·mm; ``None`` until :attr:`energy` is first read (most iterates
    #: are never recorded: 5 µs each of A1's 80-µs iterate)
    energy_: float | None
    f: np.ndarray
    vals: list[ElementValues]
    extra: list[ElementValues]
    w: np.ndarray | None
    r: np.ndarray
    c: np.ndarray
    G: sp.csr_matrix | None
    Gq: sp.csr_matrix | None
    res: float
    level: float

    @property
    def energy(self) -> float:
        """Total energy of the element values, N·mm (summed on first use)."""
        if self.energy_ is None:
            self.energy_ = float(sum(v.energy.sum() for v in self.vals + self.extra))
        return self.energy_


#: an equilibrium iterate (reduced coordinates, multipliers, load, forces, element values);
#: public name for the path followers built on :class:`PathSolver` (arc length)
State = _State


class PathSolver:
    """Solves equilibria of ``model`` under ``reduction`` along load paths.

    Parameters
    ----------
    model
        Energy, force and tangent.
    reduction
        Eliminated constraints and the load map ``q(z, u)``.
    options
        Newton options.
    """

    def __init__(
        self, model: SpringModel, reduction: Reduction, options: NewtonOptions | None = None
    ) -> None:
        self.model = model
        self.red = reduction
        self.opt = options or NewtonOptions()
        self._mult_sizes = [len(np.atleast_1d(b.g(reduction.q0))) for b in reduction.bilateral]
        self.n_mult = sum(self._mult_sizes)
        self.n_solves = 0
        self.n_factorizations = 0
        #: corrections made with an earlier factorisation (chord steps, see :meth:`newton`)
        self.n_chord = 0
        #: refinement solves of :meth:`refined_solve`
        self.n_refinements = 0
        #: predictor slopes refined because they disagreed with the secant
        self.n_slope_refinements = 0
        #: the state whose tangent the last factorisation of :meth:`newton` holds
        self.factored_state: _State | None = None
        #: element indices of each fixed-connectivity term that touch a driven dof
        self._loaded: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rpattern = None  # assembly.ReducedPattern of the tangent, on first need
        #: the large-system strategy applies (see :data:`LARGE_SYSTEM`)
        self.large = reduction.nz >= LARGE_SYSTEM and self.n_mult == 0
        #: factorisations in single precision (``NewtonOptions.factor_precision``): every
        #: solve that must be exact is then refined by CG on the double-precision tangent
        self.single = self.large and self.opt.factor_precision == "auto"
        self.factorizer = Factorizer(
            self.opt.linear_solver, single_from=LARGE_SYSTEM if self.single else None
        )
        self.last_ratios: list[float] = []  # Newton correction / predicted increment
        #: wall time (s) spent per phase, accumulated over all solves
        self.timings = {"elements": 0.0, "assembly": 0.0, "factorization": 0.0, "solve": 0.0}
        #: predictor candidates the energy preferred, by name (large systems)
        self.predictors: dict[str, int] = {}
        #: preconditioned CG iterations (solves) of refined solves and corrections
        #: (large systems), and the Newton corrections CG made without a factorisation
        self.n_krylov = 0
        self.n_inexact = 0
        self._guess: _State | None = None  # the chosen predictor's state, for newton()
        #: the factorisation :meth:`refined_solve` made when refinement did not converge
        #: (of :attr:`factored_state`); the caller's earlier one is stale from then on
        self.refactored = None
        #: extent of the reference geometry, mm (the scale of the slope's differences)
        q0 = np.asarray(reduction.q0, float).reshape(-1, 2)
        self.extent = float(np.ptp(q0, axis=0).max()) if q0.size else 1.0
        #: merit contraction of the Newton correction from :attr:`factored_state`
        self.factored_rho = math.inf
        #: the ``"quintic"`` predictor applies (small systems without multipliers or
        #: history: its slopes are corrected by residual differences, which need neither)
        self.quintic_applies = (
            self.opt.predictor == "quintic"
            and QUINTIC_MIN <= reduction.nz
            and not self.large
            and self.n_mult == 0
            and not hasattr(model, "commit")
        )
        self.quintic = self.quintic_applies
        #: paths the quintic failed and the cubic followed again (:meth:`solve_path`)
        self.n_fallbacks = 0
        #: the current step was cut: every guess is compared (see :meth:`_hermite_guess`)
        self.quintic_cut = False

    # -- one state ----------------------------------------------------------
    def _state(self, z: np.ndarray, lam: np.ndarray, u: float, order: int = 2) -> _State:
        red = self.red
        t0 = time.perf_counter()
        q = red.q(z, u)
        if isinstance(self.model, SpringModel):  # evaluated and assembled in one pass
            vals, extra, f = self.model.values_and_force(q, order)
        else:
            vals, extra = self.model.element_values(q, order)
            f = None
        self.timings["elements"] += time.perf_counter() - t0
        if f is None:
            allv = vals + extra
            f = assemble_vector([v.dofs for v in allv], [v.force for v in allv], red.n_dof)
        w = red.weights(z)
        r = red.JT(f, w)
        c = np.zeros(0)
        G = Gq = None
        if red.bilateral:
            J = red.J(z)
            gs, Gs = [], []
            for b in red.bilateral:
                gs.append(np.atleast_1d(np.asarray(b.g(q), float)))
                Gs.append(sp.csr_matrix(b.g_q(q)).reshape(len(gs[-1]), red.n_dof))
            c = np.concatenate(gs)
            Gq = sp.vstack(Gs).tocsr()
            G = (Gq @ J).tocsr()
            r = r + G.T @ lam
        level = float(np.abs(f[red.constrained]).max()) if red.constrained.size else 0.0
        if lam.size:
            level = max(level, float(np.abs(lam).max()))
        res = float(np.abs(r).max()) if r.size else 0.0
        return _State(z, lam, u, q, None, f, vals, extra, w, r, c, G, Gq, res, level)

    def tangent_times(self, s: _State, v: np.ndarray) -> np.ndarray:
        """``K v`` for a global vector ``v`` ``(n_dof,)`` from the element blocks of ``s``."""
        allv = self.ensure_tangent(s).vals + s.extra
        prods = [np.einsum("eij,ej->ei", x.tangent, v[x.dofs]) for x in allv]
        return assemble_vector([x.dofs for x in allv], prods, self.red.n_dof)

    def full_tangent(self, s: _State) -> sp.csr_matrix:
        """Global tangent ``K`` ``(n_dof, n_dof)`` at a state."""
        allv = self.ensure_tangent(s).vals + s.extra
        return assemble_coo([x.dofs for x in allv], [x.tangent for x in allv], self.red.n_dof)

    def _converged(self, s: _State) -> bool:
        o = self.opt
        ok = s.res <= o.rtol * s.level + o.atol
        if s.c.size:
            ok = ok and float(np.abs(s.c).max()) <= o.ctol
        return ok

    def _merit(self, s: _State) -> float:
        m = float(s.r @ s.r)
        if s.c.size:
            # constraint violation weighted by the tangent scale so units match
            m += float(s.c @ s.c) * max(s.level, 1.0) ** 2
        return np.sqrt(m)

    def _chunked(self, s: _State) -> bool:
        """Whether the tangent of ``s`` is assembled from element tangents made in chunks
        (:data:`TANGENT_CHUNK`): a large system's spring model without extra terms, whose
        state carries none yet."""
        return (
            self.large
            and isinstance(self.model, SpringModel)
            and type(self.model).element_values is SpringModel.element_values
            and not self.model.extra_terms
            and all(v.tangent is None for v in s.vals)
        )

    def reduced_tangent(self, s: _State) -> sp.spmatrix:
        """Reduced tangent at a state (augmented with constraint rows if any)."""
        red = self.red
        chunked = self._chunked(s)
        if not chunked:
            self.ensure_tangent(s)
        if self._rpattern is None:
            weighted = red.weights(red.z0()) is not None
            self._rpattern = reduced_pattern(
                [t.dofs for t in self.model.terms],
                red.index,
                red.nz,
                weighted=weighted,
                # the free dofs' weights are 1 (constraints.Reduction.weights)
                unit=(red.index >= 0) & (red.index < red.nf) if weighted else None,
            )
        if chunked:
            t0 = time.perf_counter()
            Kr = self._rpattern.fill_chunks(self.model.tangent_chunks(s.q, TANGENT_CHUNK), s.w)
            self.timings["elements"] += time.perf_counter() - t0  # kernels and scatter
        else:
            Kr = self._rpattern.fill([v.tangent for v in s.vals], s.w)
        if red.rigid:
            # the rotation angles' diagonal entries are in the pattern (their bodies'
            # springs couple them to themselves): add the curvature there, no sparse
            # sum — into the refilled pattern, before extra terms change the structure
            Kr.data[self._rpattern.diagonal_slots(red.nf, red.nr)] += red.curvature_diagonal(
                s.z, s.f
            )
        if s.extra or s.G is not None:
            J = red.J(s.z)
        if s.extra:
            Kx = assemble_coo([v.dofs for v in s.extra], [v.tangent for v in s.extra], red.n_dof)
            Kr = Kr + (J.T @ Kx @ J)
        if s.G is None:
            return Kr
        lamterm = self._multiplier_curvature(s)
        if lamterm is not None:
            Kr = Kr + J.T @ sp.csr_matrix(lamterm) @ J
        k = s.G.shape[0]
        return sp.bmat([[Kr, s.G.T], [s.G, sp.csr_matrix((k, k))]], format="csc")

    def _multiplier_curvature(self, s: _State) -> sp.spmatrix | None:
        """``Σ_i λ_i ∂²g_i/∂q²`` with each condition given its own slice of ``λ``."""
        out = None
        start = 0
        for b, n in zip(self.red.bilateral, self._mult_sizes):
            if b.g_qq is not None:
                term = sp.csr_matrix(b.g_qq(s.q, s.lam[start : start + n]))
                out = term if out is None else out + term
            start += n
        return out

    def record_state(
        self, rec: dict, s: _State, its: int, cuts: int, hist: list, u: float | None = None
    ) -> None:
        """Append converged state ``s`` to the path record ``rec`` (one place for every path
        driver: displacement control, arc length, histories); ``u`` defaults to ``s.u``."""
        rec["u"].append(s.u if u is None else u)
        rec["F"].append(self.reaction(s))
        rec["x"].append(s.q.reshape(-1, 2).copy())
        rec["E"].append(s.energy)
        rec["it"].append(its)
        rec["res"].append(s.res)
        rec["cuts"].append(cuts)
        rec["rot"].append(self.red.rotations(s.z))
        rec["tr"].append(self.red.translations(s.z))
        rec["hist"].append(hist)

    def reaction(self, s: _State) -> float:
        """Reported force ``dE*/du = (f + G_q^T λ) · q_u`` at an equilibrium, N."""
        F = float(s.f @ self.red.q_u)
        if s.Gq is not None and s.lam.size:
            F += float(s.lam @ (s.Gq @ self.red.q_u))
        return F

    def _factor(self, s: _State, A: sp.spmatrix | None = None):
        """Factorise the reduced tangent of ``s`` (``A`` if already assembled)."""
        t0 = time.perf_counter()
        if A is None:
            A = self.reduced_tangent(s)
        t1 = time.perf_counter()
        self.n_factorizations += 1
        solve = self.factorizer(A, symmetric=s.G is None)
        t2 = time.perf_counter()
        self.timings["assembly"] += t1 - t0
        self.timings["factorization"] += t2 - t1
        self._release_tangents(s)
        return solve, A

    def _release_tangents(self, s: _State) -> None:
        """Free the element tangents of a large system's state once its reduced tangent
        is assembled (300×300 cells: ≈ 0.6 GB per state; the factorised state and the
        iterate whose tangent CG uses held two sets). :meth:`ensure_tangent` evaluates
        them again where needed (the load column at a converged state)."""
        if self.large:
            s.vals = [dataclasses.replace(v, tangent=None) for v in s.vals]
            s.extra = [dataclasses.replace(v, tangent=None) for v in s.extra]

    # -- Newton -------------------------------------------------------------
    def newton(self, z: np.ndarray, lam: np.ndarray, u: float, solve=None):
        """Newton iterations at fixed ``u`` from the guess ``(z, lam)``.

        Returns ``(ok, state, iterations, history, solve)`` where ``solve`` is
        the last factorisation, of the state :attr:`factored_state` (an earlier
        iterate than ``state`` unless nothing was factorised).

        Corrections that would only finish the iterations reuse the last
        factorisation (chord steps): when the last correction reduced the residual
        by ``ρ = r_{k+1}/r_k``, a chord step from ``r_{k+1}`` contracts by about
        ``ρ`` too (the tangent moved by ``O(‖Δz‖)``), so if two of them would
        finish, ``ρ² r_{k+1} ≤ NewtonOptions.chord ×`` tolerance, solves replace a
        factorisation (A1: 1 ms for a factorisation, 0.15 ms for a chord step with
        its force evaluation). Every correction before that is a full Newton step,
        so the iterations converge quadratically; a chord step that does not at
        least halve the merit is dropped for a Newton step. A factorisation handed
        over from the last equilibrium (``solve``) gets one chord try first, except
        for a quintic guess (:attr:`quintic`), which is factorised at once.

        Trial states carry forces only; a state gets its element tangents when it is
        factorised (element tangents of a 300×300-cell sheet take ~1 GB per state).
        """
        o = self.opt
        # a quintic guess (1e-6-1e-5 of the load level mid-path on A1) is factorised at once:
        # one Newton correction then finishes, where a chord try with the last step's
        # factorisation gains 10× and the step still needs a factorisation
        chord_try = solve is not None and o.chord > 0 and not self.quintic
        # forces only when a chord try comes first (it mostly succeeds: A1 17 of 20 steps)
        g, self._guess = self._guess, None
        if g is not None and g.z is z and g.u == u:
            s = g  # evaluated by _large_guess (forces only; tangents when factorised)
        else:
            # large systems: forces only; the tangent is assembled from chunks when needed
            s = self._state(z, lam, u, order=1 if self.large or chord_try else 2)
        hist = [s.res]
        # residual contraction of the last correction with `solve`; a factorisation
        # handed over from the last equilibrium gets one chord try from the guess
        rho = 0.0 if chord_try else math.inf
        chorded = False  # the last correction was a chord step
        chords = 0  # chord steps taken
        if solve is None:
            self.factored_state = None
        it = 0
        while True:
            if not np.isfinite(s.res):
                return False, s, it, hist, solve
            # a quintic guess is accepted only after a correction with its own tangent's
            # factorisation: on a straight branch the extrapolation is exact, and a
            # compressed column's guess met the tolerance on its singular state (bars
            # of zero length) and went on along the inverted branch
            if self._converged(s) and (it > 0 or not self.quintic):
                if chorded:
                    s = self._polish(s, solve, hist)
                return True, s, it, hist, solve
            # max_iter bounds the Newton corrections (factorisations); chord steps, which
            # must halve the merit, come on top (at most 2 max_iter of them)
            if it - chords >= o.max_iter or chords >= 2 * o.max_iter:
                return False, s, it, hist, solve
            it += 1
            rhs = np.concatenate([s.r, s.c]) if s.c.size else s.r
            tol = o.rtol * s.level + o.atol
            if solve is not None and o.chord > 0 and rho * rho * s.res <= o.chord * tol:
                # finish with the last factorisation (see the docstring)
                t0 = time.perf_counter()
                d = -solve(rhs)
                self.timings["solve"] += time.perf_counter() - t0
                self.n_solves += 1
                self.n_chord += 1
                t = self._trial(s, d, 1.0)
                m0, mt = self._merit(s), self._merit(t)
                if np.isfinite(mt) and mt <= 0.5 * m0:
                    rho = mt / m0
                    s = t
                    hist.append(s.res)
                    chorded = True
                    chords += 1
                    continue
                t = None  # not contracting: a fresh Newton step from s instead
            chorded = False
            d = A = None
            f = self.factored_state
            if self.large and solve is not None and f is not None and f.u == s.u:
                # CG with a factorisation of this step's iterates: the last step's one was
                # too far (100-300² cells: 10× in 5-7 solves where 1000× was wanted, on
                # every step), its attempt cost solves and then the factorisation anyway
                prev = hist[-2] if len(hist) > 1 else None
                d, A = self._inexact_correction(s, solve, rhs, tol, prev)
            if d is None:
                self.factored_state = None  # the previous tangent goes before the next one
                try:
                    solve = None  # free the previous factor before building the next
                    solve, _ = self._factor(s, A)
                    A = None
                except SingularTangentError:
                    return False, s, it - 1, hist, solve
                self.factored_state = s
                t0 = time.perf_counter()
                try:
                    d = -solve(rhs)
                except SingularTangentError:  # found by a checked solve's fallback
                    return False, s, it - 1, hist, None
                self.timings["solve"] += time.perf_counter() - t0
                self.n_solves += 1
            if not np.all(np.isfinite(d)):
                return False, s, it - 1, hist, solve
            m0 = self._merit(s)
            alpha, best = 1.0, None
            descent = self._energy_descent(s, d)
            by_energy = False
            for _ in range(o.max_backtracks + 1 if o.line_search else 1):
                t = None  # the previous trial's element arrays go before the next's
                t = self._trial(s, d, alpha)
                mt = self._merit(t)
                if np.isfinite(mt) and (best is None or mt < best[0]):
                    best = (mt, t)
                if not o.line_search or (np.isfinite(mt) and mt <= (1 - 1e-4 * alpha) * m0):
                    break
                # large systems: Armijo on the energy too (see _energy_descent)
                armijo = s.energy + 1e-4 * alpha * descent
                if descent < 0 and np.isfinite(mt) and t.energy <= armijo:
                    best, by_energy = (mt, t), True
                    break
                alpha *= 0.5
            if best is None:
                return False, s, it, hist, solve
            if o.line_search and not by_energy and best[0] >= m0 and not self._converged(best[1]):
                return False, best[1], it, hist + [best[1].res], solve
            # a full step's contraction predicts the next chord step's; a damped one none
            rho = best[0] / m0 if alpha == 1.0 and m0 > 0 else math.inf
            if self.factored_state is s:
                self.factored_rho = rho
            s = best[1]
            best = t = None
            hist.append(s.res)

    def _inexact_correction(
        self, s: _State, solve, rhs: np.ndarray, tol: float, prev: float | None = None
    ):
        """A large system's Newton correction ``-A⁻¹ r`` by CG on the tangent ``A`` of
        ``s``, preconditioned by ``solve`` (an earlier iterate's factorisation), and
        ``A``; the correction is ``None`` when CG does not bring the linear residual
        below :data:`KRYLOV_FORCING` of ``‖r‖∞`` (nor below a tenth of the tolerance
        ``tol``) within :data:`NEWTON_KRYLOV_MAXITER` solves (``A`` is factorised then).
        ``prev``: the last iterate's residual; a slow contraction ``r/prev`` loosens the
        forcing up to :data:`KRYLOV_FORCING_MAX`.

        A solve costs a fraction of a factorisation on large sheets (300×300 cells: well
        under 1 s against ≈ 10 s), and the corrections after the first of a step have
        tangents alike (inexact Newton: the nonlinear residual contracts by about the
        forcing ``η`` where Newton's is below it).
        """
        A = self.reduced_tangent(s)
        self._release_tangents(s)
        eta = KRYLOV_FORCING
        if prev is not None and prev > 0:
            eta = min(KRYLOV_FORCING_MAX, max(eta, 0.9 * (s.res / prev) ** 2))
        atol = max(eta * s.res, 0.1 * tol)
        out = self._pcg(A, -rhs, solve, 0.0, NEWTON_KRYLOV_MAXITER, atol, "correction")
        if not out.converged:
            return None, A
        self.n_inexact += 1
        return out.x, None

    def _energy_descent(self, s: _State, d: np.ndarray) -> float:
        """``dE/dα = r · d`` of a large system's Newton direction, if usable, else 0.

        Without multipliers ``r = ∂E/∂z``, and with a positive definite tangent the
        Newton direction descends the energy. The residual-norm line search of a large
        soft sheet crawls along its soft valleys (300×300 cells, step 5: eight
        corrections with α = 1/8…1/2, each lowering the energy by 10-20 N·mm, when the
        full step lowered it more); a step that satisfies Armijo on the energy is taken
        too. Near convergence the decrease ``-r·d`` falls to the energy's round-off
        (1e-9 of it, summed over millions of springs), and only the residual decides.
        """
        if not self.large or not self.opt.line_search:
            return 0.0
        rd = float(s.r @ d[: self.red.nz])
        return rd if rd < -1e-9 * max(abs(s.energy), 1.0) else 0.0

    def _polish(self, s: _State, solve, hist: list) -> _State:
        """One more chord step after a chord step met the tolerance, if it lowers the merit.

        A chord step lands just below the tolerance where Newton's last, quadratic step
        overshot it by orders of magnitude; finite differences of simulated forces
        (h = 1e-4 relative in the diagnosis tests) divide that error by h. One solve and
        one force evaluation take it down by the chord's contraction again (A1: 1e-9 →
        1e-12 N), back to what Newton gave.
        """
        rhs = np.concatenate([s.r, s.c]) if s.c.size else s.r
        d = -solve(rhs)
        self.n_solves += 1
        t = self._trial(s, d, 1.0)
        if np.isfinite(t.res) and self._merit(t) < self._merit(s):
            hist.append(t.res)
            return t
        return s

    def _trial(self, s: _State, d: np.ndarray, alpha: float) -> _State:
        """Force-only state at ``s + alpha d`` (``d`` stacks ``dz`` and ``dλ``)."""
        nz = self.red.nz
        zt = s.z + alpha * d[:nz]
        lt = s.lam + alpha * d[nz:] if s.lam.size else s.lam
        return self._state(zt, lt, s.u, order=1)

    def ensure_tangent(self, s: _State) -> _State:
        """Give ``s`` its element tangents (in place, if it carries forces only); ``s``."""
        if any(v.tangent is None for v in s.vals + s.extra):
            t0 = time.perf_counter()
            s.vals, s.extra = self.model.element_values(s.q, 2)  # forces as before
            self.timings["elements"] += time.perf_counter() - t0
        return s

    # -- path -----------------------------------------------------------------
    def solve_path(
        self,
        displacements: Sequence[float] | np.ndarray,
        sensitivities: bool | str = False,
        progress: Callable[[int], None] | None = None,
        name: str = "",
    ) -> PathResult:
        """Equilibria at each displacement of a monotone path starting from 0.

        A path the ``"quintic"`` predictor fails to follow is followed again from the
        start with the cubic (:attr:`n_fallbacks`): near a limit point the quintic's
        guesses can lead every step cut astray where the cubic's do not, so the quintic
        never fails a path the cubic follows.

        Parameters
        ----------
        displacements
            Strictly monotone load parameters, mm (the path starts at the
            stress-free reference state, u = 0).
        sensitivities
            Also return ``dF/dp`` and ``dx/dp`` for every stiffness parameter;
            ``"force"``: ``dF/dp`` only (``position_sensitivity`` is ``None``), by the
            adjoint of the slope solve, which the predictor needs anyway (see
            :meth:`_sensitivities`).
        progress
            Called with 1 after each recorded state (e.g. ``tqdm.update``).
        name
            Experiment name for messages.
        """
        shown = [0, 0]  # states reported to ``progress``; states recorded in this try

        def counted(n: int) -> None:
            shown[1] += n
            if progress is not None and shown[1] > shown[0]:
                progress(shown[1] - shown[0])
                shown[0] = shown[1]

        result, failed = self._follow(
            displacements, sensitivities, counted, name, self.quintic_applies
        )
        if not result.complete and self.quintic_applies:
            log.info(
                "%s: the quintic predictor stopped at u = %.6g mm; the path again with the cubic",
                name,
                result.displacement[-1] if result.displacement.size else 0.0,
            )
            self.n_fallbacks += 1
            shown[1] = 0
            result, failed = self._follow(displacements, sensitivities, counted, name, False)
            self.quintic = self.quintic_applies
        if not result.complete:
            if self.opt.on_failure == "raise":
                raise ConvergenceError(result.message, *failed, result)
            warnings.warn(result.message, RuntimeWarning, stacklevel=2)
        return result

    def _follow(
        self,
        displacements: Sequence[float] | np.ndarray,
        sensitivities: bool | str,
        progress: Callable[[int], None] | None,
        name: str,
        quintic: bool,
    ) -> tuple[PathResult, tuple[float, float, float] | None]:
        """One try of :meth:`solve_path` (with the quintic predictor if ``quintic``).

        Returns the result (``complete=False`` where it stopped) and, if it stopped, the
        last converged displacement (mm; a cut step's substeps included), the attempted
        one (mm) and its residual (N).
        """
        o = self.opt
        red = self.red
        path = check_path(displacements)
        self.quintic = quintic
        self.quintic_cut = False
        z = red.z0()
        lam = np.zeros(self.n_mult)
        u_now = 0.0
        dz_du: np.ndarray | None = None
        prev: tuple[float, np.ndarray] | None = None
        prev_slope: tuple[float, np.ndarray] | None = None  # (u, dz/du) one state back
        kept: list = []  # the factorisation handed to the next step's newton()
        knots: list = []  # (u, z, dz/du) of the last three states (quintic predictor)
        # this step's Hermite polynomial's slope at its end (the exact slope's start)
        m_guess: np.ndarray | None = None
        slopes = ("tangent", "quadratic", "cubic", "quintic")
        if o.predictor in slopes:
            # slope at the reference state: saves Newton iterations on the first step
            s0 = self._state(z, lam, 0.0, order=1 if self.large else 2)
            try:
                solve0, _ = self._factor(s0)
                dz_du = self._tangent_direction(s0, solve0)
                knots.append((0.0, z, dz_du))
                del solve0, s0
            except SingularTangentError:
                dz_du = None
        rec: dict[str, list] = {
            k: []
            for k in ("u", "F", "x", "E", "it", "res", "cuts", "rot", "tr", "hist", "eig", "neg")
        }
        sens_F: dict[str, list] = {}
        sens_x: dict[str, list] = {}
        # a model with memory carries d(history)/dp on, which needs dx/dp
        positions = sensitivities != "force" or hasattr(self.model, "commit")
        message = ""
        complete = True
        last_ok: _State | None = None
        for ut in path:
            h_full = ut - u_now
            h = h_full
            its, cuts, hist = 0, 0, []
            self.quintic_cut = False  # the guesses of a cut step are all compared
            while True:
                du = h if abs(ut - u_now) > abs(h) * (1 + 1e-12) else ut - u_now
                z_guess = z
                m_guess = None
                if o.predictor in slopes and dz_du is not None:
                    z_guess = z + du * dz_du
                    if self.quintic and knots and knots[-1][0] == u_now:
                        # Hermite through the last three (two) states' values and slopes
                        poly = knots[-3:]
                        while len(poly) > 1 and abs(du) > HERMITE_REACH * abs(
                            poly[-1][0] - poly[-2][0]
                        ):
                            poly = poly[1:]
                        z_guess, m_guess = self._hermite_guess(z, dz_du, poly, u_now + du, lam)
                    elif (
                        o.predictor in ("cubic", "quintic")
                        and prev_slope is not None
                        and prev[0] == prev_slope[0]
                    ):
                        # cubic through the values and slopes of the last two states
                        z_guess = hermite(*prev, prev_slope[1], u_now, z, dz_du, u_now + du)
                    elif (
                        o.predictor in ("quadratic", "cubic", "quintic") and prev_slope is not None
                    ):
                        # curvature of the path from the change of slope between states
                        z_guess = z_guess + 0.5 * du * du * (dz_du - prev_slope[1]) / (
                            u_now - prev_slope[0]
                        )
                    if self.large:
                        z_guess = self._large_guess(z, z_guess, dz_du, prev, u_now, du, lam)
                elif o.predictor == "secant" and prev is not None and u_now != prev[0]:
                    z_guess = z + du * (z - prev[1]) / (u_now - prev[0])
                solve = None  # the caller's factor must not outlive into the next solve
                # the last equilibrium's factorisation, for a first chord correction
                # (popped: newton() holds the only reference and frees it to refactorise)
                ok, s, it, hh, solve = self.newton(
                    z_guess, lam, u_now + du, kept.pop() if kept else None
                )
                its += it
                hist.extend(hh)
                if (
                    ok
                    and o.max_correction > 0
                    and z_guess is not z
                    and cuts < o.max_cuts
                    and z.size
                ):
                    # a converged state far from the prediction may lie on another
                    # branch of equilibria: retry with a smaller step
                    corr = float(np.abs(s.z - z_guess).max())
                    incr = float(np.abs(z_guess - z).max())
                    self.last_ratios.append(corr / max(incr, 1e-300))
                    if corr > o.max_correction * incr:
                        ok = False
                        log.info(
                            "%s: correction %.3g mm exceeds %.3g x the predicted "
                            "increment %.3g mm at u = %.6g mm",
                            name,
                            corr,
                            o.max_correction,
                            incr,
                            u_now + du,
                        )
                if ok and last_ok is not None and s.level > LEVEL_JUMP * last_ok.level > 0:
                    # a reaction 1000× the last one within one (sub)step is a degenerate
                    # state (bars of ~zero length give forces of 1e18 N, and a residual of
                    # 2000 N passes a tolerance relative to them), not a path: cut
                    ok = False
                    log.info(
                        "%s: load level jumped from %.3g to %.3g N at u = %.6g mm",
                        name,
                        last_ok.level,
                        s.level,
                        u_now + du,
                    )
                if ok:
                    prev = (u_now, z)
                    z, lam, u_now = s.z, s.lam, s.u
                    last_ok = s
                    if hasattr(self.model, "commit"):  # history variables (plasticity)
                        self.model.commit(s.q)
                    if o.stability or solve is None:
                        # the inertia is that of this state's own tangent
                        solve = self.factored_state = None
                        solve, A = self._factor(s)
                        self.factored_state = s
                    final = abs(u_now - ut) <= 1e-12 * max(1.0, abs(ut))
                    slope = None
                    self.refactored = None
                    if sensitivities and final:
                        # one refined solve for dF/dp, dx/dp and the exact slope
                        sens, slope = self._sensitivities(s, solve, True, positions)
                    if o.predictor in slopes:
                        if dz_du is not None and u_now != prev[0]:
                            prev_slope = (prev[0], dz_du)
                        if slope is None and self.quintic:
                            slope = self._exact_slope(s, solve, m_guess)
                        elif slope is None:
                            secant = (z - prev[1]) / (u_now - prev[0]) if u_now != prev[0] else None
                            slope = self._slope(s, solve, secant)
                        dz_du = slope
                        knots = knots[-2:] + [(u_now, z, dz_du)]
                    if self.large and self.refactored is not None:
                        # the slope's refined solve factorised this state's tangent: hand
                        # that on; a call of the earlier, stale one re-analyses and
                        # refactorises its own matrix beside it (300×300 cells: +3.7 GB).
                        # (Small systems keep their iterates: the bundled data stay.)
                        solve, self.refactored = self.refactored, None
                    if o.chord > 0:
                        kept = [solve]
                    if final:
                        break
                    h = h * 2 if abs(2 * h) <= abs(h_full) else h_full  # re-grow after a cut
                    continue
                cuts += 1
                # a cut step is irregular (a limit point, contact): its guesses are all
                # compared, the quintic's, the cubic's through its last two knots and the
                # tangent (B1 of the diagnosis tutorial failed after ten cuts at 47.8 mm
                # with the quintic's alone)
                self.quintic_cut = True
                log.info(
                    "%s: step cut at u = %.6g mm (residual %.3g N), new step %.3g mm",
                    name,
                    u_now + du,
                    s.res,
                    du / 2,
                )
                h = du / 2
                if cuts > o.max_cuts:
                    message = (
                        f"{name or 'path'}: Newton failed to converge beyond u = {u_now:.6g} mm "
                        f"(attempted u = {u_now + du:.6g} mm after {cuts - 1} step cuts; "
                        f"residual {s.res:.3g} N, load level {s.level:.3g} N)"
                    )
                    message += self._diagnose_failure(last_ok)
                    complete = False
                    break
            if not complete:
                failed = (u_now, u_now + du, s.res)
                break
            self.record_state(rec, s, its, cuts, hist, u_now)
            if o.stability:
                rec["eig"].append(self._min_eig(A))
                neg = self.factorizer.n_negative
                if neg is None and s.G is None:
                    neg = count_negative(A, solve)
                rec["neg"].append(-1 if neg is None else neg)
            if sensitivities:
                for p, (dF, dx) in sens.items():
                    sens_F.setdefault(p, []).append(dF)
                    if positions:
                        sens_x.setdefault(p, []).append(dx)
            if progress is not None:
                progress(1)
        n_nodes = red.n_dof // 2
        result = PathResult(
            displacement=np.asarray(rec["u"], float),
            force=np.asarray(rec["F"], float),
            positions=np.asarray(rec["x"], float).reshape(-1, n_nodes, 2),
            energy=np.asarray(rec["E"], float),
            iterations=np.asarray(rec["it"], dtype=np.int64),
            residual=np.asarray(rec["res"], float),
            cuts=np.asarray(rec["cuts"], dtype=np.int64),
            rotations=np.asarray(rec["rot"], float).reshape(len(rec["u"]), len(red.rigid)),
            residual_history=rec["hist"],
            min_eigenvalue=np.asarray(rec["eig"], float) if o.stability else None,
            negative_eigenvalues=np.asarray(rec["neg"], dtype=np.int64) if o.stability else None,
            force_sensitivity={p: np.asarray(v) for p, v in sens_F.items()}
            if sensitivities
            else None,
            position_sensitivity={p: np.asarray(v) for p, v in sens_x.items()}
            if sensitivities and positions
            else None,
            complete=complete,
            message=message,
            requested=path,
            experiment=name,
            params=dict(self.model.params),
            extras={
                "translations": np.asarray(rec["tr"], float).reshape(
                    len(rec["u"]), len(red.translating)
                )
            }
            if red.translating
            else {},
        )
        return result, (failed if not complete else None)

    def _diagnose_failure(self, s: _State | None) -> str:
        """A hint on why the path stopped: the tangent's stability at the last equilibrium."""
        if s is None or self.red.nz > 50000:
            return ""
        try:
            A = self.reduced_tangent(s)
            lam = self._min_eig(A)
            scale = float(np.abs(A.diagonal()).max())
        except Exception:  # the hint must never mask the failure itself
            return ""
        if not np.isfinite(lam):
            return ""
        if lam <= 0:
            return f"; the last equilibrium is unstable (tangent eigenvalue {lam:.3g} N/mm)"
        msg = f"; smallest tangent eigenvalue at the last equilibrium {lam:.3g} N/mm"
        if lam < 1e-3 * scale:  # relative to the tangent's largest diagonal entry
            msg += (
                " — nearly singular: a limit point or bifurcation (the path may "
                "continue on another branch)"
            )
        return msg

    def _load_tangent(self, s: _State) -> tuple[np.ndarray, np.ndarray]:
        """``(K + Σλ g_qq) q_u`` ``(n_dof,)`` and ``G_q q_u`` ``(n_mult,)`` at a state.

        Only the elements on a driven dof contribute to ``K q_u`` (a clamp edge of a
        sheet: a few per cent of its springs), so only their blocks are multiplied.
        """
        qu = self.red.q_u
        chunked = self._chunked(s)  # then only the loaded elements' tangents are made
        if not chunked:
            self.ensure_tangent(s)
        dofs, prods = [], []
        for k, x in enumerate(s.vals + s.extra):
            sel = self._loaded_elements(k, x.dofs) if k < len(s.vals) else None
            if sel is None:
                sel = np.flatnonzero(np.any(qu[x.dofs] != 0, axis=1))
            if sel.size:
                d = x.dofs[sel]
                dofs.append(d)
                T = self.model.term_tangent(k, s.q, sel) if chunked else x.tangent[sel]
                prods.append(np.einsum("eij,ej->ei", T, qu[d]))
        Kqu = assemble_vector(dofs, prods, self.red.n_dof)
        H = self._multiplier_curvature(s) if s.G is not None else None
        if H is not None:
            Kqu = Kqu + H @ qu
        gu = s.Gq @ qu if s.Gq is not None else np.zeros(0)
        return Kqu, gu

    def _loaded_elements(self, k: int, dofs: np.ndarray) -> np.ndarray:
        """Indices of the elements of spring term ``k`` with a driven dof (cached)."""
        hit = self._loaded.get(k)
        if hit is None or hit[0] is not dofs:
            sel = np.flatnonzero(np.any(self.red.q_u[dofs] != 0, axis=1))
            hit = self._loaded[k] = (dofs, sel)
        return hit[1]

    def _slope(self, s: _State, solve, secant: np.ndarray | None = None) -> np.ndarray:
        """``dz/du`` at the equilibrium ``s`` for the next step's predictor.

        From the factorisation of the last Newton iterate (:attr:`factored_state`),
        one to three corrections away: accurate to those corrections, unless the
        tangent is nearly singular (near a limit point ``K⁻¹`` amplifies the
        difference of the tangents) or rigid bodies rotate. Then it is solved with
        the converged state's own tangent by :meth:`refined_solve` (to
        :data:`SLOPE_TOL`): always where rigid bodies rotate (the iterate's slope
        left the predictor of A3, a point force on a pivoted body, 10-50× worse
        every other step: 40 → 24 factorisations per 20-step curve), and wherever it
        differs from the ``secant`` of the last two states by more than
        :data:`SLOPE_CHECK` of the secant (B1 with contact near a limit point at
        48 mm: the iterate's slope made every step cut fail).
        """
        f = self.factored_state if self.factored_state is not None else s
        if f is s and not self.single:
            return self._tangent_direction(s, solve)
        if not self.red.rigid and not self.large:
            d = self._tangent_direction(f, solve)
            if (
                secant is None
                or not secant.size
                or np.abs(d - secant).max() <= SLOPE_CHECK * np.abs(secant).max()
            ):
                return d
            self.n_slope_refinements += 1
        Kqu, gu = self._load_tangent(s)
        b = self.red.JT(Kqu, s.w)
        if s.c.size:
            b = np.concatenate([b, gu])
        tol = LARGE_SLOPE_TOL if self.large else SLOPE_TOL
        out = -self.refined_solve(s, solve, b[:, None], tol)[: self.red.nz, 0]
        self._release_tangents(s)  # the last equilibrium is kept through the next step
        return out

    def _hermite_guess(
        self, z: np.ndarray, dz_du: np.ndarray, knots: list, u: float, lam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The quintic predictor's guess at ``u`` and its slope there (``None``: tangent).

        The Hermite polynomial through ``knots`` (three, fewer after a long step); its
        state is evaluated here with tangents and handed to :meth:`newton`, which
        factorises it. A residual above :data:`HERMITE_CHECK` of the load level has the
        lower orders tried too (force evaluations), the least residual kept.
        """
        cands = [knots[i:] for i in range(len(knots) - 1)] + [None]  # highest order first
        best = None
        for k, kn in enumerate(cands):
            if kn is None:
                zg, mg = z + (u - knots[-1][0]) * dz_du, None
            else:
                zg, mg = hermite_knots(kn, u, derivative=True)
            st = self._state(zg, lam, u, order=2 if k == 0 else 1)
            if best is None or (np.isfinite(st.res) and not st.res >= best[0].res):
                best = (st, mg)
            if k == 0 and not st.res > HERMITE_CHECK * st.level and not self.quintic_cut:
                break
        self._guess = best[0]
        return best[0].z, best[1]

    def _exact_slope(self, s: _State, solve, m_guess: np.ndarray | None) -> np.ndarray:
        """``dz/du`` at the equilibrium ``s`` to ~1e-9 relative, for the quintic predictor.

        The quintic extrapolation amplifies slope errors: with the factorised iterate's
        slope (1e-6-1e-4 off, see :meth:`_slope`) its guesses were 100× worse than with
        exact slopes. A start ``m`` — ``m_guess``, the derivative at ``s.u`` of this
        step's Hermite predictor (1e-4-1e-3 off, no solve), else the
        factorised iterate's slope — is corrected by ``m ← m - M⁻¹ (A m + b)`` with this
        step's factorisation ``M``, where ``A m + b = d/dε r(z + ε m, u + ε)`` is the
        residual's derivative along the path, by a one-sided difference over
        ``ε =`` :data:`SLOPE_FD_STEP` × :attr:`extent` (one force evaluation, no
        tangent of ``s`` and no refill). ``M`` is the tangent of an
        iterate one correction from ``s``, so each correction gains that correction's
        contraction (1e-7-1e-4). The difference carries everything the residual does
        (rigid bodies' rotations, extra terms); for A3's pivoted body
        :meth:`_slope`'s refinement to :data:`SLOPE_TOL` passed slopes 1e-4-8e-3 off
        (the scale-aware test's ``max|A|`` is set by the rotations' entries), these are
        within 1e-7 of a direct solve.
        """
        f = self.factored_state if self.factored_state is not None else s
        if f is s:
            return self._tangent_direction(s, solve)
        if m_guess is not None and f.u == s.u:
            m = m_guess
        else:
            m = self._tangent_direction(f, solve)
        if not m.size:  # nothing free: the path is the load map
            return m
        eps = SLOPE_FD_STEP * max(self.extent, 1e-300)
        # a factorisation of an earlier step (the guess met the tolerance: nothing was
        # factorised in this one) contracts by only ~0.1 per correction
        rate = min(self.factored_rho, 1.0) if f.u == s.u else 0.1
        for _ in range(3 if f.u == s.u else 8):
            up = self._state(s.z + eps * m, s.lam, s.u + eps, order=1)
            t0 = time.perf_counter()
            dm = solve((up.r - s.r) / eps)
            self.timings["solve"] += time.perf_counter() - t0
            self.n_solves += 1
            m = m - dm
            if rate * np.abs(dm).max() <= SLOPE_FD_AGAIN * np.abs(m).max():
                break
        return m

    def _large_guess(
        self,
        z: np.ndarray,
        z_guess: np.ndarray,
        dz_du: np.ndarray,
        prev: tuple[float, np.ndarray] | None,
        u_now: float,
        du: float,
        lam: np.ndarray,
    ) -> np.ndarray:
        """The predictor of lowest energy among the configured one, the tangent's and the
        secant's, for a large system (:data:`LARGE_SYSTEM`).

        At fixed ``u`` the equilibrium minimises the energy, so ``E(guess) - E* ≈ ½ eᵀKe``:
        the lowest energy is the guess nearest in the energy norm. Each candidate costs a
        force evaluation (≈ 0.5 s at 300×300 cells) against ≈ 10 s per factorisation; the
        cubic extrapolation to the next step weighs the last slope with ``4h`` and can be
        far worse than the tangent (300×300 cells: twice the equilibrium's energy at
        u = 255 mm, and 11 factorisations for that step). The chosen state is handed to
        :meth:`newton` (no second evaluation).
        """
        u = u_now + du
        cands = {self.opt.predictor: z_guess, "tangent": z + du * dz_du}
        if prev is not None and u_now != prev[0]:
            cands["secant"] = z + du * (z - prev[1]) / (u_now - prev[0])
        best: tuple[str, _State] | None = None
        for name, zc in cands.items():
            st = self._state(zc, lam, u, order=1)
            if np.isfinite(st.energy) and (best is None or st.energy < best[1].energy):
                best = (name, st)
            st = None
        if best is None:
            return z_guess
        self.predictors[best[0]] = self.predictors.get(best[0], 0) + 1
        self._guess = best[1]
        return best[1].z

    def _tangent_direction(self, s: _State, solve) -> np.ndarray:
        """``dz/du`` at an equilibrium from ``d/du [r; g] = 0``."""
        Kqu, gu = self._load_tangent(s)
        rhs = self.red.JT(Kqu, s.w)
        if s.c.size:
            rhs = np.concatenate([rhs, gu])
        self.n_solves += 1
        return -solve(rhs)[: self.red.nz]

    def _sensitivities(self, s: _State, solve, slope: bool = False, positions: bool = True):
        """``dF/dp`` and ``dx/dp`` by implicit differentiation of the equilibrium.

        ``A [dz; dλ] = -[J^T ∂f/∂p; 0]`` with ``A = [[K_r, G^T], [G, 0]]``, then
        ``dF/dp = ∂f/∂p·q_u + ((K + Σλ g_qq) q_u)·(J dz) + dλ·(G_q q_u)``.

        Without ``positions`` only the load column ``A [dz/du; dλ/du] = -[J^T (K +
        Σλ g_qq) q_u; G_q q_u]`` (the predictor's slope) is solved: ``A`` is
        symmetric, so the last two terms of ``dF/dp`` are ``(dz/du)·(J^T ∂f/∂p)``
        (adjoint) — one column instead of one per parameter plus the slope.

        ``solve`` may hold the tangent of an earlier Newton iterate
        (:attr:`factored_state`): the solve is then refined against this state's
        own tangent (:meth:`refined_solve`) instead of refactorising.

        Returns ``{p: (dF/dp, dx/dp (n_nodes, 2) or None)}``; with ``slope``, also
        ``dz/du`` ``(nz,)``, solved in the same refined solve.
        """
        red = self.red
        f_p = self.model.force_parameter_derivatives(s.q) if positions else None
        Kqu, gu = self._load_tangent(s)
        b_u = red.JT(Kqu, s.w)
        if s.c.size:
            b_u = np.concatenate([b_u, gu])
        # columns: the parameters' (with positions), then the load's (slope or adjoint)
        cols = []
        if positions:
            names = sorted(f_p)
            B = np.stack([red.JT(f_p[p], s.w) for p in names], axis=1)
            cols.append(np.vstack([B, np.zeros((s.c.size, len(names)))]) if s.c.size else B)
        if slope or not positions:
            cols.append(b_u[:, None])
        rhs = np.column_stack(cols)
        if self.factored_state is s and not self.single:
            sol = -solve(rhs)
            self.n_solves += 1
        else:
            sol = -self.refined_solve(s, solve, rhs, patient=not positions)
        dz_du = sol[: red.nz, -1]
        if not positions:  # (dz/du)·(J^T ∂f/∂p) = ∂f/∂p · (J dz/du): dF/dp = ∂f/∂p · dq/du
            out = {p: (v, None) for p, v in self._parameter_work(s, red.q_u + red.Jv(dz_du, s.w))}
            return (out, dz_du) if slope else out
        out = {}
        for k, p in enumerate(names):
            dq = red.Jv(sol[: red.nz, k], s.w)
            dF = float(f_p[p] @ red.q_u + Kqu @ dq)
            if gu.size:
                dF += float(sol[red.nz :, k] @ gu)
            out[p] = (dF, dq.reshape(-1, 2))
        if slope:
            return out, dz_du
        return out

    def _parameter_work(self, s: _State, dq: np.ndarray) -> list[tuple[str, float]]:
        """``(p, ∂f/∂p · dq)`` for every parameter, sorted by name, at state ``s``.

        A :class:`~bipanto.model.SpringModel` without extra terms has ``∂f/∂k = f / k``
        per spring: the products come from the element forces ``s`` carries (0.02 against
        0.07 ms for A1's assembled ``∂f/∂p``); other models assemble their ``∂f/∂p``.
        """
        m = self.model
        if m.extra_terms or type(m).force_parameter_derivatives is not (
            SpringModel.force_parameter_derivatives
        ):
            f_p = m.force_parameter_derivatives(s.q)
            return [(p, float(f_p[p] @ dq)) for p in sorted(f_p)]
        out: dict[str, float] = {}
        for t, v in zip(m.terms, s.vals):
            w = np.einsum("ej,ej->e", v.force, dq[v.dofs]) / t.k
            for p, idx in t.parameter_groups():
                out[p] = out.get(p, 0.0) + float(w[idx].sum())
        return sorted(out.items())

    def refined_solve(
        self, s: _State, solve, B: np.ndarray, tol: float | None = None, patient: bool = False
    ) -> np.ndarray:
        """``A⁻¹ B`` for the reduced (augmented) tangent ``A`` of ``s``, by iterative
        refinement on ``solve``, a factorisation of a nearby tangent.

        From an iterate one Newton correction away, each refinement step gains the
        factor ``‖A_old⁻¹(A - A_old)‖`` — about the residual contraction of that
        correction (1e-4 on A1) — so two or three solves give a residual at round-off,
        for the price of one refill and no factorisation. Accepted when
        ``‖A X - B‖∞ ≤`` :data:`REFINE_TOL` ``(‖B‖∞ + max|A| ‖X‖∞)``; if the
        refinement stalls (a solve that does not gain 10×, or :data:`REFINE_STEPS` of
        them), ``A`` is factorised after all; ``patient``: while each solve gains 2× and
        the rate projects convergence within :data:`PATIENT_STEPS`. ``tol`` replaces
        :data:`REFINE_TOL`.
        """
        tol = REFINE_TOL if tol is None else tol
        A = self.reduced_tangent(s)
        if self.large:
            X = self._krylov_solve(A, solve, B, tol)
        else:
            X = self._refine(A, solve, B, tol, patient)
        if X is not None:
            return X
        # not converged: factorise A itself
        self.factored_state = None
        fresh, _ = self._factor(s, A)
        self.factored_state = s
        self.refactored = fresh
        if self.single:  # a single-precision factor: CG on A with it (a few solves)
            X = self._krylov_solve(A, fresh, B, tol)
            if X is not None:
                return X
        self.n_solves += 1
        return fresh(B)

    def _refine(
        self, A: sp.spmatrix, solve, B: np.ndarray, tol: float, patient: bool
    ) -> np.ndarray | None:
        """Iterative refinement of ``A⁻¹ B`` on ``solve`` (see :meth:`refined_solve`), or
        ``None`` when it stalls."""
        X = solve(B)
        self.n_solves += 1
        amax = float(np.abs(A.data).max()) if A.nnz else 0.0  # abs(A) copies: 0.3 ms on A1
        last = math.inf
        steps = PATIENT_STEPS if patient else REFINE_STEPS
        for k in range(steps):
            R = B - A @ X
            rel = np.abs(R).max() / max(np.abs(B).max() + amax * np.abs(X).max(), 1e-300)
            if rel <= tol:
                return X
            c = rel / last  # contraction of the last refinement (0 before the first)
            if not patient and not c < 0.1:
                break  # not contracting: factorise A itself
            if patient and (c >= 0.5 or (c > 0 and math.log(tol / rel) / math.log(c) > steps - k)):
                break  # not contracting, or too slowly to finish in time
            last = rel
            X = X + solve(R)
            self.n_solves += 1
            self.n_refinements += 1
        log.debug("refinement stalled at relative residual %.2g: refactorising", last)
        return None

    def _krylov_solve(self, A, solve, B: np.ndarray, tol: float) -> np.ndarray | None:
        """``A⁻¹ B`` column by column by CG preconditioned with ``solve``, or ``None``
        if a column misses ``tol`` within :data:`KRYLOV_MAXITER` solves (see
        :mod:`.krylov`; accepted by the same residual test as the refinement)."""
        X = np.empty((A.shape[0], B.shape[1]))
        for j in range(B.shape[1]):
            out = self._pcg(A, B[:, j], solve, tol, KRYLOV_MAXITER, 0.0, "refined solve")
            if not out.converged:
                return None
            X[:, j] = out.x
        return X

    def _pcg(self, A, b, solve, tol: float, maxiter: int, atol: float, what: str):
        """:func:`.krylov.pcg` with the solver's counters and timers; a miss is logged.

        Not tried when the preconditioner (the last factorisation) is indefinite: CG needs
        it positive definite and stopped after 2-3 solves on every such try (300×300
        cells, steps 8-10).
        """
        if self.factorizer.n_negative:
            return KrylovResult(np.zeros_like(b), False, 0, math.inf, "indefinite", [math.inf])
        t0 = time.perf_counter()
        out = pcg(A, b, solve, tol, maxiter, atol=atol, patience=KRYLOV_PATIENCE)
        self.timings["solve"] += time.perf_counter() - t0
        self.n_solves += out.iterations
        self.n_krylov += out.iterations
        if not out.converged:
            log.info(
                "CG (%s) on a %d-unknown tangent: %s after %d solves (residual %.2g N, "
                "relative %.2g): factorising",
                what,
                A.shape[0],
                out.reason,
                out.iterations,
                out.history[-1],
                out.relative_residual,
            )
        return out

    @staticmethod
    def _min_eig(A: sp.spmatrix) -> float:
        """Eigenvalue of smallest magnitude (shift-invert about 0)."""
        n = A.shape[0]
        if n <= 400:
            w = np.linalg.eigvalsh(A.toarray())
            return float(w[np.argmin(np.abs(w))])
        try:
            w = spla.eigsh(A, k=1, sigma=0.0, which="LM", return_eigenvectors=False)
            return float(w[0])
        except (RuntimeError, spla.ArpackError):
            return float("nan")


def hermite_knots(knots, u, derivative: bool = False):
    """Hermite interpolation (extrapolation) through values and slopes at knots.

    ``knots``: ``[(u_i, z_i, m_i)]`` with distinct ``u_i``, ``z_i`` and ``m_i = dz/du``
    arrays of one shape; the polynomial of degree ``2 len(knots) - 1`` (quintic for
    three knots) at ``u``; with ``derivative``, also its ``d/du``. The divided
    differences run on the weights of the ``2 len(knots)`` data (scalars), then one
    product with the stacked data per result (A1: 15 vector operations of 1.6 k entries
    were 70 µs).
    """
    n = 2 * len(knots)
    t = [kn[0] for kn in knots for _ in (0, 1)]
    # the weights of the data z_0, m_0, z_1, m_1, ... in each divided difference
    unit = [[1.0 if j == i else 0.0 for j in range(n)] for i in range(n)]
    col = [unit[2 * (i // 2)] for i in range(n)]
    coef = [col[0]]
    for j in range(1, n):
        col = [
            unit[i + 1]
            if j == 1 and i % 2 == 0
            else [(b - a) / (t[i + j] - t[i]) for a, b in zip(col[i], col[i + 1])]
            for i in range(n - j)
        ]
        coef.append(col[0])
    w, dw = coef[-1], [0.0] * n
    for j in range(n - 2, -1, -1):  # Horner, with the derivative alongside
        x = u - t[j]
        dw = [a + x * b for a, b in zip(w, dw)]
        w = [c + x * a for c, a in zip(coef[j], w)]
    data = np.array([x for kn in knots for x in (kn[1], kn[2])])  # (2k, ...)
    if derivative:
        return np.dot(w, data), np.dot(dw, data)
    return np.dot(w, data)


def hermite(u0, z0, m0, u1, z1, m1, u):
    """Cubic Hermite extrapolation of ``z(u)`` from values and slopes at ``u0``, ``u1``."""
    h = u1 - u0
    t = (u - u0) / h
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * z0
        + (t3 - 2 * t2 + t) * h * m0
        + (-2 * t3 + 3 * t2) * z1
        + (t3 - t2) * h * m1
    )


def check_path(displacements: Sequence[float] | np.ndarray) -> np.ndarray:
    """Validate a displacement path: 1-D, finite, strictly monotone away from 0."""
    try:
        u = np.asarray(displacements, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("displacements must be a 1-D array of numbers (mm)") from None
    if u.ndim == 0:
        u = u.reshape(1)
    if u.ndim != 1 or u.size == 0:
        raise ValueError(f"displacements must be a non-empty 1-D array, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        bad = int(np.flatnonzero(~np.isfinite(u))[0])
        raise ValueError(f"displacements[{bad}] is {u[bad]}: must be finite (mm)")
    steps = np.diff(np.r_[0.0, u])
    if not (np.all(steps > 0) or np.all(steps < 0)):
        bad = int(np.flatnonzero(np.sign(steps) != np.sign(steps[np.argmax(np.abs(steps))]))[0])
        raise ValueError(
            "displacements must be strictly monotone starting away from 0 "
            f"(displacements[{bad}] = {u[bad]} breaks that)"
        )
    return u
