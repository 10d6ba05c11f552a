"""The spring model: a network, stiffness parameters and energy terms.

``E(q) = Σ_terms Σ_springs psi(s(q))``. The model evaluates the total energy,
the internal force ``f = dE/dq`` and the tangent ``K = d²E/dq²`` and knows how
the force depends on each named parameter (for identification).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from .assembly import Pattern, add_term, assemble_coo, assemble_vector
from .elements import compiled
from .elements.laws import Law, Linear
from .elements.springs import ElementValues, SpringTerm
from .lattice.network import SpringNetwork

#: which parameter sets the stiffness of each spring family by default
DEFAULT_FAMILY_PARAMETERS: dict[str, str] = {
    "bar": "k_e",
    "pin": "k_r1",
    "bend_cell": "k_r2",
    "bend_vertex": "k_r2",
}
#: parameter names of the paper's model and their units
PARAMETER_UNITS: dict[str, str] = {"k_e": "N/mm", "k_r1": "N·mm/rad", "k_r2": "N·mm/rad"}


class EnergyTerm(Protocol):
    """Anything that adds energy: spring blocks, contact, ..."""

    def evaluate(self, q: np.ndarray, order: int = 2) -> ElementValues:
        """Element energies, forces, tangents and their dofs at ``q``."""
        ...


def validate_params(params: Mapping[str, float], required: Sequence[str]) -> dict[str, float]:
    """Check stiffness parameters: present, finite and > 0. Returns a plain dict."""
    if not isinstance(params, Mapping):
        raise TypeError(f"params must be a mapping like {{'k_e': 15.0, ...}}, got {params!r}")
    out = {}
    for name in required:
        if name not in params:
            raise ValueError(f"params is missing {name!r} (needs {', '.join(required)})")
        try:
            v = float(params[name])
        except (TypeError, ValueError):
            raise ValueError(f"params[{name!r}] must be a number, got {params[name]!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"params[{name!r}] must be a positive finite stiffness, got {v}")
        out[name] = v
    for name, v in params.items():
        out.setdefault(name, v)
    return out


@dataclass(eq=False)
class SpringModel:
    """Energy, force and tangent of a spring network.

    Parameters
    ----------
    network
        The spring network.
    params
        Stiffness per parameter name (``k_e`` N/mm, ``k_r1``/``k_r2`` N·mm/rad).
    family_parameters
        Which parameter each spring family uses.
    laws
        Optional constitutive law per family (Hookean if absent).
    extra_terms
        Further energy terms (e.g. contact); they may change connectivity
        between calls and are assembled through skfem ``COOData``.
    """

    network: SpringNetwork
    params: Mapping[str, float]
    family_parameters: Mapping[str, str] = field(
        default_factory=lambda: dict(DEFAULT_FAMILY_PARAMETERS)
    )
    laws: Mapping[str, Law] = field(default_factory=dict)
    extra_terms: Sequence[EnergyTerm] = ()

    def __post_init__(self) -> None:
        net = self.network
        families = net.families()  # 0.13 ms a call on A1: asked once
        missing = [f for f in families if f not in self.family_parameters]
        if missing:
            raise ValueError(f"no parameter assigned to spring families {missing}")
        needed = sorted({self.family_parameters[f] for f in families})
        self.params = validate_params(self.params, needed)
        # one block per (kind, law): families sharing a law are evaluated in one
        # vectorised call with per-spring stiffness (fewer, larger numpy calls)
        groups: dict[tuple, list[str]] = {}
        for fam in families:
            law = self.laws.get(fam, Linear())
            groups.setdefault((law,), []).append(fam)
        terms: list[SpringTerm] = []
        for (law,), fams in groups.items():
            for kind, conn, rest, labels in (
                ("truss", net.bars, net.l0, net.bar_family),
                ("rotation", net.hinges, net.phi0, net.hinge_family),
            ):
                mask = np.isin(labels, fams)
                if not mask.any():
                    continue
                # per family, not per spring (a simulation builds its model: ~2 ms of
                # a 60 ms A1 curve went into these lookups)
                present, which = np.unique(labels[mask], return_inverse=True)
                pnames = np.array([self.family_parameters[f] for f in present])[which]
                k = np.array([self.params[self.family_parameters[f]] for f in present])[which]
                terms.append(
                    SpringTerm(
                        kind,
                        conn[mask],
                        rest[mask],
                        k.astype(float),
                        law=law,
                        parameter=pnames,
                        name="+".join(f for f in fams if f in set(present)),
                    )
                )
        self.terms = terms
        self._pattern: Pattern | None = None

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates."""
        return self.network.n_dof

    @property
    def pattern(self) -> Pattern:
        """Sparsity pattern of the spring terms (built on first use)."""
        if self._pattern is None:
            self._pattern = Pattern([t.dofs for t in self.terms], self.n_dof)
        return self._pattern

    def with_params(self, params: Mapping[str, float]) -> SpringModel:
        """A copy (same type, terms and sparsity pattern) with new parameters.

        Spring stiffnesses are looked up per spring from the parameter labels;
        extra terms with a ``with_params(params)`` method are updated too.
        """
        new = copy.copy(self)
        needed = sorted({str(p) for t in self.terms for p in t.parameter_labels()})
        new.params = validate_params({**self.params, **dict(params)}, needed)
        new.terms = [
            t.with_stiffness(np.array([new.params[str(p)] for p in t.parameter_labels()]))
            if t.parameter is not None
            else t
            for t in self.terms
        ]
        new.extra_terms = [
            t.with_params(new.params) if hasattr(t, "with_params") else t for t in self.extra_terms
        ]
        return new

    def energy(self, q: np.ndarray) -> float:
        """Total energy at ``q``, N·mm."""
        vals = [t.evaluate(q, order=0) for t in [*self.terms, *self.extra_terms]]
        return float(sum(v.energy.sum() for v in vals))

    def element_values(
        self, q: np.ndarray, order: int = 2
    ) -> tuple[list[ElementValues], list[ElementValues]]:
        """Element values of the spring terms (fixed connectivity) and of the extra terms."""
        vals, extra, _ = self.values_and_force(q, order, force=False)
        return vals, extra

    def values_and_force(
        self, q: np.ndarray, order: int = 2, force: bool = True
    ) -> tuple[list[ElementValues], list[ElementValues], np.ndarray | None]:
        """Element values of the spring and extra terms and the force ``f`` ``(n_dof,)``, N.

        The same numbers as :meth:`element_values` and :func:`~bipanto.assembly.assemble_vector`
        of their forces, bit for bit; Hookean spring terms go through one compiled call
        each that evaluates and assembles them (a Newton iterate of A1 takes 45 instead of
        80 µs). ``force=False`` skips the assembly (``None`` is returned for ``f``).
        """
        q = np.asarray(q, dtype=float)
        f = np.zeros(self.n_dof) if force else None
        if type(self).element_values is not SpringModel.element_values:
            vals, extra = self.element_values(q, order)  # a subclass's own evaluation
            if f is not None:
                f = assemble_vector(
                    [v.dofs for v in vals + extra], [v.force for v in vals + extra], self.n_dof
                )
            return vals, extra, f
        vals = []
        fused = compiled.AVAILABLE
        x = np.ascontiguousarray(q).reshape(-1, 2) if fused else None
        for t in self.terms:
            if self._fused(t):
                psi, fe, K = _hookean_term(
                    x, t.conn, t.rest, t.k, t.dofs, _NO_FORCE if f is None else f,
                    t.kind == "truss", order >= 2,
                )  # fmt: skip
                vals.append(ElementValues(psi, fe, K if order >= 2 else None, t.dofs))
                continue
            vals.append(_scattered(t.evaluate(q, order), f))
        extra = [_scattered(t.evaluate(q, order), f) for t in self.extra_terms]
        return vals, extra, f

    def tangent_chunks(
        self, q: np.ndarray, chunk: int
    ) -> Iterator[tuple[int, int, int, np.ndarray]]:
        """Element tangents of the spring terms, ``chunk`` elements at a time.

        Yields ``(term, e0, e1, K)`` with ``K`` ``(e1 - e0, n, n)`` N/mm, in term and
        element order, for :meth:`~bipanto.assembly.ReducedPattern.fill_chunks`: a large
        sheet's tangent is assembled without holding every element block. Hookean terms
        are evaluated chunk by chunk (the same values as :meth:`element_values`: the
        kernels are per element); other terms whole, once.
        """
        for k, t in enumerate(self.terms):
            n = len(t.conn)
            if not self._fused(t):
                yield k, 0, n, t.evaluate(q, 2).tangent
                continue
            for e0 in range(0, n, chunk):  # chunks of elements, not a loop over springs
                e1 = min(e0 + chunk, n)
                yield k, e0, e1, self.term_tangent(k, q, slice(e0, e1))

    def term_tangent(self, k: int, q: np.ndarray, sel: slice | np.ndarray) -> np.ndarray:
        """Tangents ``(m, n, n)`` N/mm of the elements ``sel`` of spring term ``k``."""
        t = self.terms[k]
        if not self._fused(t):
            return t.evaluate(q, 2).tangent[sel]
        x = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
        conn = np.ascontiguousarray(t.conn[sel])
        _, _, K = _hookean_term(
            x, conn, t.rest[sel], t.k[sel], t.dofs[sel], _NO_FORCE, t.kind == "truss", True
        )
        return K

    @staticmethod
    def _fused(t: SpringTerm) -> bool:
        """Whether term ``t`` goes through :func:`_hookean_term` (compiled, Hookean)."""
        return compiled.AVAILABLE and type(t) is SpringTerm and type(t.law) is Linear

    def evaluate(
        self, q: np.ndarray, order: int = 2
    ) -> tuple[float, np.ndarray, sp.csr_matrix | None]:
        """Energy (N·mm), internal force ``dE/dq`` (N) and tangent (N/mm, CSR).

        Parameters
        ----------
        q
            Generalised coordinates ``(n_dof,)``, mm.
        order
            1 skips the tangent (returned as ``None``).
        """
        q = np.asarray(q, dtype=float)
        vals = [t.evaluate(q, order) for t in self.terms]
        extra = [t.evaluate(q, order) for t in self.extra_terms]
        allv = vals + extra
        E = float(sum(v.energy.sum() for v in allv))
        f = assemble_vector([v.dofs for v in allv], [v.force for v in allv], self.n_dof)
        if order < 2:
            return E, f, None
        K = self.pattern.fill([v.tangent for v in vals])
        if extra:
            K = K + assemble_coo([v.dofs for v in extra], [v.tangent for v in extra], self.n_dof)
        return E, f, K

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``∂f/∂p`` at fixed ``q`` for every stiffness parameter ``p``, ``(n_dof,)`` each.

        Uses that every law is linear in its stiffness, so ``∂f/∂k = f / k``;
        extra terms contribute through an optional ``parameter_forces(q)``
        method returning ``{name: (n_dof,) vector or ElementValues}``.
        """
        out: dict[str, np.ndarray] = {}
        for t in self.extra_terms:
            # extra terms may declare their own parameter forces
            if hasattr(t, "parameter_forces"):
                for p, v in t.parameter_forces(q).items():
                    if isinstance(v, ElementValues):
                        v = assemble_vector([v.dofs], [v.force], self.n_dof)
                    out[p] = out[p] + v if p in out else np.asarray(v, float).copy()
        for t in self.terms:
            v = t.evaluate(q, order=1)
            unit = v.force / t.k[:, None]
            for p, m in t.parameter_groups():
                vec = assemble_vector([v.dofs[m]], [unit[m]], self.n_dof)
                out[p] = out[p] + vec if p in out else vec
        return out


_NO_FORCE = np.zeros(0)


def _scattered(v: ElementValues, f: np.ndarray | None) -> ElementValues:
    """``v``, its element forces added into ``f`` (``None``: no assembly) in
    :func:`~bipanto.assembly.assemble_vector`'s order of additions."""
    if f is not None and len(v.dofs):
        f += np.bincount(v.dofs.ravel(), weights=v.force.ravel(), minlength=f.size)
    return v


@compiled.njit(cache=True, error_model="numpy")
def _hookean_term(x, conn, rest, k, dofs, f, truss, want_tangent):
    """Energies, forces and (``want_tangent``) tangents of one Hookean spring term, with its
    forces added to the global ``f`` (skipped when ``f`` is empty).

    The kernels of :mod:`bipanto.elements.compiled` and the Hookean law of
    :meth:`~bipanto.elements.springs.SpringTerm.evaluate` (``ψ_s = k s``, ``ψ = ½ ψ_s s``,
    ``ψ_ss = k``) in one compiled call: the same operations in the same order.
    """
    if truss:
        s = compiled.truss_strain(x, conn, rest)
    else:
        s = compiled.rotation_strain(x, conn, rest)
    psi_s = k * s
    psi = 0.5 * psi_s * s
    if truss:
        fe, K = compiled.truss_force_tangent(x, conn, psi_s, k, want_tangent)
    else:
        fe, K = compiled.rotation_force_tangent(x, conn, psi_s, k, want_tangent)
    if f.size:
        add_term(f, dofs, fe)
    return psi, fe, K
