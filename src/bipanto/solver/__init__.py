"""Constrained Newton–Raphson path solver."""

from .arclength import ArcLengthSolver
from .linear import SingularTangentError, factorize
from .newton import PathSolver, check_path
from .options import ArcLengthOptions, NewtonOptions
from .result import ConvergenceError, PathResult
from .stability import CriticalPoint

__all__ = [
    "ArcLengthOptions",
    "ArcLengthSolver",
    "CriticalPoint",
    "ConvergenceError",
    "NewtonOptions",
    "PathResult",
    "PathSolver",
    "SingularTangentError",
    "check_path",
    "factorize",
]
