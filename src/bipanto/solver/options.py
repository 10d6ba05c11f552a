"""Validated solver options."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class NewtonOptions:
    """Options of the Newton–Raphson path solver.

    Attributes
    ----------
    rtol
        Residual tolerance relative to the load level (the largest reaction
        force on a constrained dof): converged when
        ``‖r‖∞ ≤ rtol · level + atol``.
    atol
        Absolute residual floor, N.
    ctol
        Tolerance on general constraint violations ``‖g‖∞``, mm.
    max_iter
        Newton iterations per (sub)step before the step is cut.
    line_search
        Backtrack on the residual norm when a full step does not reduce it.
    max_backtracks
        Halvings of the step length per line search.
    predictor
        ``"quintic"`` (Hermite extrapolation through the values and slopes dz/du of
        the last three states, the slopes made exact at each state: on A1 its guesses
        start Newton 30-60× closer than the cubic's, so one Newton correction finishes
        a step; 200 to :data:`~bipanto.solver.newton.LARGE_SYSTEM` reduced unknowns
        without multipliers or history, others take the cubic; a path it fails to
        follow, near a limit point, is followed again from the start with the cubic;
        the default),
        ``"cubic"`` (Hermite extrapolation through the values and slopes dz/du
        of the last two states: on A1 its guesses start Newton 10× closer than
        the quadratic's), ``"quadratic"`` (tangent plus the path curvature
        estimated from the change of dz/du between the last two states), ``"tangent"``
        (extrapolate with dz/du from the last tangent),
        ``"secant"`` (extrapolate the last two converged states) or ``"none"``.
    max_cuts
        Step halvings allowed per recorded displacement before giving up.
    max_correction
        Branch-jump guard: a (sub)step whose converged state differs from the
        predictor by more than ``max_correction`` times the predicted increment
        (max norms) is cut and retried smaller. 0 disables the guard.
    on_failure
        ``"raise"`` a :class:`ConvergenceError` (carrying the partial result) or
        ``"return"`` the converged part with ``complete=False`` and a warning.
    linear_solver
        ``"auto"`` (the first installed of PARDISO, CHOLMOD, qdldl, SuperLU),
        ``"pardiso"`` (MKL PARDISO LDLᵀ, the ``pypardiso`` wheel a plain
        install brings on x86-64; symmetric indefinite, reports inertia),
        ``"cholmod"`` (scikit-sparse; SPD tangents, indefinite ones fall back),
        ``"qdldl"`` (LDLᵀ wheel, any platform; inertia) or ``"splu"``
        (SuperLU, always available).
    chord
        Finish the Newton iterations with the last factorisation (chord steps
        instead of a new factorisation) when the last correction's residual
        contraction ``ρ`` predicts that two of them finish, ``ρ² r ≤ chord ·
        tolerance``; 0 disables it (pure Newton: one factorisation per correction).
    factor_precision
        ``"auto"``: a large system (at least
        :data:`~bipanto.solver.newton.LARGE_SYSTEM` reduced unknowns, no
        multipliers) followed under displacement control is factorised by PARDISO
        in single precision, half the memory of its factor (300×300 cells: 1.4
        instead of 2.7 GB); its solves only precondition CG or start Newton
        corrections, which are checked against the double-precision residual.
        ``"double"``: always double precision.
    stability
        Also compute the eigenvalue of smallest magnitude of the reduced
        tangent at every recorded state (costs an eigen-solve per state) and
        its number of negative eigenvalues (``PathResult.negative_eigenvalues``,
        from the LDLᵀ pivots where the linear solver has them).
    """

    rtol: float = 1e-8
    atol: float = 1e-9
    ctol: float = 1e-10
    max_iter: int = 25
    line_search: bool = True
    max_backtracks: int = 8
    predictor: str = "quintic"
    max_cuts: int = 10
    max_correction: float = 1.0
    on_failure: str = "raise"
    linear_solver: str = "auto"
    stability: bool = False
    chord: float = 1.0
    factor_precision: str = "auto"

    def __post_init__(self) -> None:
        for name in ("rtol", "atol", "ctol", "max_correction", "chord"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"NewtonOptions.{name} must be a finite number >= 0, got {v!r}")
        for name in ("max_iter", "max_backtracks", "max_cuts"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"NewtonOptions.{name} must be an integer >= 0, got {v!r}")
        if self.max_iter < 1:
            raise ValueError("NewtonOptions.max_iter must be >= 1")
        choices = {
            "predictor": ("quintic", "cubic", "quadratic", "tangent", "secant", "none"),
            "on_failure": ("raise", "return"),
            "linear_solver": ("auto", "pardiso", "cholmod", "qdldl", "splu"),
            "factor_precision": ("auto", "double"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"NewtonOptions.{name} must be one of {allowed}, got {getattr(self, name)!r}"
                )


@dataclass(frozen=True)
class ArcLengthOptions:
    """Options of the arc-length (Riks) path following.

    Attributes
    ----------
    ds
        First arc-length step, mm (in ``(z, u)`` with weight ``psi`` on ``u``);
        default ``|u_end| / 20``.
    ds_min
        Smallest step before giving up, mm; default ``1e-8 · ds``.
    ds_max
        Largest step, mm; default ``10 · ds``.
    target_iterations
        Corrector iterations per step the step length adapts to.
    max_steps
        Converged steps before the path stops incomplete.
    psi
        Weight of the load parameter ``u`` in the arc length (1: ``u`` counts
        like a node coordinate).
    max_distance
        Branch-jump guard: a corrected state farther than this many step
        lengths from the last one is rejected and the step halved.
    locate
        Locate limit points, bifurcations (inertia changes) and force
        extrema between steps by regula falsi.
    locate_tol
        Stop locating when the monitored quantity (eigenvalue nearest zero,
        or ``dF/ds``) is below this fraction of its bracketing values.
    locate_iterations
        Corrector solves allowed per located point.
    switch_branch
        At the first bifurcation, continue along its buckling mode (onto the
        crossing branch) instead of along the fundamental path.
    """

    ds: float | None = None
    ds_min: float | None = None
    ds_max: float | None = None
    target_iterations: int = 4
    max_steps: int = 500
    psi: float = 1.0
    max_distance: float = 1.5
    locate: bool = True
    locate_tol: float = 1e-9
    locate_iterations: int = 60
    switch_branch: bool = False

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ArcLengthOptions.{name} must be a finite number > 0, got {v!r}")
        for name in ("psi", "max_distance", "locate_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ArcLengthOptions.{name} must be a finite number > 0, got {v!r}")
        for name in ("target_iterations", "max_steps", "locate_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"ArcLengthOptions.{name} must be an integer >= 1, got {v!r}")
