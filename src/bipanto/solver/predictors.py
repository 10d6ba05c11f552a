"""Predictors of :class:`~bipanto.solver.newton.PathSolver`: each step's starting guess.

The slope ``dz/du`` at an equilibrium (from the last factorisation, refined where it
must be, or exact to ~1e-9 for the quintic predictor), the Hermite extrapolations
through the last states' values and slopes (:func:`hermite`, :func:`hermite_knots`),
and a large system's choice among predictors by energy. :class:`PredictorMixin` holds
the solver's methods; the path loop that calls them is
:meth:`~bipanto.solver.newton.PathSolver.solve_path`.
"""

from __future__ import annotations

import time

import numpy as np

from .state import State

#: the quintic (cubic) Hermite predictor extrapolates at most this many times its last
#: knot interval; a longer step drops knots down to the tangent (a step of 0.29 mm after
#: one of 0.01 mm took a chain of two bars onto its folded branch). A regular path has 1,
#: the re-growth after a step cut 2
HERMITE_REACH = 2.0
#: relative residual to which the predictor's slope is refined (a predictor needs no more)
SLOPE_TOL = 1e-10
#: an iterate's slope further than this fraction of the secant from it is refined
SLOPE_CHECK = 0.5
#: the same for large systems (:data:`~bipanto.solver.newton.LARGE_SYSTEM`), solved by
#: CG: 1e-10 took CG 25 solves on a 100×100-cell sheet's tangent where 1e-8 takes a few,
#: and the predictor's start residual is set by the extrapolation (≈ 1e-3 of the load
#: level), not by the slope
LARGE_SLOPE_TOL = 1e-8
#: the ``"quintic"`` predictor's slopes (see :meth:`PredictorMixin._exact_slope`) are corrected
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
#: a quintic guess whose residual exceeds this fraction of its load level is compared
#: with the lower-order ones (cubic through two knots, tangent) and the one of least
#: residual taken: over large steps near a contact's onset (the open-world generator's
#: 14 mm steps between shape states) the quintic started at 5-100 times the load level
#: and failed after ten step cuts; mid-path on the presets it is 1e-6-1e-4
HERMITE_CHECK = 1e-2


class PredictorMixin:
    """Slopes and predictor guesses for :class:`~bipanto.solver.newton.PathSolver`.

    Methods of the path solver, kept here by concept: they read the solver's options,
    counters and last factorisation (:attr:`~bipanto.solver.newton.PathSolver.factored_state`),
    and evaluate states with its methods.
    """

    def _slope(self, s: State, solve, secant: np.ndarray | None = None) -> np.ndarray:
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

    def _exact_slope(self, s: State, solve, m_guess: np.ndarray | None) -> np.ndarray:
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
        knots: list | None = None,
    ) -> np.ndarray:
        """The predictor of lowest energy among the configured one, the tangent's, the
        secant's and, for ``predictor="quintic"``, the Hermite quintic through the last
        three states' values and slopes (``knots``), for a large system
        (:data:`LARGE_SYSTEM`).

        At fixed ``u`` the equilibrium minimises the energy, so ``E(guess) - E* ≈ ½ eᵀKe``:
        the lowest energy is the guess nearest in the energy norm. Each candidate costs a
        force evaluation (≈ 0.5 s at 300×300 cells) against ≈ 10 s per factorisation; the
        cubic extrapolation to the next step weighs the last slope with ``4h`` and can be
        far worse than the tangent (300×300 cells: twice the equilibrium's energy at
        u = 255 mm, and 11 factorisations for that step). The chosen state is handed to
        :meth:`newton` (no second evaluation).
        """
        u = u_now + du
        # the configured guess is the cubic where the quintic is asked for (_predict)
        made = "cubic" if self.opt.predictor == "quintic" else self.opt.predictor
        cands = {made: z_guess, "tangent": z + du * dz_du}
        if (
            self.opt.predictor == "quintic"
            and knots is not None
            and len(knots) >= 3
            and knots[-1][0] == u_now
            and abs(du) <= HERMITE_REACH * abs(knots[-1][0] - knots[-2][0])
        ):
            # the slopes of a large system are CG-exact (relative 1e-8, :meth:`_slope`),
            # which the quintic needs (it amplifies slope errors); no exact-slope
            # correction (:meth:`_exact_slope`) and no guess factorised at once: a
            # candidate like the others, kept only if its energy is the lowest
            cands["quintic"] = hermite_knots(knots[-3:], u)
        if prev is not None and u_now != prev[0]:
            cands["secant"] = z + du * (z - prev[1]) / (u_now - prev[0])
        best: tuple[str, State] | None = None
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

    def _tangent_direction(self, s: State, solve) -> np.ndarray:
        """``dz/du`` at an equilibrium from ``d/du [r; g] = 0``."""
        Kqu, gu = self._load_tangent(s)
        rhs = self.red.JT(Kqu, s.w)
        if s.c.size:
            rhs = np.concatenate([rhs, gu])
        self.n_solves += 1
        return -solve(rhs)[: self.red.nz]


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
