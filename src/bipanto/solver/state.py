"""Equilibrium iterates of :class:`~bipanto.solver.newton.PathSolver` and their evaluation.

An iterate (:class:`State`) carries the reduced coordinates, multipliers and load with
everything evaluated at them: element values, assembled forces, the reduced residual and
the constraint rows. :class:`StateMixin` holds the solver's methods that make and read
iterates: their evaluation, reduced and global tangents, load column, reaction, record
and factorisation.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..assembly import assemble_coo, assemble_vector, reduced_pattern
from ..elements.springs import ElementValues
from ..model import SpringModel

#: elements per chunk of a large system's element tangents (:meth:`StateMixin.reduced_tangent`):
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


class StateMixin:
    """Evaluation of iterates for :class:`~bipanto.solver.newton.PathSolver`.

    Methods of the path solver, kept here by concept: they read the solver's model,
    reduction, options, counters and caches, all set by its constructor.
    """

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

    def ensure_tangent(self, s: _State) -> _State:
        """Give ``s`` its element tangents (in place, if it carries forces only); ``s``."""
        if any(v.tangent is None for v in s.vals + s.extra):
            t0 = time.perf_counter()
            s.vals, s.extra = self.model.element_values(s.q, 2)  # forces as before
            self.timings["elements"] += time.perf_counter() - t0
        return s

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
