"""Parameter identification from force–displacement recordings (paper section 3.1).

Everything goes through a :class:`~bipanto.modelspec.ModelSpec` (default the
paper's model), so model extensions with extra parameters are fitted the same
way. Main entry points: :func:`fit`, :class:`Evaluator`, :func:`loss_surface`,
and the sweeps :func:`multistart` and :func:`bootstrap` (serial, processes or Dask).
"""

from .cost import CostSettings, make_target, total_cost
from .evaluation import Evaluation
from .evaluator import Evaluator
from .optimize import METHODS, FitError, fit
from .parameters import Parameter, Parameters
from .result import ExperimentFit, FitResult
from .sensitivity import LossSurface, leave_one_out, loss_surface, profiles, train_test
from .stats import estimate_noise
from .sweep_results import BootstrapResult, MultiStartResult
from .sweeps import bootstrap, multistart
from .synthetic import synthesize

__all__ = [
    "METHODS",
    "BootstrapResult",
    "CostSettings",
    "Evaluation",
    "Evaluator",
    "ExperimentFit",
    "FitError",
    "FitResult",
    "LossSurface",
    "MultiStartResult",
    "Parameter",
    "Parameters",
    "bootstrap",
    "estimate_noise",
    "fit",
    "leave_one_out",
    "loss_surface",
    "make_target",
    "multistart",
    "profiles",
    "synthesize",
    "total_cost",
    "train_test",
]
