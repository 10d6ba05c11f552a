"""Constrained Newton–Raphson path solver."""

from .linear import SingularTangentError, factorize
from .newton import PathSolver, check_path
from .options import NewtonOptions
from .result import ConvergenceError, PathResult

__all__ = [
    "ConvergenceError",
    "NewtonOptions",
    "PathResult",
    "PathSolver",
    "SingularTangentError",
    "check_path",
    "factorize",
]
