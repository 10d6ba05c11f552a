"""Diagnosis: locate where simulation and recording disagree.

* :mod:`~bipanto.diagnosis.residuals` — tests on force residual series (runs,
  lag-1 correlation, block chi-square, onset) and node-wise position residuals;
* :mod:`~bipanto.diagnosis.states` — unphysical simulated states (crossing
  bars, near-zero gaps, extreme strains or rotations) along a path.
"""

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
from .states import StateFlag, StateMeasures, flag_states, state_measures

__all__ = [
    "Mismatch", "PositionMismatch", "StateFlag", "StateMeasures", "block_chi2", "cell_index",
    "flag_states", "lag1_test", "locate", "noise_sigma", "onset", "position_residuals",
    "runs_test", "scan", "state_measures",
]
