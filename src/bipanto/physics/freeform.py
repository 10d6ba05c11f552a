"""A free-form spring law: a smooth monotone stiffness curve, for when no parametric form fits.

:class:`FreeFormLaw` has the tangent stiffness ``psi_ss = k φ(|s|)`` in the
family's strain measure ``s`` (mm for bars, rad for hinges), with

    φ(x) = 1 + Σ_i δ_i I_i(x),    I_i = Σ_{j ≥ i} B_j,

``B_j`` the clamped cubic B-splines on ``[0, x_max]`` with ``n`` equal intervals
and ``i = 2 … n + 2`` (``I_i`` rises monotonically from 0 to 1; starting at
``i = 2`` keeps ``φ'(0) = 0``, so ``φ`` is C² in ``s``). All ``δ_i ≥ 0`` stiffens
and all ``≤ 0`` softens, monotonically in ``|s|``; beyond ``x_max`` the stiffness
stays at ``φ(x_max)``. Force and energy are the exact integrals:
``psi_s = k sign(s) ∫₀^{|s|} φ``, ``psi = k ∫₀^{|s|}∫₀^t φ``. ``δ = 0`` is Hookean.
The law is linear in ``k`` and in every ``δ_i``; ``∂(psi, psi_s, psi_ss)/∂δ_i`` is
the same construction with ``φ`` replaced by ``I_i`` (:meth:`FreeFormLaw.derivative`).

:class:`FreeFormSpec` puts it on one spring family with parameters
``a_<springs>_<i>`` (``δ_i = sign · a_i``, ``a_i ≥ 0``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline

from ..assembly import assemble_vector
from ..elements.springs import SpringTerm
from .model import PhysicsModel
from .spec_base import Bounds, PhysicsSpec
from .spring_laws import SPRING_SETS


def _basis(x_max: float, n: int) -> tuple[BSpline, BSpline, BSpline]:
    """The monotone basis ``I_i`` and its first and second antiderivatives (vector splines)."""
    t = np.r_[[0.0] * 3, np.linspace(0.0, x_max, n + 1), [x_max] * 3]
    nb = len(t) - 4
    # I_i = Σ_{j ≥ i} B_j as coefficients (row j, column i: 1 where j ≥ i), i = 2 .. nb-1
    coef = np.tril(np.ones((nb, nb)))[:, 2:]
    b0 = BSpline(t, coef, 3, extrapolate=False)
    return b0, b0.antiderivative(1), b0.antiderivative(2)


@dataclass(frozen=True)
class FreeFormLaw:
    """Tangent stiffness ``k φ(|s|)`` (see the module docstring).

    Attributes
    ----------
    x_max
        End of the spline, in the strain's unit (mm or rad), > 0.
    delta
        Coefficients ``δ_i``, one per interval plus one (``n + 1``).
    only
        ``None``; or the index of one coefficient: the law is then ``∂/∂δ_only``
        of the law (a law-like triple, for sensitivities).
    """

    x_max: float
    delta: tuple[float, ...]
    only: int | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.x_max) and self.x_max > 0):
            raise ValueError(f"free-form law: x_max must be > 0, got {self.x_max!r}")
        if len(self.delta) < 2:
            raise ValueError("free-form law: needs at least 2 coefficients (1 interval)")
        object.__setattr__(self, "delta", tuple(float(d) for d in self.delta))

    @property
    def n(self) -> int:
        """Spline intervals."""
        return len(self.delta) - 1

    def basis(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``I``, ``∫I``, ``∬I`` at ``x ≥ 0``, each ``(len(x), n + 1)``, flat beyond ``x_max``."""
        b0, b1, b2 = _basis(self.x_max, self.n)
        xm = self.x_max
        xc = np.clip(x, 0.0, xm)
        I0, I1, I2 = b0(xc), b1(xc), b2(xc)
        over = np.maximum(x - xm, 0.0)[:, None]
        e0, e1, e2 = b0(np.array([xm])), b1(np.array([xm])), b2(np.array([xm]))
        I2 = np.where(over > 0, e2 + e1 * over + 0.5 * e0 * over**2, I2)
        I1 = np.where(over > 0, e1 + e0 * over, I1)
        I0 = np.where(over > 0, e0, I0)
        return I0, I1, I2

    def __call__(self, s: np.ndarray, k: np.ndarray):
        s = np.asarray(s, float)
        x = np.abs(s).ravel()
        I0, I1, I2 = self.basis(x)
        if self.only is None:
            d = np.asarray(self.delta)
            phi, a1, a2 = 1.0 + I0 @ d, x + I1 @ d, 0.5 * x * x + I2 @ d
        else:
            phi, a1, a2 = I0[:, self.only], I1[:, self.only], I2[:, self.only]
        sg = np.sign(s).ravel()
        shape = s.shape
        return (k * a2.reshape(shape), k * (sg * a1).reshape(shape), k * phi.reshape(shape))

    def derivative(self, i: int) -> FreeFormLaw:
        """``∂(psi, psi_s, psi_ss)/∂δ_i`` as a law-like triple."""
        return FreeFormLaw(self.x_max, self.delta, i)

    def stiffness(self, s: np.ndarray) -> np.ndarray:
        """``φ(|s|)``: tangent stiffness per unit ``k``."""
        return 1.0 + self.basis(np.abs(np.asarray(s, float)))[0] @ np.asarray(self.delta)


@dataclass(eq=False)
class FreeFormModel(PhysicsModel):
    """A :class:`~.model.PhysicsModel` whose ``families`` follow a :class:`FreeFormLaw`.

    ``coefficients`` are the parameter names of ``δ_i`` (times ``sign``).
    """

    families: tuple[str, ...] = ()
    coefficients: tuple[str, ...] = ()
    x_max: float = 1.0
    sign: float = 1.0

    def __post_init__(self) -> None:
        self.freeform = FreeFormLaw(
            self.x_max, tuple(self.sign * float(self.params[c]) for c in self.coefficients)
        )
        self.laws = {**dict(self.laws), **dict.fromkeys(self.families, self.freeform)}
        super().__post_init__()
        self._base_laws = {k: v for k, v in self._base_laws.items() if k not in self.families}

    @classmethod
    def extend(
        cls, model: PhysicsModel, params: Mapping[str, float], families, spec: FreeFormSpec
    ) -> FreeFormModel:
        """``model`` with ``families`` following the free-form law of ``spec``."""
        return cls(
            model.network, dict(params), model.family_parameters, model._base_laws,
            model._base_terms, model.parametric_laws, tuple(families), spec.coefficients,
            spec.x_max, spec.sign,
        )  # fmt: skip

    def with_params(self, params: Mapping[str, float]) -> FreeFormModel:
        new = FreeFormModel(
            self.network, {**self.params, **dict(params)}, self.family_parameters,
            self._base_laws, self._base_terms, self.parametric_laws,
            self.families, self.coefficients, self.x_max, self.sign,
        )  # fmt: skip
        new._pattern = self._pattern
        return new

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        out = super().force_parameter_derivatives(q)
        net = self.network
        for i, name in enumerate(self.coefficients):  # a few coefficients, not springs
            law = self.freeform.derivative(i)
            vec = np.zeros(net.n_dof)
            for fam in self.families:
                for t in PhysicsModel._family_terms(self, fam):
                    v = SpringTerm.with_law(t, law).evaluate(np.asarray(q, float), order=1)
                    vec += self.sign * assemble_vector([v.dofs], [v.force], net.n_dof)
            out[name] = vec
        return out


@dataclass(frozen=True)
class FreeFormSpec(PhysicsSpec):
    """One spring family follows a :class:`FreeFormLaw`.

    Attributes
    ----------
    springs
        ``"bars"``, ``"pins"`` or ``"bending"`` (as :class:`~.spring_laws.SpringLawSpec`).
    x_max
        Strain range of the spline (mm for bars, rad for hinges).
    intervals
        Spline intervals ``n`` (``n + 1`` coefficients); fewer is smoother.
    sign
        +1 stiffening, −1 softening.
    bound
        Upper bound of each ``a_i``.
    base
        The model the law sits on (default the paper's model): its other laws,
        extra terms and clamp augmentation are kept (e.g. contact, a compliant
        clamp, while the free form replaces a parametric law of ``springs``).
    """

    name: str = "free_form"
    springs: str = "pins"
    x_max: float = 1.0
    intervals: int = 3
    sign: float = 1.0
    bound: float = 20.0
    coefficient_start: float = field(default=0.05)
    base: PhysicsSpec = field(default_factory=PhysicsSpec)

    @property
    def coefficients(self) -> tuple[str, ...]:
        """``a_<springs>_<i>``, ``i = 0 … intervals``."""
        return tuple(f"a_{self.springs}_{i}" for i in range(self.intervals + 1))

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        hi = self.bound if self.sign > 0 else 1.0 / (self.intervals + 1)
        own = dict.fromkeys(self.coefficients, (self.coefficient_start, 0.0, hi))
        return {**self.base.extra_defaults, **own}

    def parametric_laws(self, experiment):
        return self.base.parametric_laws(experiment)

    def extra_terms(self, experiment):
        return self.base.extra_terms(experiment)

    def augment(self, experiment):
        return self.base.augment(experiment)

    def prepare(self, experiment, params):
        p = self.resolve(params)
        sim, model, setup = self.base.prepare(experiment, p)
        if type(model) is not PhysicsModel:
            raise ValueError(f"{self.name}: the free-form law sits on a PhysicsModel only")
        new = FreeFormModel.extend(model, p, SPRING_SETS[self.springs][0], self)
        return sim, new, setup

    def law(self, params: Mapping[str, float]) -> FreeFormLaw:
        """The law at ``params``."""
        return FreeFormLaw(
            self.x_max, tuple(self.sign * float(params[c]) for c in self.coefficients)
        )


def parametric_stiffness(
    spec: PhysicsSpec, experiment, params: Mapping[str, float], family: str, s: np.ndarray
) -> np.ndarray:
    """Tangent stiffness ``psi_ss(s)`` of ``family`` under a parametric-law spec.

    For drawing an accepted parametric form beside a free-form curve
    (:func:`~bipanto.plotting.defects.freeform_plot`); Hookean when the spec
    sets no law on the family or its coefficient is 0.
    """
    from ..model import DEFAULT_FAMILY_PARAMETERS

    s = np.asarray(s, float)
    k = float(params[DEFAULT_FAMILY_PARAMETERS[family]])
    pl = spec.parametric_laws(experiment).get(family)
    law = pl.law(params[pl.parameter]) if pl is not None else None
    return k * np.ones_like(s) if law is None else law(s, np.full_like(s, k))[2]
