"""Kinematic constraints and their elimination.

Boundary conditions are perfect bilateral constraints. Those that can be
solved for explicitly — fixed nodes, prescribed (driven) nodes, rigid bodies
rotating about a fixed pivot and node sets translating by a free amplitude —
are *eliminated*: the generalised coordinates are written as ``q = q(z, u)``
in terms of reduced coordinates ``z`` (the free dofs, then one rotation angle
per rigid body, then one amplitude per translating set) and the load parameter ``u``
(mm). General constraints ``g(q) = 0`` are kept with Lagrange multipliers.

Why elimination: the multiplier form of the same clamps makes an indefinite
saddle-point system ~2 % larger, which cannot use a Cholesky factorisation
and, with long-range ties such as a rigid body, makes SuperLU very slow
(measured: 474 s vs 9 s at 200k dofs; see
``benchmarks/bench_constraints.py``). The reaction forces are still the
constraint forces: on eliminated dofs they are the internal forces ``f``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .lattice.network import SpringNetwork

NodeSpec = str | Sequence[int] | np.ndarray


class ConstraintError(ValueError):
    """Boundary conditions that contradict each other or the network."""


@dataclass(frozen=True)
class Fixed:
    """Nodes held at their reference position (components listed in ``components``)."""

    nodes: NodeSpec
    components: tuple[int, ...] = (0, 1)


@dataclass(frozen=True)
class Prescribed:
    """Driven nodes: ``x_c = X_c + u · direction_c`` for each listed component ``c``.

    With ``direction=(1, 0)`` and both components, the nodes move by ``(u, 0)``
    (extension); with ``(0, 1)`` by ``(0, u)`` with ``x`` held (shear). Omitted
    components are free (a roller).
    """

    nodes: NodeSpec
    direction: tuple[float, float] = (1.0, 0.0)
    components: tuple[int, ...] = (0, 1)


@dataclass(frozen=True)
class PivotedRigidBody:
    """Nodes carried by one rigid body that may only rotate about ``pivot``.

    ``x_a = p + R(θ)(X_a - p)``; ``θ`` (rad, counter-clockwise) is a reduced
    coordinate. ``pivot`` is in absolute reference coordinates, mm.
    """

    nodes: NodeSpec
    pivot: tuple[float, float]


@dataclass(frozen=True)
class Translating:
    """Nodes moving together by a free amplitude: ``x_a,c = X_a,c + v · direction_c``.

    ``v`` (mm) is a reduced coordinate found by equilibrium — e.g. a clamp body
    that slides along the loading axis, attached to the machine by a spring.
    Only the listed ``components`` follow ``v``; omitted ones are free (as for
    :class:`Prescribed`). ``direction`` must not vanish on the listed components.
    """

    nodes: NodeSpec
    direction: tuple[float, float] = (1.0, 0.0)
    components: tuple[int, ...] = (0, 1)


@dataclass(frozen=True)
class Bilateral:
    """General constraints ``g(q) = 0`` enforced with Lagrange multipliers.

    Parameters
    ----------
    g
        ``q (n_dof,) -> (k,)``.
    g_q
        ``q -> (k, n_dof)`` Jacobian (dense or sparse).
    g_qq
        Optional ``(q, lam (k,)) -> (n_dof, n_dof)`` sparse ``Σ λ_i ∂²g_i/∂q²``;
        omit for linear constraints.
    name
        Label for messages.
    """

    g: Callable[[np.ndarray], np.ndarray]
    g_q: Callable[[np.ndarray], np.ndarray | sp.spmatrix]
    g_qq: Callable[[np.ndarray, np.ndarray], sp.spmatrix] | None = None
    name: str = "bilateral"


Condition = Fixed | Prescribed | PivotedRigidBody | Translating | Bilateral


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


class Reduction:
    """The map ``q(z, u)`` from reduced coordinates to generalised coordinates.

    Parameters
    ----------
    network
        The spring network (reference positions, node sets).
    conditions
        Boundary conditions; a dof may be claimed by at most one of them.
    """

    def __init__(self, network: SpringNetwork, conditions: Sequence[Condition]) -> None:
        n = network.n_dof
        self.n_dof = n
        self.q0 = network.q0
        owner = np.full(n, -1)
        pres_idx, pres_val, fixed_idx = [], [], []
        self.rigid: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        translating: list[tuple[np.ndarray, np.ndarray]] = []
        self.bilateral: list[Bilateral] = []

        def claim(dofs: np.ndarray, k: int, what: str) -> None:
            taken = dofs[owner[dofs] >= 0]
            if taken.size:
                raise ConstraintError(
                    f"{what}: node {taken[0] // 2} component {taken[0] % 2} is already "
                    f"constrained by condition #{owner[taken[0]]}"
                )
            owner[dofs] = k

        for k, c in enumerate(conditions):
            if isinstance(c, Bilateral):
                self.bilateral.append(c)
                continue
            if not isinstance(c, (Fixed, Prescribed, PivotedRigidBody, Translating)):
                raise ConstraintError(
                    f"condition #{k}: unknown condition type {type(c).__name__!r} "
                    "(expected Fixed, Prescribed, PivotedRigidBody, Translating or Bilateral)"
                )
            ids = network.nodes(c.nodes)
            if ids.size == 0:
                raise ConstraintError(f"condition #{k} ({type(c).__name__}) has no nodes")
            if isinstance(c, (Fixed, Prescribed, Translating)):
                comps = np.asarray(c.components, dtype=np.int64)
                if comps.size == 0 or np.any((comps < 0) | (comps > 1)):
                    raise ConstraintError(f"condition #{k}: components must be 0 and/or 1")
                dofs = (2 * ids[:, None] + comps[None, :]).ravel()
                claim(dofs, k, type(c).__name__)
                if isinstance(c, Fixed):
                    fixed_idx.append(dofs)
                    continue
                d = np.asarray(c.direction, dtype=float)
                if d.shape != (2,) or not np.all(np.isfinite(d)):
                    raise ConstraintError(f"condition #{k}: direction must be 2 numbers")
                dirs = np.broadcast_to(d[comps], (ids.size, comps.size)).ravel()
                if isinstance(c, Prescribed):
                    pres_idx.append(dofs)
                    pres_val.append(dirs)
                elif not np.any(d[comps]):
                    raise ConstraintError(
                        f"condition #{k}: Translating direction must not be 0 on its components"
                    )
                else:
                    translating.append((dofs, dirs))
            else:
                dofs = (2 * ids[:, None] + np.arange(2)[None, :]).ravel()
                claim(dofs, k, "PivotedRigidBody")
                p = np.asarray(c.pivot, dtype=float)
                self.rigid.append((dofs, network.X[ids] - p, p))
        self.prescribed = np.concatenate(pres_idx) if pres_idx else np.zeros(0, np.int64)
        self.prescribed_dir = np.concatenate(pres_val) if pres_val else np.zeros(0)
        self.fixed = np.concatenate(fixed_idx) if fixed_idx else np.zeros(0, np.int64)
        self.free = np.flatnonzero(owner < 0)
        self.constrained = np.flatnonzero(owner >= 0)
        self.nf = self.free.size
        self.translating = translating
        self.nr = len(self.rigid)
        self.nz = self.nf + self.nr + len(translating)
        self.q_u = np.zeros(n)
        self.q_u[self.prescribed] = self.prescribed_dir
        # every dof feeds at most one reduced coordinate: J is "diagonal-like"
        self.index = np.full(n, -1, dtype=np.int64)
        self.index[self.free] = np.arange(self.nf)
        for r, (dofs, _, _) in enumerate(self.rigid):
            self.index[dofs] = self.nf + r
        for t, (dofs, _) in enumerate(translating):
            self.index[dofs] = self.nf + self.nr + t
        self._active = np.flatnonzero(self.index >= 0)
        # constant part of J: identity on the free dofs
        self._J_free = sp.csr_matrix(
            (np.ones(self.nf), (self.free, np.arange(self.nf))), shape=(n, self.nz)
        )

    @property
    def n_multipliers(self) -> int:
        """Number of Lagrange multipliers (rows of all bilateral constraints)."""
        return sum(len(np.atleast_1d(b.g(self.q0))) for b in self.bilateral)

    def z0(self) -> np.ndarray:
        """Reduced coordinates of the reference configuration."""
        return np.concatenate([self.q0[self.free], np.zeros(self.nz - self.nf)])

    def q(self, z: np.ndarray, u: float) -> np.ndarray:
        """Generalised coordinates ``(n_dof,)`` at reduced ``z`` and load ``u`` (mm)."""
        q = self.q0.copy()
        q[self.free] = z[: self.nf]
        q[self.prescribed] += u * self.prescribed_dir
        for r, (dofs, Xr, p) in enumerate(self.rigid):
            q[dofs] = (p + Xr @ _rot(z[self.nf + r]).T).ravel()
        for t, (dofs, d) in enumerate(self.translating):
            q[dofs] = self.q0[dofs] + z[self.nf + self.nr + t] * d
        return q

    def J(self, z: np.ndarray) -> sp.csr_matrix:
        """``∂q/∂z`` as a sparse ``(n_dof, nz)`` matrix."""
        w = self.weights(z)
        if w is None:
            return self._J_free
        # every dof feeds at most one reduced coordinate, so J is the weights placed
        # at (dof, index[dof]) — one definition of the rigid/translating derivatives
        a = self._active
        return sp.csr_matrix((w[a], (a, self.index[a])), shape=(self.n_dof, self.nz))

    def weights(self, z: np.ndarray) -> np.ndarray | None:
        """``w_i = ∂q_i/∂z_index[i]`` per dof ``(n_dof,)``; ``None`` when all are 1."""
        if not self.rigid and not self.translating:
            return None
        w = np.zeros(self.n_dof)
        w[self.free] = 1.0
        for dofs, d in self.translating:
            w[dofs] = d
        for r, (dofs, Xr, _) in enumerate(self.rigid):
            th = z[self.nf + r]
            dR = np.array([[-np.sin(th), -np.cos(th)], [np.cos(th), -np.sin(th)]])
            w[dofs] = (Xr @ dR.T).ravel()
        return w

    def JT(self, v: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """``J^T v`` for a global vector ``v`` ``(n_dof,)`` → ``(nz,)``."""
        a = self._active
        vals = v[a] if w is None else v[a] * w[a]
        return np.bincount(self.index[a], weights=vals, minlength=self.nz)

    def Jv(self, dz: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """``J dz`` for a reduced vector ``dz`` ``(nz,)`` → ``(n_dof,)``."""
        out = np.zeros(self.n_dof)
        a = self._active
        out[a] = dz[self.index[a]] if w is None else dz[self.index[a]] * w[a]
        return out

    def curvature(self, z: np.ndarray, f: np.ndarray) -> sp.csr_matrix | None:
        """``Σ_i f_i ∂²q_i/∂z²`` (the rigid-body rotation term of the reduced tangent)."""
        if not self.rigid:
            return None
        d = np.zeros(self.nz)
        d[self.nf : self.nf + self.nr] = self.curvature_diagonal(z, f)
        return sp.diags(d, format="csr")

    def curvature_diagonal(self, z: np.ndarray, f: np.ndarray) -> np.ndarray:
        """The nonzero entries of :meth:`curvature`: ``(nr,)``, on the rotation angles'
        diagonal (``z[nf:nf + nr]``), N·mm/rad²; the solver adds them in place."""
        d = np.empty(self.nr)
        for r, (dofs, Xr, _) in enumerate(self.rigid):
            d[r] = f[dofs] @ (-(Xr @ _rot(z[self.nf + r]).T)).ravel()
        return d

    def rotations(self, z: np.ndarray) -> np.ndarray:
        """Rigid-body rotation angles (rad), one per :class:`PivotedRigidBody`."""
        return np.asarray(z[self.nf : self.nf + self.nr], dtype=float).copy()

    def translations(self, z: np.ndarray) -> np.ndarray:
        """Amplitudes (mm), one per :class:`Translating` condition."""
        return np.asarray(z[self.nf + self.nr :], dtype=float).copy()
