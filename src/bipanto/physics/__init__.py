"""Candidate missing physics as pluggable model extensions.

* :mod:`~bipanto.physics.contact` — bar self-contact (point–edge barrier or
  penalty), :mod:`~bipanto.physics.contact_fit` — with a fitted thickness;
* :mod:`~bipanto.physics.laws` — nonlinear spring laws with a fitted coefficient;
* :mod:`~bipanto.physics.clamp` — compliant clamp in series with the specimen;
* :mod:`~bipanto.physics.specs` — one :class:`~bipanto.modelspec.ModelSpec` per
  candidate and the registry :data:`CANDIDATES`.
"""

from .clamp import ClampSetup, MachineSpring, compliant_clamp
from .contact import ContactSettings, ContactTerm, PairRule
from .laws import NonlinearLaw, ParametricLaw
from .model import PhysicsModel
from .potentials import ContactSettingsError, contact_potential
from .specs import (
    CANDIDATES,
    ClampComplianceSpec,
    Combined,
    NonlinearExtensionSpec,
    NonlinearRotationSpec,
    PhysicsSpec,
    SelfContactSpec,
    candidate,
    start_parameters,
)

__all__ = [
    "CANDIDATES",
    "ClampComplianceSpec",
    "ClampSetup",
    "Combined",
    "ContactSettings",
    "ContactSettingsError",
    "ContactTerm",
    "MachineSpring",
    "NonlinearExtensionSpec",
    "NonlinearLaw",
    "NonlinearRotationSpec",
    "PairRule",
    "ParametricLaw",
    "PhysicsModel",
    "PhysicsSpec",
    "SelfContactSpec",
    "candidate",
    "compliant_clamp",
    "contact_potential",
    "start_parameters",
]
