"""A :class:`~bipanto.model.SpringModel` whose extensions read their own parameters.

The core model knows stiffness parameters only. :class:`PhysicsModel` adds:

* ``parametric_laws`` — per spring family a :class:`~bipanto.physics.laws.ParametricLaw`
  whose coefficient is a model parameter (``c = 0`` leaves the family Hookean);
* parametric extra terms — any extra term with ``with_params(params)``
  (rebuilt when the parameters change, e.g. contact reads ``k_c``) and
  ``parameter_forces(q) -> {name: ElementValues}`` (``∂f/∂p`` at fixed ``q``);

and extends :meth:`force_parameter_derivatives` with those parameters, so the
path solver's implicit differentiation returns ``dF/dp`` for them too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..assembly import assemble_vector
from ..elements.springs import SpringTerm
from ..model import SpringModel
from .laws import ParametricLaw


def _with_params(term, params: Mapping[str, float]):
    return term.with_params(params) if hasattr(term, "with_params") else term


@dataclass(eq=False)
class PhysicsModel(SpringModel):
    """Spring model with parametric laws and parametric extra terms.

    Parameters
    ----------
    network, params, family_parameters, laws, extra_terms
        As :class:`~bipanto.model.SpringModel`; ``params`` also holds the
        extension parameters (e.g. ``c_e``, ``k_c``).
    parametric_laws
        Spring family -> :class:`ParametricLaw` (overrides ``laws`` for that
        family unless its coefficient is 0).
    """

    parametric_laws: Mapping[str, ParametricLaw] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._base_laws = dict(self.laws)
        self._base_terms = tuple(self.extra_terms)
        p = dict(self.params)
        laws = dict(self.laws)
        for fam, pl in self.parametric_laws.items():
            if pl.parameter not in p:
                raise ValueError(f"params is missing the law coefficient {pl.parameter!r}")
            law = pl.law(p[pl.parameter])
            if law is not None:
                laws[fam] = law
        self.laws = laws
        self.extra_terms = [_with_params(t, p) for t in self._base_terms]
        super().__post_init__()

    def with_params(self, params: Mapping[str, float]) -> PhysicsModel:
        """Same network, extensions and sparsity pattern with new parameters."""
        new = PhysicsModel(
            self.network,
            params,
            self.family_parameters,
            self._base_laws,
            self._base_terms,
            self.parametric_laws,
        )
        new._pattern = self._pattern
        return new

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``∂f/∂p`` ``(n_dof,)`` at fixed ``q``: stiffnesses, law coefficients, term parameters."""
        q = np.asarray(q, dtype=float)
        out = super().force_parameter_derivatives(q)

        def add(name: str, vec: np.ndarray) -> None:
            out[name] = out[name] + vec if name in out else vec

        net = self.network
        for fam, pl in self.parametric_laws.items():
            d = pl.derivative(self.params[pl.parameter])
            for t in self._family_terms(fam):
                v = t.with_law(d).evaluate(q, order=1)
                add(pl.parameter, assemble_vector([v.dofs], [v.force], net.n_dof))
        # extra terms' parameter_forces are collected by SpringModel itself
        return out

    def _family_terms(self, family: str):
        """Hookean spring terms of the springs of ``family`` (law replaced by the caller)."""
        net = self.network
        p = self.family_parameters[family]
        k = float(self.params[p])
        out = []
        for kind, conn, rest, labels in (
            ("truss", net.bars, net.l0, net.bar_family),
            ("rotation", net.hinges, net.phi0, net.hinge_family),
        ):
            mask = labels == family
            if mask.any():
                out.append(SpringTerm(kind, conn[mask], rest[mask], k, parameter=p, name=family))
        return out
