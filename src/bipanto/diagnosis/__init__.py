"""Diagnosis: locate where simulation and recording disagree, and name the missing physics.

* :mod:`~bipanto.diagnosis.residuals` — tests on force residual series (runs,
  lag-1 correlation, block chi-square, onset) and node-wise position residuals;
* :mod:`~bipanto.diagnosis.states` — unphysical simulated states (crossing
  bars, near-zero gaps, extreme strains or rotations) along a path;
* :mod:`~bipanto.diagnosis.dense` — a model against every recorded sample,
  noise from the record itself;
* :mod:`~bipanto.diagnosis.screening`, :mod:`~bipanto.diagnosis.selection` —
  candidate signatures, information criteria, tests and hold-outs;
* :mod:`~bipanto.diagnosis.pipeline` — :func:`diagnose`: baseline fit, locate,
  screen, refit each candidate, rank, accept only beyond noise;
* :mod:`~bipanto.diagnosis.concealed` — synthetic data sets with one concealed effect.
"""

from .pipeline import DiagnosisError, candidate_specs, diagnose
from .residuals import (
    Mismatch,
    PositionMismatch,
    block_chi2,
    cell_index,
    lag1_test,
    locate,
    noise_sigma,
    onset,
    position_residuals,
    runs_test,
    scan,
)
from .result import NO_PHYSICS_NEEDED, CandidateResult, Diagnosis, ModelFit
from .states import StateFlag, StateMeasures, flag_states, state_measures

__all__ = [
    "NO_PHYSICS_NEEDED",
    "CandidateResult",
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
    "diagnose",
    "flag_states",
    "lag1_test",
    "locate",
    "noise_sigma",
    "onset",
    "position_residuals",
    "runs_test",
    "scan",
    "state_measures",
]
