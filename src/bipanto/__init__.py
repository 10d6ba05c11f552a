"""bipanto — discrete spring models of (bi-)pantographic metamaterials.

Library layout follows the data flow: :mod:`~bipanto.lattice` (networks) →
:mod:`~bipanto.elements` (kinematics × laws) → :mod:`~bipanto.assembly` →
:mod:`~bipanto.constraints` / :mod:`~bipanto.solver` →
:mod:`~bipanto.experiments`.
Units: mm, N; k_e in N/mm, k_r1 and k_r2 in N·mm/rad.
"""

from .experiments import PAPER_PARAMS, PAPER_START, Experiment, preset
from .lattice import SpringNetwork, bipantographic
from .model import SpringModel
from .simulate import simulate
from .solver import ConvergenceError, NewtonOptions, PathResult

__version__ = "0.1.0"

__all__ = [
    "PAPER_PARAMS",
    "PAPER_START",
    "ConvergenceError",
    "Experiment",
    "NewtonOptions",
    "PathResult",
    "SpringModel",
    "SpringNetwork",
    "bipantographic",
    "preset",
    "simulate",
]
