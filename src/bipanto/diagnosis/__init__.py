"""Diagnosis: locate where simulation and recording disagree, and name the missing physics.

Owns the tests on residuals, the unphysical-state checks, the candidate
screening, the model-choice tests and the diagnosis pipeline; a client of
:mod:`bipanto.identification` (every fit and evaluation goes through its
evaluator and :func:`~bipanto.identification.fit`). May import
``identification``, ``physics``, ``experiments``, ``modelspec``, ``solver``,
``lattice``, ``elements`` and ``io``; ``plotting`` only lazily, for figures.

* :mod:`~bipanto.diagnosis.residuals` — tests on force residual series (runs,
  lag-1 correlation, block chi-square, onset); :mod:`~.positions` —
  node-wise position residuals;
* :mod:`~bipanto.diagnosis.states` — unphysical simulated states (crossing
  bars (:mod:`bipanto.physics.crossings`), near-zero gaps, extreme strains or rotations);
* :mod:`~bipanto.diagnosis.dense` — what the diagnosis reads from a dense-χ²
  evaluation, per experiment;
* :mod:`~bipanto.diagnosis.screening`, :mod:`~bipanto.diagnosis.selection` —
  candidate signatures and the tests of a candidate against the baseline;
* :mod:`~bipanto.diagnosis.models` — options, candidates as terms, fitting the
  baseline and joint models;
* :mod:`~bipanto.diagnosis.pipeline` — :func:`diagnose`: baseline fit, locate,
  forward selection of a joint model (screen, refit, accept only beyond noise),
  what stays unexplained;
* :mod:`~bipanto.diagnosis.result` — the records (:class:`Mismatch`,
  :class:`Diagnosis` ...) and their JSON round trip.

The synthetic data sets that prove it are made by :mod:`bipanto.synthetic`
(``scripts/make_concealed.py``) and ``scripts/make_openworld.py``.
"""

from ..physics.crossings import CrossingReport, crossings
from .pipeline import DiagnosisError, DiagnosisOptions, candidate_terms, diagnose
from .positions import PositionMismatch, cell_index, position_residuals
from .residuals import block_chi2, lag1_test, locate, onset, runs_test, scan
from .result import NO_PHYSICS_NEEDED, CandidateResult, Diagnosis, Mismatch, ModelFit
from .states import StateFlag, StateMeasures, flag_states, state_measures

__all__ = [
    "NO_PHYSICS_NEEDED",
    "CandidateResult",
    "CrossingReport",
    "Diagnosis",
    "DiagnosisError",
    "DiagnosisOptions",
    "Mismatch",
    "ModelFit",
    "PositionMismatch",
    "StateFlag",
    "StateMeasures",
    "block_chi2",
    "candidate_terms",
    "cell_index",
    "crossings",
    "diagnose",
    "flag_states",
    "lag1_test",
    "locate",
    "onset",
    "position_residuals",
    "runs_test",
    "scan",
    "state_measures",
]
