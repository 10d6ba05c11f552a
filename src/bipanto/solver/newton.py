"""Newton–Raphson along a prescribed displacement path.

Equilibrium in reduced coordinates ``z`` (see :mod:`bipanto.constraints`)::

    r(z, u) = J(z)^T f(q(z, u)) (+ G^T λ) = 0,   g(q(z, u)) = 0

with the reduced tangent ``K_r = J^T K J + Σ f_i ∂²q_i/∂z²`` (+ multiplier
terms). Each recorded displacement is reached from the previous one with a
predicted guess (by default the quintic Hermite extrapolation of
:mod:`.predictors`, the cubic where it fails), Newton iterations with a residual
line search, and step halving on failure followed by re-growth.

:class:`PathSolver` is put together from mixins, one concept per module: the
evaluation of iterates (:mod:`.state`), the predictors (:mod:`.predictors`) and the
sensitivities with their refined solves (:mod:`.sensitivity`). This module holds
the constructor, the Newton iterations, the path loop and its failure diagnosis.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..constraints import Reduction
from ..model import SpringModel
from .linear import Factorizer, SingularTangentError
from .options import NewtonOptions
from .predictors import HERMITE_REACH, PredictorMixin, hermite
from .predictors import hermite_knots as hermite_knots  # re-exported
from .result import ConvergenceError, PathResult
from .sensitivity import SensitivityMixin
from .stability import count_negative
from .state import State, StateMixin  # State re-exported: the arc-length follower's states

log = logging.getLogger(__name__)

#: a converged state whose load level exceeds the last one's by this factor is rejected
LEVEL_JUMP = 1e3

#: predictors that need the path's slope ``dz/du`` at each state
SLOPE_PREDICTORS = ("tangent", "quadratic", "cubic", "quintic")
#: systems of at least this many reduced unknowns without multipliers (large sheets) take
#: the large-system strategy: predictor chosen by energy, energy line search, slopes by
#: CG on the converged tangent (see :meth:`~.predictors.PredictorMixin._large_guess`); a
#: factorisation costs ≈ 10 s there (300×300 cells, docs/benchmarks.md) and small systems
#: stay as they were
LARGE_SYSTEM = 100_000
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
#: a CG correction that misses the forcing within :data:`NEWTON_KRYLOV_MAXITER` solves but
#: brought the linear residual below this fraction of the nonlinear one is taken all the
#: same, once in a row (the next miss factorises): it still contracts the residual about
#: that much, for no factorisation (300×300 cells, steps 1 and 2: CG ended at 8e-3 and
#: 6e-2 of the residual where 1e-3 and 8e-3 were asked, and each miss cost ≈ 10 s)
KRYLOV_SHORT = 0.1
#: the quintic predictor applies from this many reduced unknowns on: below, a
#: factorisation costs microseconds and the quintic saves nothing, and chains of a few
#: bars keep the cubic's tested behaviour at singular states (a compressed column's
#: exact straight-branch guess lands on its zero-length bars)
QUINTIC_MIN = 200


class PathSolver(StateMixin, PredictorMixin, SensitivityMixin):
    """Solves equilibria of ``model`` under ``reduction`` along load paths.

    Parameters
    ----------
    model
        Energy, force and tangent.
    reduction
        Eliminated constraints and the load map ``q(z, u)``.
    options
        Newton options.

    Notes
    -----
    The public methods on states — :meth:`~.state.StateMixin.reduced_tangent`,
    :meth:`~.state.StateMixin.full_tangent`, :meth:`~.state.StateMixin.tangent_times`,
    :meth:`~.state.StateMixin.reaction`, :meth:`~.state.StateMixin.record_state`,
    :meth:`~.state.StateMixin.ensure_tangent` — come from
    :class:`~.state.StateMixin`, and :meth:`~.sensitivity.SensitivityMixin.refined_solve`
    from :class:`~.sensitivity.SensitivityMixin`.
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
        #: refinement solves of :meth:`~.sensitivity.SensitivityMixin.refined_solve`
        self.n_refinements = 0
        #: predictor slopes refined because they disagreed with the secant
        self.n_slope_refinements = 0
        #: the state whose tangent the last factorisation of :meth:`newton` holds
        self.factored_state: State | None = None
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
        #: CG corrections taken short of the forcing (:data:`KRYLOV_SHORT`)
        self.n_krylov_short = 0
        self._short_last = False  # the last correction was one of them
        #: first chord steps shortened to the energy's minimum (:meth:`_descend`)
        self.n_descents = 0
        self.n_inexact = 0
        self._guess: State | None = None  # the chosen predictor's state, for newton()
        #: the factorisation :meth:`~.sensitivity.SensitivityMixin.refined_solve` made when
        #: refinement did not converge (of :attr:`factored_state`); the caller's earlier
        #: one is stale from then on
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

    def _converged(self, s: State) -> bool:
        o = self.opt
        ok = s.res <= o.rtol * s.level + o.atol
        if s.c.size:
            ok = ok and float(np.abs(s.c).max()) <= o.ctol
        return ok

    def _merit(self, s: State) -> float:
        m = float(s.r @ s.r)
        if s.c.size:
            # constraint violation weighted by the tangent scale so units match
            m += float(s.c @ s.c) * max(s.level, 1.0) ** 2
        return np.sqrt(m)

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
        for a quintic guess (:attr:`quintic`), which is factorised at once; on a large
        system a try that does not halve the merit is shortened to the energy's minimum
        along it (:meth:`_descend`) before the first factorisation.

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
                if self.large and it == 1:
                    t = self._descend(s, d, t)
                    if t is not None:
                        s = t
                        hist.append(s.res)
                        chords += 1
                        rho = math.inf  # the next correction factorises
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
                self._short_last = False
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
        self, s: State, solve, rhs: np.ndarray, tol: float, prev: float | None = None
    ):
        """A large system's Newton correction ``-A⁻¹ r`` by CG on the tangent ``A`` of
        ``s``, preconditioned by ``solve`` (an earlier iterate's factorisation), and
        ``A``; the correction is ``None`` when CG does not bring the linear residual
        below :data:`KRYLOV_FORCING` of ``‖r‖∞`` (nor below a tenth of the tolerance
        ``tol``) within :data:`NEWTON_KRYLOV_MAXITER` solves (``A`` is factorised then).
        ``prev``: the last iterate's residual; a slow contraction ``r/prev`` loosens the
        forcing up to :data:`KRYLOV_FORCING_MAX`; a miss that still reached
        :data:`KRYLOV_SHORT` is taken (not twice in a row).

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
            # short of the forcing but a contraction all the same: taken once in a row
            short = out.reason == "maxiter" and out.history[-1] <= KRYLOV_SHORT * s.res
            if not short or self._short_last or not np.all(np.isfinite(out.x)):
                return None, A
            self.n_krylov_short += 1
        self._short_last = not out.converged
        self.n_inexact += 1
        return out.x, None

    def _energy_descent(self, s: State, d: np.ndarray) -> float:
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

    def _descend(self, s: State, d: np.ndarray, full: State) -> State | None:
        """A large system's first chord step, shortened to the energy's minimum along it.

        ``d = -M⁻¹ r`` from the last step's factorisation ``M`` (positive definite where
        the last equilibrium was stable: ``d`` descends the energy) and ``full`` the
        state ``s + d``, whose residual did not halve. The step length is the minimum
        of the quadratic through ``E(0)``, ``dE/dα(0) = r·d`` and ``E(1)``, taken if it
        satisfies Armijo on the energy; the next correction then factorises. A
        predictor that overshoots along soft modes (300×300 cells, steps 2 and 8-10:
        residual 0.15-1 of the load level) lands where the tangent is indefinite (4-49
        negative pivots), and the Newton step of that LDLᵀ barely lowers the residual:
        one factorisation of the step was spent there. ``None`` when the energy does
        not descend.
        """
        g = self._energy_descent(s, d)
        if not g < 0 or not np.isfinite(full.energy):
            return None
        curv = full.energy - s.energy - g  # the quadratic's α² coefficient
        alpha = 1.0 if curv <= 0 else min(1.0, -0.5 * g / curv)
        if alpha < 1e-3:
            return None
        t = full if alpha == 1.0 else self._trial(s, d, alpha)
        if np.isfinite(t.energy) and t.energy <= s.energy + 1e-4 * alpha * g:
            self.n_descents += 1
            return t
        return None

    def _polish(self, s: State, solve, hist: list) -> State:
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

    def _trial(self, s: State, d: np.ndarray, alpha: float) -> State:
        """Force-only state at ``s + alpha d`` (``d`` stacks ``dz`` and ``dλ``)."""
        nz = self.red.nz
        zt = s.z + alpha * d[:nz]
        lt = s.lam + alpha * d[nz:] if s.lam.size else s.lam
        return self._state(zt, lt, s.u, order=1)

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
                failed[0],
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
        if o.predictor in SLOPE_PREDICTORS:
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
        last_ok: State | None = None
        for ut in path:
            h_full = ut - u_now
            h = h_full
            its, cuts, hist = 0, 0, []
            self.quintic_cut = False  # the guesses of a cut step are all compared
            while True:
                du = h if abs(ut - u_now) > abs(h) * (1 + 1e-12) else ut - u_now
                z_guess, m_guess = self._predict(z, lam, u_now, du, dz_du, knots, prev, prev_slope)
                solve = None  # the caller's factor must not outlive into the next solve
                # the last equilibrium's factorisation, for a first chord correction
                # (popped: newton() holds the only reference and frees it to refactorise)
                ok, s, it, hh, solve = self.newton(
                    z_guess, lam, u_now + du, kept.pop() if kept else None
                )
                its += it
                hist.extend(hh)
                if ok and self._rejected(s, z, z_guess, cuts, last_ok, name):
                    ok = False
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
                    if o.predictor in SLOPE_PREDICTORS:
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
        result = self._path_result(
            rec,
            sens_F if sensitivities else None,
            sens_x if sensitivities and positions else None,
            complete,
            message,
            path,
            name,
        )
        return result, (failed if not complete else None)

    def _predict(
        self,
        z: np.ndarray,
        lam: np.ndarray,
        u_now: float,
        du: float,
        dz_du: np.ndarray | None,
        knots: list,
        prev: tuple[float, np.ndarray] | None,
        prev_slope: tuple[float, np.ndarray] | None,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The predictor's guess of the state at ``u_now + du`` from the last states.

        Returns the guess (reduced coordinates, mm) and, for the quintic, its
        polynomial's slope there (where :meth:`_exact_slope` starts; else ``None``).
        ``knots`` are the ``(u, z, dz/du)`` of the last three states, ``prev`` the
        ``(u, z)`` one state back and ``prev_slope`` its ``(u, dz/du)``.
        """
        o = self.opt
        z_guess = z
        m_guess = None
        if o.predictor in SLOPE_PREDICTORS and dz_du is not None:
            z_guess = z + du * dz_du
            if self.quintic and knots and knots[-1][0] == u_now:
                # Hermite through the last three (two) states' values and slopes
                poly = knots[-3:]
                while len(poly) > 1 and abs(du) > HERMITE_REACH * abs(poly[-1][0] - poly[-2][0]):
                    poly = poly[1:]
                z_guess, m_guess = self._hermite_guess(z, dz_du, poly, u_now + du, lam)
            elif (
                o.predictor in ("cubic", "quintic")
                and prev_slope is not None
                and prev[0] == prev_slope[0]
            ):
                # cubic through the values and slopes of the last two states
                z_guess = hermite(*prev, prev_slope[1], u_now, z, dz_du, u_now + du)
            elif o.predictor in ("quadratic", "cubic", "quintic") and prev_slope is not None:
                # curvature of the path from the change of slope between states
                z_guess = z_guess + 0.5 * du * du * (dz_du - prev_slope[1]) / (
                    u_now - prev_slope[0]
                )
            if self.large:
                z_guess = self._large_guess(z, z_guess, dz_du, prev, u_now, du, lam, knots)
        elif o.predictor == "secant" and prev is not None and u_now != prev[0]:
            z_guess = z + du * (z - prev[1]) / (u_now - prev[0])
        return z_guess, m_guess

    def _rejected(
        self,
        s: State,
        z: np.ndarray,
        z_guess: np.ndarray,
        cuts: int,
        last_ok: State | None,
        name: str,
    ) -> bool:
        """Whether a converged state ``s`` is refused (and its step cut).

        Refused are a state far from its prediction ``z_guess`` (made from the last
        state ``z``), which may lie on another branch of equilibria, and a load level
        that jumped against the last accepted state ``last_ok``, a degenerate state.
        """
        o = self.opt
        if o.max_correction > 0 and z_guess is not z and cuts < o.max_cuts and z.size:
            # a converged state far from the prediction may lie on another
            # branch of equilibria: retry with a smaller step
            corr = float(np.abs(s.z - z_guess).max())
            incr = float(np.abs(z_guess - z).max())
            self.last_ratios.append(corr / max(incr, 1e-300))
            if corr > o.max_correction * incr:
                log.info(
                    "%s: correction %.3g mm exceeds %.3g x the predicted "
                    "increment %.3g mm at u = %.6g mm",
                    name,
                    corr,
                    o.max_correction,
                    incr,
                    s.u,
                )
                return True
        if last_ok is not None and s.level > LEVEL_JUMP * last_ok.level > 0:
            # a reaction 1000× the last one within one (sub)step is a degenerate
            # state (bars of ~zero length give forces of 1e18 N, and a residual of
            # 2000 N passes a tolerance relative to them), not a path: cut
            log.info(
                "%s: load level jumped from %.3g to %.3g N at u = %.6g mm",
                name,
                last_ok.level,
                s.level,
                s.u,
            )
            return True
        return False

    def _path_result(
        self,
        rec: dict[str, list],
        sens_F: dict[str, list] | None,
        sens_x: dict[str, list] | None,
        complete: bool,
        message: str,
        path: np.ndarray,
        name: str,
    ) -> PathResult:
        """The :class:`PathResult` of the recorded states ``rec`` (and sensitivities)."""
        red, o = self.red, self.opt
        n_nodes = red.n_dof // 2
        return PathResult(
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
            force_sensitivity=None
            if sens_F is None
            else {p: np.asarray(v) for p, v in sens_F.items()},
            position_sensitivity=None
            if sens_x is None
            else {p: np.asarray(v) for p, v in sens_x.items()},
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

    def _diagnose_failure(self, s: State | None) -> str:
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
