"""Elastoplastic springs: rate-independent plasticity with linear kinematic hardening.

A spring of elastic stiffness ``k`` and strain measure ``s`` (``phi - phi0`` in
rad for a pin, ``l - l0`` in mm for a bar) carries a plastic strain ``s_p``
(its history variable). The moment (or force) ``σ = k (s - s_p)`` is bounded
by the yield surface ``|σ - H s_p| ≤ σ_y`` with yield value ``σ_y`` (pins:
``M_y`` in N·mm, bars: ``N_y`` in N) and linear kinematic hardening ``H``
(pins: ``H_p`` in N·mm/rad, bars: ``H_e`` in N/mm; back stress ``H s_p``).

Return mapping (one step from the committed ``s_p,n``, closed form in 1-D)::

    ξ = k (s - s_p,n) - H s_p,n,   f = |ξ| - σ_y
    f ≤ 0:  s_p = s_p,n,                         σ_s = k
    f > 0:  s_p = s_p,n + f/(k + H) · sign ξ,    σ_s = k H/(k + H)   (consistent tangent)

The step is the minimiser over ``s_p`` of the incremental potential
``W(s) = ½ k (s - s_p)² + ½ H s_p² + σ_y |s_p - s_p,n|``, so ``σ = dW/ds`` and
``σ_s = d²W/ds²`` exactly: the law is an ordinary
:class:`~bipanto.elements.laws.Law` of ``s`` at a fixed committed state, and
:class:`~bipanto.elements.springs.SpringTerm` composes it with the kinematics
as for every other law. The energy it reports is ``W`` (stored energy plus the
dissipation of the step). Stored energy ``½ k (s - s_p)² + ½ H s_p²``; each
committed step dissipates ``σ_y |Δs_p|`` (N·mm = mJ for pins and bars alike).

History protocol (what :mod:`bipanto.solver.history` uses):
:meth:`PlasticModel.commit` at converged states only,
:meth:`PlasticModel.history` / :meth:`PlasticModel.restore` to go back when a
step is cut or overshoots, :meth:`PlasticModel.reset` for the virgin state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..model import SpringModel

#: plastic spring family -> (yield parameter, hardening parameter)
PLASTIC_PARAMETERS: dict[str, tuple[str, str]] = {"pin": ("M_y", "H_p"), "bar": ("N_y", "H_e")}
#: units of the plasticity parameters
PLASTIC_UNITS: dict[str, str] = {"M_y": "N·mm", "H_p": "N·mm/rad", "N_y": "N", "H_e": "N/mm"}


@dataclass(eq=False)
class PlasticLaw:
    """Elastoplastic law with linear kinematic hardening and its committed state.

    Parameters
    ----------
    yield_value
        ``σ_y`` > 0 (N·mm for pins, N for bars).
    hardening
        ``H`` ≥ 0 (N·mm/rad or N/mm).
    m
        Number of springs the law serves (state arrays ``(m,)``).

    Attributes
    ----------
    plastic_strain : (m,)
        Committed ``s_p`` (rad or mm).
    dissipated : (m,)
        Energy dissipated per spring since the virgin state, N·mm (mJ).
    """

    yield_value: float
    hardening: float
    m: int
    plastic_strain: np.ndarray = field(init=False)
    dissipated: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.yield_value) and self.yield_value > 0):
            raise ValueError(f"yield value must be positive and finite, got {self.yield_value}")
        if not (math.isfinite(self.hardening) and self.hardening >= 0):
            raise ValueError(f"hardening must be a finite number >= 0, got {self.hardening}")
        self.reset()

    def reset(self) -> None:
        """Virgin state: no plastic strain, nothing dissipated."""
        self.plastic_strain = np.zeros(self.m)
        self.dissipated = np.zeros(self.m)

    def return_map(self, s: np.ndarray, k: np.ndarray):
        """``(s_p, Δγ, plastic)`` of strains ``s`` ``(m,)`` from the committed state."""
        sp0, H = self.plastic_strain, self.hardening
        xi = k * (s - sp0) - H * sp0
        f = np.abs(xi) - self.yield_value
        plastic = f > 0.0
        dgamma = np.where(plastic, f / (k + H), 0.0)
        return sp0 + dgamma * np.sign(xi), dgamma, plastic

    def __call__(self, s: np.ndarray, k: np.ndarray):
        """``W``, ``σ = W_s`` and the consistent tangent ``σ_s`` per spring, ``(m,)`` each."""
        sp, dgamma, plastic = self.return_map(s, k)
        e = s - sp
        H = self.hardening
        psi = 0.5 * k * e * e + 0.5 * H * sp * sp + self.yield_value * dgamma
        return psi, k * e, np.where(plastic, k * H / (k + H), k)

    def stored(self, s: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Stored energy ``½ k (s - s_p)² + ½ H s_p²`` at the committed state, ``(m,)`` N·mm."""
        e = s - self.plastic_strain
        return 0.5 * k * e * e + 0.5 * self.hardening * self.plastic_strain**2

    def commit(self, s: np.ndarray, k: np.ndarray) -> None:
        """Accept the converged strains ``s`` ``(m,)``: update ``s_p`` and the dissipation."""
        sp, dgamma, _ = self.return_map(s, k)
        self.dissipated = self.dissipated + self.yield_value * dgamma
        self.plastic_strain = sp

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """A copy of the committed state."""
        return self.plastic_strain.copy(), self.dissipated.copy()

    def restore(self, state: tuple[np.ndarray, np.ndarray]) -> None:
        """Go back to a state from :meth:`state`."""
        self.plastic_strain, self.dissipated = state[0].copy(), state[1].copy()


@dataclass(eq=False)
class PlasticModel(SpringModel):
    """Spring model whose ``plastic`` families are elastoplastic (:class:`PlasticLaw`).

    Parameters
    ----------
    network, params, family_parameters, laws, extra_terms
        As :class:`~bipanto.model.SpringModel`; ``params`` also holds the yield
        and hardening parameter of each plastic family
        (:data:`PLASTIC_PARAMETERS`: pins ``M_y``, ``H_p``; bars ``N_y``, ``H_e``).
    plastic
        Spring families that yield (``("pin",)``, ``("bar",)`` or both).

    Notes
    -----
    The model carries history: simulate it along a path with
    :func:`bipanto.solver.history.solve_history` (or a monotone
    :meth:`~bipanto.solver.newton.PathSolver.solve_path`, which commits at every
    converged state). :meth:`with_params` returns a model in the virgin state.
    Parameter sensitivities at fixed state are not path sensitivities, so
    :meth:`force_parameter_derivatives` refuses (fit with finite differences).
    """

    plastic: tuple[str, ...] = ("pin",)

    def __post_init__(self) -> None:
        self._base_laws = dict(self.laws)
        laws = dict(self.laws)
        counts = {
            **dict(zip(*np.unique(self.network.hinge_family, return_counts=True))),
            **dict(zip(*np.unique(self.network.bar_family, return_counts=True))),
        }
        for fam in self.plastic:
            if fam not in PLASTIC_PARAMETERS:
                raise ValueError(
                    f"plastic family must be one of {tuple(PLASTIC_PARAMETERS)}, got {fam!r}"
                )
            if fam not in counts:
                raise ValueError(f"the network has no springs of family {fam!r}")
            py, ph = PLASTIC_PARAMETERS[fam]
            missing = [p for p in (py, ph) if p not in self.params]
            if missing:
                raise ValueError(f"params is missing {missing} (plastic {fam} springs)")
            laws[fam] = PlasticLaw(float(self.params[py]), float(self.params[ph]), int(counts[fam]))
        self.laws = laws
        super().__post_init__()

    # -- history protocol ------------------------------------------------------
    def _plastic_terms(self):
        return [t for t in self.terms if isinstance(t.law, PlasticLaw)]

    def commit(self, q: np.ndarray) -> None:
        """Commit the history variables at the converged coordinates ``q`` ``(n_dof,)``."""
        for t in self._plastic_terms():
            t.law.commit(t.strain(q), t.k)

    def history(self) -> list:
        """A copy of every committed history variable (for :meth:`restore`)."""
        return [t.law.state() for t in self._plastic_terms()]

    def restore(self, state: list) -> None:
        """Go back to a committed state from :meth:`history`."""
        for t, st in zip(self._plastic_terms(), state):
            t.law.restore(st)

    def reset(self) -> None:
        """Virgin state (no plastic strain)."""
        for t in self._plastic_terms():
            t.law.reset()

    # -- energies ----------------------------------------------------------------
    def stored_energy(self, q: np.ndarray) -> float:
        """Stored energy at ``q`` with the committed state, N·mm (mJ)."""
        out = 0.0
        for t in [*self.terms, *self.extra_terms]:
            if isinstance(getattr(t, "law", None), PlasticLaw):
                out += float(t.law.stored(t.strain(q), t.k).sum())
            else:
                out += float(t.evaluate(q, order=0).energy.sum())
        return out

    def dissipated_energy(self) -> float:
        """Energy dissipated since the virgin state, N·mm (mJ)."""
        return float(sum(t.law.dissipated.sum() for t in self._plastic_terms()))

    def dissipation(self) -> dict[str, np.ndarray]:
        """Dissipated energy per spring of each plastic family, ``(m,)`` N·mm, network order."""
        return {t.name: t.law.dissipated.copy() for t in self._plastic_terms()}

    def plastic_strain(self) -> dict[str, np.ndarray]:
        """Committed plastic strain per spring of each plastic family, ``(m,)`` rad or mm."""
        return {t.name: t.law.plastic_strain.copy() for t in self._plastic_terms()}

    # -- parameters ----------------------------------------------------------------
    def with_params(self, params: Mapping[str, float]) -> PlasticModel:
        """Same network and sparsity pattern, new parameters, virgin state."""
        new = PlasticModel(
            self.network,
            {**self.params, **dict(params)},
            self.family_parameters,
            self._base_laws,
            self.extra_terms,
            self.plastic,
        )
        new._pattern = self._pattern
        return new

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Not available: ``∂f/∂p`` of a path-dependent model depends on the whole history."""
        raise NotImplementedError(
            "parameter sensitivities of an elastoplastic model depend on the load history; "
            "use finite differences"
        )


def plastic_model(network, params: Mapping[str, float], plastic=("pin",)) -> PlasticModel:
    """A :class:`PlasticModel` of ``network`` with the paper's spring families.

    ``params``: ``k_e``, ``k_r1``, ``k_r2`` and the yield/hardening parameters of
    the ``plastic`` families (:data:`PLASTIC_PARAMETERS`).
    """
    return PlasticModel(network, dict(params), plastic=tuple(plastic))
