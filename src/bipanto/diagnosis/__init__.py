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
  bars (:mod:`~.crossings`), near-zero gaps, extreme strains or rotations);
* :mod:`~bipanto.diagnosis.dense` — what the diagnosis reads from a dense-χ²
  evaluation, per experiment;
* :mod:`~bipanto.diagnosis.screening`, :mod:`~bipanto.diagnosis.selection` —
  candidate signatures and the tests of a candidate against the baseline;
* :mod:`~bipanto.diagnosis.models` — fitting the baseline and each candidate;
* :mod:`~bipanto.diagnosis.pipeline` — :func:`diagnose`: baseline fit, locate,
  screen, refit each candidate, rank, accept only beyond noise;
* :mod:`~bipanto.diagnosis.result` — the records (:class:`Mismatch`,
  :class:`Diagnosis` ...) and their JSON round trip;
"""

from .crossings import CrossingReport, crossings
from .pipeline import DiagnosisError, candidate_specs, diagnose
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
    "Mismatch",
    "ModelFit",
    "PositionMismatch",
    "StateFlag",
    "StateMeasures",
    "block_chi2",
    "candidate_specs",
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
