"""Candidate missing physics as pluggable model extensions.

* :mod:`~bipanto.physics.contact` — bar self-contact (point–edge barrier or
  penalty), :mod:`~bipanto.physics.contact_fit` — with a fitted thickness;
* :mod:`~bipanto.physics.laws` — nonlinear spring-law families with a fitted coefficient,
  :mod:`~bipanto.physics.spring_laws` — a law on one spring family (bars, pins, bending);
* :mod:`~bipanto.physics.clamp` — compliant clamp in series with the specimen;
* :mod:`~bipanto.physics.plasticity` — elastoplastic pins and bars (history variables);
* :mod:`~bipanto.physics.specs` — one :class:`~bipanto.modelspec.ModelSpec` per
  candidate, the registry :data:`CANDIDATES` and all named extensions :data:`EXTENSIONS`;
* :mod:`~bipanto.physics.instrument` — grip slack and load-cell offset of a test,
  applied to a simulated record (with derivatives), and :class:`InstrumentSpec`
  (a spec behind each test's instrument);
* :mod:`~bipanto.physics.crossings` — crossing bars and gaps of a deformed state.
"""

from .clamp import ClampSetup, MachineSpring, compliant_clamp
from .contact import ContactSettings, ContactTerm, PairRule
from .instrument import (
    INSTRUMENT_PARAMETERS,
    Instrument,
    InstrumentError,
    InstrumentResponse,
    InstrumentSpec,
)
from .laws import FORMS, ParametricLaw
from .model import PhysicsModel
from .plasticity import PlasticLaw, PlasticModel, plastic_model
from .potentials import ContactSettingsError, contact_potential
from .specs import (
    CANDIDATES,
    EXTENSIONS,
    ClampComplianceSpec,
    Combined,
    NonlinearBendingSpec,
    NonlinearExtensionSpec,
    NonlinearPinsSpec,
    NonlinearRotationSpec,
    PhysicsSpec,
    SelfContactSpec,
    SpringLawSpec,
    candidate,
    start_parameters,
)

__all__ = [
    "CANDIDATES",
    "FORMS",
    "INSTRUMENT_PARAMETERS",
    "ClampComplianceSpec",
    "ClampSetup",
    "Combined",
    "ContactSettings",
    "ContactSettingsError",
    "ContactTerm",
    "EXTENSIONS",
    "Instrument",
    "InstrumentError",
    "InstrumentResponse",
    "InstrumentSpec",
    "MachineSpring",
    "NonlinearBendingSpec",
    "NonlinearExtensionSpec",
    "NonlinearPinsSpec",
    "NonlinearRotationSpec",
    "PairRule",
    "ParametricLaw",
    "PhysicsModel",
    "PhysicsSpec",
    "PlasticLaw",
    "PlasticModel",
    "SelfContactSpec",
    "SpringLawSpec",
    "candidate",
    "compliant_clamp",
    "contact_potential",
    "plastic_model",
    "start_parameters",
]
