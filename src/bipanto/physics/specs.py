"""Model specifications of the candidate missing physics (the ModelSpec contract).

One spec per candidate, named as the diagnosis refers to them:

==========================  =================================================  ===========
name                        physics                                            extras
==========================  =================================================  ===========
``"self_contact"``          bars may not pass through each other               ``k_c``
``"nonlinear_extension"``   bars stiffen/soften with stretch                   ``c_e``
``"nonlinear_rotation"``    pins stiffen/soften with rotation                  ``c_r1``
``"nonlinear_bending"``     fibre bending stiffens/softens with rotation       ``c_r2``
``"clamp_compliance"``      machine drives the clamp through a series spring   ``k_clamp``
==========================  =================================================  ===========

These five are :data:`CANDIDATES` (the diagnosis's physics; the laws are the
per-family ones of :mod:`~bipanto.physics.spring_laws`). :data:`EXTENSIONS`
adds ``"nonlinear_hinges"`` (:class:`NonlinearRotationSpec`, one law on pins
and/or bending, ``c_r``).

Specs are frozen dataclasses holding settings only (picklable); models are
built inside :meth:`PhysicsSpec.simulate`. Missing extras in ``params`` take
their start values. :class:`Combined` stacks several candidates;
:func:`start_parameters` joins a baseline fit with a candidate's starts.

Example::

    from bipanto import PAPER_PARAMS, preset
    from bipanto.physics import SelfContactSpec
    res = SelfContactSpec(thickness=1.0).simulate(preset("B1"), {**PAPER_PARAMS, "k_c": 10}, u)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..experiments import Experiment
from ..modelspec import BASE_PARAMETERS
from .clamp import ClampSetup, compliant_clamp
from .contact import ContactSettings, ContactTerm
from .laws import ParametricLaw, family_laws
from .model import PhysicsModel
from .spec_base import Bounds, Combined, PhysicsSpec
from .spring_laws import (
    FAMILY_LAW_BOUNDS,
    NonlinearBendingSpec,
    NonlinearPinsSpec,
    SpringLawSpec,
)

__all__ = [
    "CANDIDATES",
    "EXTENSIONS",
    "ClampComplianceSpec",
    "Combined",
    "NonlinearBendingSpec",
    "NonlinearExtensionSpec",
    "NonlinearPinsSpec",
    "NonlinearRotationSpec",
    "PhysicsSpec",
    "SelfContactSpec",
    "SpringLawSpec",
    "candidate",
    "start_parameters",
]


@dataclass(frozen=True)
class SelfContactSpec(PhysicsSpec):
    """Bars may not pass through each other (:mod:`bipanto.physics.contact`).

    Attributes
    ----------
    thickness
        Contact distance (bar thickness), mm.
    touch, layers, exclude, potential
        See :class:`~bipanto.physics.contact.ContactSettings`.
    k_c
        ``(start, lower, upper)`` of the contact stiffness, N/mm.
    fit_thickness
        Also fit the thickness as parameter ``t_c`` (bounds ``t_c_bounds``).
    """

    name: str = "self_contact"
    thickness: float = 1.0
    touch: str = "all"
    layers: tuple[int, ...] | None = None
    exclude: str = "shared_node"
    potential: str = "barrier"
    k_c: Bounds = (10.0, 1e-3, 1e4)
    fit_thickness: bool = False
    t_c_bounds: tuple[float, float] = (0.2, 3.0)

    @property
    def settings(self) -> ContactSettings:
        """The contact settings of this spec."""
        return ContactSettings(
            self.thickness,
            self.touch,
            self.layers,
            self.exclude,
            self.potential,
            True,
            "k_c",
            "t_c" if self.fit_thickness else None,
        )

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        out = {"k_c": tuple(self.k_c)}
        if self.fit_thickness:
            out["t_c"] = (self.thickness, *self.t_c_bounds)
        return out

    def extra_terms(self, experiment: Experiment) -> list:
        return [ContactTerm.build(experiment.network, self.settings)]


#: default (start, lower, upper) of the law coefficient per form, for bars and for
#: hinges (the reasons: :data:`~.spring_laws.FAMILY_LAW_BOUNDS`)
LAW_BOUNDS: dict[str, Bounds] = FAMILY_LAW_BOUNDS["bars"]
ROTATION_LAW_BOUNDS: dict[str, Bounds] = FAMILY_LAW_BOUNDS["pins"]


@dataclass(frozen=True)
class NonlinearExtensionSpec(PhysicsSpec):
    """Bars stiffen or soften with stretch (:mod:`bipanto.physics.laws`).

    Attributes
    ----------
    form
        One of :data:`~bipanto.physics.laws.FORMS`.
    strain_scale
        Reference strain ``(l - l0)/l0``; the law's ``s0`` is this times the
        median rest length of the family's bars (mm).
    families
        Bar families that follow the law.
    c_e
        ``(start, lower, upper)`` of the coefficient; default per form from
        :data:`LAW_BOUNDS`.
    """

    name: str = "nonlinear_extension"
    form: str = "cubic"
    strain_scale: float = 0.05
    families: tuple[str, ...] = ("bar",)
    c_e: Bounds | None = None

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        return {"c_e": tuple(self.c_e or LAW_BOUNDS[self.form])}

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        try:
            return family_laws(
                experiment.network, self.families, self.form, "c_e", self.strain_scale, True
            )
        except ValueError as err:
            raise ValueError(f"{self.name}: {err}") from None


#: hinge selections of :class:`NonlinearRotationSpec`
HINGE_SETS = {
    "all": ("pin", "bend_cell", "bend_vertex"),
    "pin": ("pin",),
    "bending": ("bend_cell", "bend_vertex"),
}


@dataclass(frozen=True)
class NonlinearRotationSpec(PhysicsSpec):
    """Hinges (pins and/or fibre bending) stiffen or soften with rotation.

    Attributes
    ----------
    form
        One of :data:`~bipanto.physics.laws.FORMS`.
    angle_scale
        Reference rotation ``s0``, rad.
    hinges
        ``"all"``, ``"pin"`` or ``"bending"`` (:data:`HINGE_SETS`).
    c_r
        ``(start, lower, upper)`` of the coefficient; default from :data:`ROTATION_LAW_BOUNDS`.
    """

    name: str = "nonlinear_hinges"
    form: str = "cubic"
    angle_scale: float = 0.5
    hinges: str = "all"
    c_r: Bounds | None = None

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        return {"c_r": tuple(self.c_r or ROTATION_LAW_BOUNDS[self.form])}

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        if self.hinges not in HINGE_SETS:
            raise ValueError(f"hinges must be one of {tuple(HINGE_SETS)}, got {self.hinges!r}")
        return family_laws(
            experiment.network, HINGE_SETS[self.hinges], self.form, "c_r", self.angle_scale
        )


@dataclass(frozen=True)
class ClampComplianceSpec(PhysicsSpec):
    """Machine displacement = specimen displacement + F / k_clamp (:mod:`bipanto.physics.clamp`).

    Attributes
    ----------
    k_clamp
        ``(start, lower, upper)`` of the clamp stiffness, N/mm; ``inf`` in the
        parameters means a rigid clamp (the baseline).
    """

    name: str = "clamp_compliance"
    k_clamp: Bounds = (50.0, 0.01, float("inf"))

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        return {"k_clamp": tuple(self.k_clamp)}

    def augment(self, experiment: Experiment) -> ClampSetup | None:
        return compliant_clamp(experiment, "k_clamp")

    def prepare(self, experiment, params):
        if float(params.get("k_clamp", self.k_clamp[0])) == float("inf"):
            from ..simulate import as_experiment

            exp = as_experiment(experiment)
            p = self.resolve(params)
            return exp, PhysicsModel(exp.network, {k: p[k] for k in BASE_PARAMETERS}), None
        return super().prepare(experiment, params)


#: the candidate physics by name (each law acts on one spring family)
CANDIDATES: dict[str, type[PhysicsSpec]] = {
    "self_contact": SelfContactSpec,
    "nonlinear_extension": NonlinearExtensionSpec,
    "nonlinear_rotation": NonlinearPinsSpec,
    "nonlinear_bending": NonlinearBendingSpec,
    "clamp_compliance": ClampComplianceSpec,
}
#: every named model extension: the candidates and the all-hinges law
EXTENSIONS: dict[str, type[PhysicsSpec]] = {
    **CANDIDATES,
    "nonlinear_hinges": NonlinearRotationSpec,
}


def candidate(name: str, **settings) -> PhysicsSpec:
    """A spec of :data:`EXTENSIONS` by name and settings.

    E.g. ``candidate("self_contact", thickness=0.8)`` or
    ``candidate("nonlinear_bending", form="saturating")``.
    """
    if name not in EXTENSIONS:
        raise KeyError(f"unknown model extension {name!r}; known: {', '.join(EXTENSIONS)}")
    return EXTENSIONS[name](**settings)


def start_parameters(spec: PhysicsSpec, baseline: Mapping[str, float]) -> dict[str, float]:
    """Start of a candidate refit: the baseline stiffnesses plus the spec's extra starts."""
    return spec.resolve(
        {
            **{k: v for k, v in baseline.items() if k in BASE_PARAMETERS},
            **{k: v[0] for k, v in spec.extra_defaults.items()},
        }
    )
