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

from ..assembly import assemble_vector
from ..model import SpringModel
from ..modelspec import BASE_PARAMETERS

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
    names
        Parameter names of ``yield_value`` and ``hardening`` (for sensitivities).

    Attributes
    ----------
    plastic_strain : (m,)
        Committed ``s_p`` (rad or mm).
    dissipated : (m,)
        Energy dissipated per spring since the virgin state, N·mm (mJ).
    sensitivity : dict name -> (m,)
        ``d s_p / d p`` of the committed state along the path (path sensitivities).
    """

    yield_value: float
    hardening: float
    m: int
    names: tuple[str, str] = ("yield", "hardening")
    plastic_strain: np.ndarray = field(init=False)
    dissipated: np.ndarray = field(init=False)
    sensitivity: dict[str, np.ndarray] = field(init=False)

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
        self.sensitivity = {}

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

    def state(self) -> tuple:
        """A copy of the committed state (with its sensitivities)."""
        return self.plastic_strain.copy(), self.dissipated.copy(), dict(self.sensitivity)

    def restore(self, state: tuple) -> None:
        """Go back to a state from :meth:`state`."""
        self.plastic_strain, self.dissipated = state[0].copy(), state[1].copy()
        self.sensitivity = dict(state[2])

    # -- path sensitivities ------------------------------------------------------
    def _step(self, s: np.ndarray, k: np.ndarray):
        xi = k * (s - self.plastic_strain) - self.hardening * self.plastic_strain
        return np.sign(xi), np.abs(xi) - self.yield_value > 0.0

    def stress_derivatives(
        self, s: np.ndarray, k: np.ndarray, dk: dict[str, np.ndarray]
    ) -> dict[str, np.ndarray]:
        """``∂σ/∂p`` at fixed strains ``s`` ``(m,)`` for the parameters of ``dk``.

        ``dk[p]`` is ``∂k/∂p`` per spring. An elastic step ``σ = k (s − s_p,n)``
        depends on ``p`` through ``k`` and the committed ``s_p,n(p)``
        (:attr:`sensitivity`); a plastic step ``σ = k (H s + σ_y n)/(k + H)``
        (``n = sign ξ``) does not depend on ``s_p,n`` at all.
        """
        n, plastic = self._step(s, k)
        H, sy, sp0 = self.hardening, self.yield_value, self.plastic_strain
        out = {}
        for p, dkp in dk.items():
            dy, dh = float(p == self.names[0]), float(p == self.names[1])
            el = dkp * (s - sp0) - k * self.sensitivity.get(p, 0.0)
            pl = (dkp * H * (H * s + sy * n) + dy * k * n * (k + H) + dh * k * (k * s - sy * n)) / (
                k + H
            ) ** 2
            out[p] = np.where(plastic, pl, el)
        return out

    def commit_sensitivity(
        self, s: np.ndarray, k: np.ndarray, ds: dict[str, np.ndarray], dk: dict[str, np.ndarray]
    ) -> None:
        """Update :attr:`sensitivity` with a converged step (before :meth:`commit`).

        ``ds[p]`` is the total ``ds/dp`` of the step; a plastic step has
        ``s_p = (k s − σ_y n)/(k + H)``, an elastic one keeps ``s_p,n``.
        """
        n, plastic = self._step(s, k)
        H, sy = self.hardening, self.yield_value
        new = {}
        for p, dkp in dk.items():
            dy, dh = float(p == self.names[0]), float(p == self.names[1])
            pl = (dkp * s + k * ds[p] - n * dy) / (k + H) - (k * s - sy * n) * (dkp + dh) / (
                k + H
            ) ** 2
            new[p] = np.where(plastic, pl, self.sensitivity.get(p, 0.0) + np.zeros_like(s))
        self.sensitivity = new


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
    Parameter sensitivities are path sensitivities: :meth:`force_parameter_derivatives`
    uses the committed ``d s_p/d p`` that :meth:`commit_sensitivity` carries
    along the path (:func:`~bipanto.solver.history.solve_history` with
    ``sensitivities=True`` calls it at every converged step).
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
            laws[fam] = PlasticLaw(
                float(self.params[py]), float(self.params[ph]), int(counts[fam]), (py, ph)
            )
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

    def _dk(self, t) -> dict[str, np.ndarray]:
        labels = t.parameter_labels()
        names = {str(p) for u in self.terms for p in np.unique(u.parameter_labels()) if p}
        names.update(n for fam in self.plastic for n in PLASTIC_PARAMETERS[fam])
        return {p: (labels == p).astype(float) for p in sorted(names)}

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``∂f/∂p`` at fixed ``q`` and the committed state's path sensitivities, ``(n_dof,)``.

        Hookean springs give ``f/k``; plastic ones
        :meth:`PlasticLaw.stress_derivatives` (which includes ``∂s_p,n/∂p``).
        """
        out: dict[str, np.ndarray] = {}
        for t in self.terms:
            s, s_q, _ = t._kinematics(q, order=1)
            dk = self._dk(t)
            if isinstance(t.law, PlasticLaw):
                dsig = t.law.stress_derivatives(s, t.k, dk)
            else:
                sig = t.law(s, t.k)[1]
                dsig = {p: v * sig / t.k for p, v in dk.items()}
            for p, v in dsig.items():
                vec = assemble_vector([t.dofs], [v[:, None] * s_q], self.n_dof)
                out[p] = out[p] + vec if p in out else vec
        if self.extra_terms:
            raise NotImplementedError(
                "plastic models with extra energy terms have no sensitivities"
            )
        return out

    def commit_sensitivity(self, q: np.ndarray, dq: dict[str, np.ndarray]) -> None:
        """Carry ``d s_p/d p`` over the converged step to ``q`` (``dq[p]``: ``dq/dp``).

        Call before :meth:`commit` (it uses the committed state as the step start).
        """
        for t in self._plastic_terms():
            s, s_q, _ = t._kinematics(q, order=1)
            dk = self._dk(t)
            ds = {p: np.einsum("md,md->m", s_q, dq[p][t.dofs]) for p in dk}
            t.law.commit_sensitivity(s, t.k, ds, dk)


@dataclass(frozen=True)
class PlasticitySpec:
    """Candidate model: elastoplastic pins (``"plasticity"``) or bars (``"plasticity_bars"``).

    A :class:`~bipanto.modelspec.ModelSpec` whose paths have memory: ``simulate``
    follows the displacements in time order (any history) and returns path
    sensitivities of all parameters.

    Attributes
    ----------
    family
        ``"pin"`` (parameters ``M_y``, ``H_p``) or ``"bar"`` (``N_y``, ``H_e``).
    yield_bounds, hardening_bounds
        ``(start, lower, upper)`` of the yield value and the hardening.
    """

    family: str = "pin"
    yield_bounds: tuple[float, float, float] | None = None
    hardening_bounds: tuple[float, float, float] | None = None
    #: the spec follows histories itself (no dispatch to the elastic history solver)
    history = True

    def __post_init__(self) -> None:
        if self.family not in PLASTIC_PARAMETERS:
            raise ValueError(
                f"family must be one of {tuple(PLASTIC_PARAMETERS)}, got {self.family!r}"
            )

    @property
    def name(self) -> str:
        return "plasticity" if self.family == "pin" else "plasticity_bars"

    @property
    def parameters(self) -> tuple[str, ...]:
        return (*BASE_PARAMETERS, *PLASTIC_PARAMETERS[self.family])

    @property
    def extra_defaults(self) -> dict[str, tuple[float, float, float]]:
        py, ph = PLASTIC_PARAMETERS[self.family]
        # yield at ~0.1 rad of a 15 N·mm/rad pin or ~0.1 mm of a 15 N/mm bar
        return {
            py: self.yield_bounds or (1.5, 1e-3, 1e3),
            ph: self.hardening_bounds or (5.0, 0.0, 1e3),
        }

    def simulate(self, experiment, params, displacements, sensitivities=False, options=None):
        """Machine force along ``displacements`` (time order, from the virgin state)."""
        from ..simulate import as_experiment
        from ..solver.history import solve_history
        from ..solver.newton import PathSolver

        exp = as_experiment(experiment)
        p = {k: float(params[k]) for k in self.parameters}
        model = plastic_model(exp.network, p, (self.family,))
        solver = PathSolver(model, exp.reduction(), options)
        return solve_history(solver, displacements, name=exp.name, sensitivities=sensitivities)


def plastic_model(network, params: Mapping[str, float], plastic=("pin",)) -> PlasticModel:
    """A :class:`PlasticModel` of ``network`` with the paper's spring families.

    ``params``: ``k_e``, ``k_r1``, ``k_r2`` and the yield/hardening parameters of
    the ``plastic`` families (:data:`PLASTIC_PARAMETERS`).
    """
    return PlasticModel(network, dict(params), plastic=tuple(plastic))
