"""Parameter identification from force–displacement recordings (paper section 3.1).

Owns the one fitting engine: the :class:`Evaluator` of residuals (the paper's
cost, eq. 20, or the dense χ² over every recorded sample), the optimisers of
:func:`fit`, the fit statistics, checkpoints, executors and the sweeps. May
import ``experiments``, ``modelspec``, ``solver``, ``lattice``, ``elements``
and ``io`` (never ``diagnosis``, ``plotting`` or ``cli``).

Everything goes through a :class:`~bipanto.modelspec.ModelSpec` (default the
paper's model), so model extensions with extra parameters are fitted the same
way. Main entry points: :func:`fit`, :class:`Evaluator`, :func:`loss_surface`,
and the sweeps :func:`multistart` and :func:`bootstrap` (serial, processes or Dask).
"""

from .cost import CostSettings, DenseSettings, make_target, total_cost
from .evaluator import Evaluation, Evaluator
from .optimize import METHODS, FitError, LMOptions, fit, levenberg_marquardt
from .parameters import Parameter, Parameters
from .result import ExperimentFit, FitResult
from .sensitivity import LossSurface, leave_one_out, loss_surface, profiles, train_test
from .stats import FitStatistics, dense_statistics, estimate_noise
from .sweep_results import BootstrapResult, MultiStartResult
from .sweeps import FitOptions, RunOptions, bootstrap, multistart

__all__ = [
    "METHODS",
    "BootstrapResult",
    "CostSettings",
    "DenseSettings",
    "Evaluation",
    "Evaluator",
    "ExperimentFit",
    "FitError",
    "FitOptions",
    "FitResult",
    "FitStatistics",
    "LMOptions",
    "LossSurface",
    "MultiStartResult",
    "Parameter",
    "Parameters",
    "RunOptions",
    "bootstrap",
    "dense_statistics",
    "estimate_noise",
    "fit",
    "leave_one_out",
    "levenberg_marquardt",
    "loss_surface",
    "make_target",
    "multistart",
    "profiles",
    "total_cost",
    "train_test",
]
