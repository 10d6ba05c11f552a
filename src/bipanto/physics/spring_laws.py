"""A nonlinear law on one spring family: bars, pins or fibre bending, either sign.

:class:`SpringLawSpec` lets exactly one family of springs follow a
:mod:`~bipanto.physics.laws` form with its own coefficient, so that laws of
different families can be fitted side by side (:class:`~.spec_base.Combined`):

===========  =================================================  ===========  ============
``springs``  springs (stiffness)                                coefficient  ``scale``
===========  =================================================  ===========  ============
``bars``     every bar (``k_e``)                                ``c_e``      0.05 (strain)
``pins``     pin rotational springs (``k_r1``)                  ``c_r1``     0.5 rad
``bending``  fibre bending in cells and across vertices (k_r2)  ``c_r2``     0.5 rad
===========  =================================================  ===========  ============

Hardening is ``c > 0`` and softening ``c < 0`` for the cubic, quadratic (in
tension) and saturating forms; the exponential form only hardens. The named
specs :class:`NonlinearPinsSpec` (``"nonlinear_rotation"``) and
:class:`NonlinearBendingSpec` (``"nonlinear_bending"``) are the pins-only and
bending-only cases; bars only is :class:`~.specs.NonlinearExtensionSpec`.
``∂F/∂c`` comes from the law's coefficient derivative by implicit
differentiation (:class:`~.model.PhysicsModel`), as for every spec.

Example::

    from bipanto import PAPER_PARAMS, preset
    from bipanto.physics import NonlinearPinsSpec
    spec = NonlinearPinsSpec(form="saturating")
    res = spec.simulate(preset("A1"), {**PAPER_PARAMS, "c_r1": -2.0}, [10, 25, 50])
"""

from __future__ import annotations

from dataclasses import dataclass

from ..experiments import Experiment
from .laws import FORMS, LawError, ParametricLaw, family_laws
from .spec_base import Bounds, PhysicsSpec

#: springs -> (families, coefficient name, default reference strain)
SPRING_SETS: dict[str, tuple[tuple[str, ...], str, float]] = {
    "bars": (("bar",), "c_e", 0.05),
    "pins": (("pin",), "c_r1", 0.5),
    "bending": (("bend_cell", "bend_vertex"), "c_r2", 0.5),
}

#: default (start, lower, upper) of the coefficient per form and springs. Softening
#: cubic bounds keep the tangent positive up to |s| ≈ 3.3 s0 (bars, c ≥ -0.03) or
#: 1.8 s0 (hinges, c ≥ -0.1); a hardening saturating law (c ≤ 0.15) locks at
#: 2.6 s0 — beyond the 0.11 strain (2.3 s0) and 1.1 rad (2.2 s0) that the paper's
#: tests reach at 50 mm. The saturating form softens without a limit point.
FAMILY_LAW_BOUNDS: dict[str, dict[str, Bounds]] = {
    "bars": {
        "cubic": (0.0, -0.03, 20.0),
        "quadratic": (0.0, -0.5, 0.5),
        "exponential": (1.0, 0.0, 5.0),
        "saturating": (0.0, -10.0, 0.15),
    },
    "pins": {
        "cubic": (0.0, -0.1, 20.0),
        "quadratic": (0.0, -0.5, 0.5),
        "exponential": (1.0, 0.0, 5.0),
        "saturating": (0.0, -10.0, 0.15),
    },
}
FAMILY_LAW_BOUNDS["bending"] = FAMILY_LAW_BOUNDS["pins"]


@dataclass(frozen=True)
class SpringLawSpec(PhysicsSpec):
    """One spring family follows a nonlinear law with its own coefficient.

    Attributes
    ----------
    name
        Spec name (reports, the diagnosis).
    springs
        ``"bars"``, ``"pins"`` or ``"bending"`` (:data:`SPRING_SETS`).
    form
        One of :data:`~bipanto.physics.laws.FORMS`.
    scale
        Reference strain ``s0``: relative strain for bars (times the median rest
        length), rad for hinges; ``None`` takes the default of :data:`SPRING_SETS`.
    coefficient
        ``(start, lower, upper)`` of the coefficient; ``None`` takes
        :data:`FAMILY_LAW_BOUNDS`.
    """

    name: str = "nonlinear_spring_law"
    springs: str = "pins"
    form: str = "cubic"
    scale: float | None = None
    coefficient: Bounds | None = None

    def __post_init__(self) -> None:
        if self.springs not in SPRING_SETS:
            raise ValueError(
                f"{self.name}: springs must be one of {tuple(SPRING_SETS)}, got {self.springs!r}"
            )
        if self.form not in FORMS:
            raise LawError(f"{self.name}: law form must be one of {FORMS}, got {self.form!r}")

    @property
    def parameter(self) -> str:
        """Name of the law coefficient (``c_e``, ``c_r1`` or ``c_r2``)."""
        return SPRING_SETS[self.springs][1]

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        bounds = self.coefficient or FAMILY_LAW_BOUNDS[self.springs][self.form]
        return {self.parameter: tuple(bounds)}

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        families, parameter, default = SPRING_SETS[self.springs]
        scale = default if self.scale is None else self.scale
        laws = family_laws(experiment.network, families, self.form, parameter, scale)
        if not laws:
            raise ValueError(f"{self.name}: the network has no {self.springs} springs")
        return laws


@dataclass(frozen=True)
class NonlinearPinsSpec(SpringLawSpec):
    """Only the pins (``k_r1``) stiffen or soften with rotation (coefficient ``c_r1``)."""

    name: str = "nonlinear_rotation"
    springs: str = "pins"


@dataclass(frozen=True)
class NonlinearBendingSpec(SpringLawSpec):
    """Only fibre bending (``k_r2``, in cells and across vertices) follows the law (``c_r2``)."""

    name: str = "nonlinear_bending"
    springs: str = "bending"
