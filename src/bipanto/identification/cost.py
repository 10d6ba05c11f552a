"""The two residual kinds of the evaluator: the paper's cost and the dense χ².

**Paper cost** (Harsch et al. 2022, eq. 19–20, :class:`CostSettings`, :class:`Target`).

For experiment ``i`` with largest recorded displacement ``u_i,max``, the
record is interpolated (linearly) at ``u_ij = j·u_i,max/n``, ``j = 1..n``
(``n = 20``), giving ``f̄_ij``; with the simulated forces ``f_ij``::

    δ_ij = (f_ij − f̄_ij) / f̄_i,max                           (eq. 19)
    K    = ½ · sqrt( Σ_i Σ_j δ_ij² / N_exp )                  (eq. 20)

``f̄_i,max`` is the largest measured |force| of the record. The residual vector
is ``r = δ / (2 sqrt(N_exp))`` so that ``K = ‖r‖`` (least squares minimises
``½‖r‖² = K²/2``).

Optional full-field term (the paper's outlook): for every ``shapes.csv`` entry
``k`` (vertex position at a displacement ``u > 0``) the two coordinates give
``ρ_ik = sqrt(w_i) · (x_ik − x̄_ik) / u_i,max``, appended to ``δ_i``. With
``w = 1`` a vertex error of 1 % of the largest displacement weighs like a force
error of 1 % of the largest force. ``w = 0`` (default) is exactly eq. 20.

**Dense χ² along branches** of loading–unloading records: :class:`CycleSettings`.

**Dense χ²** (:class:`DenseSettings`, :class:`DenseTarget`): every recorded
sample against the model, whitened by the record's own noise ``σ_i``,
``r_ik = (F_sim(u_ik) − F_ik)/σ_i`` and ``χ² = Σ r²`` (the maximum-likelihood
cost for Gaussian load-cell noise, used by the diagnosis). Each experiment is
solved on a fine path (``steps`` equal increments up to ``u_max`` plus the
``shapes.csv`` displacements); force and ``dF/dp`` are interpolated at the
recorded displacements by a cubic spline through ``(0, 0)`` and the path
(error ``O(h⁴)``, far below load-cell noise for ``h ≈ 0.5 mm``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from ..experiments.recordings import Recording
from ..solver.options import NewtonOptions

#: equilibria per experiment in the paper's cost
PAPER_POINTS = 20
#: equal path increments per experiment of a dense evaluation
DENSE_STEPS = 100
#: path points per u_max along every branch of a cyclic record
CYCLE_STEPS = 50


@dataclass(frozen=True)
class CostSettings:
    """What the cost function computes.

    Attributes
    ----------
    n_points
        Equilibria per experiment (paper: 20).
    shape_weight
        Weight ``w`` of the full-field term, one value or ``name -> w``
        (0: force only, the paper's eq. 20).
    substeps
        Solver steps per cost equilibrium (1: the path is exactly the cost
        points plus the shape displacements). More steps follow the load path
        more closely (fewer Newton branch jumps) at a higher cost.
    options
        Newton options for every simulation (``None``: defaults).
    fd_step
        Relative step of finite differences for parameters without analytic
        sensitivities.
    fd_scheme
        ``"forward"`` or ``"central"``.
    """

    n_points: int = PAPER_POINTS
    shape_weight: float | Mapping[str, float] = 0.0
    substeps: int = 1
    options: NewtonOptions | None = None
    fd_step: float = 1e-6
    fd_scheme: str = "central"
    #: residual kind (see the module docstring)
    kind: ClassVar[str] = "paper"
    #: finite-difference steps are ``fd_step · max(|p|, fd_floor)``
    fd_floor: ClassVar[float] = 1e-8

    def __post_init__(self) -> None:
        if not (isinstance(self.n_points, int) and self.n_points >= 1):
            raise ValueError(
                f"CostSettings.n_points must be an integer >= 1, got {self.n_points!r}"
            )
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(
                f"CostSettings.substeps must be an integer >= 1, got {self.substeps!r}"
            )
        ws = (
            self.shape_weight.values()
            if isinstance(self.shape_weight, Mapping)
            else [self.shape_weight]
        )
        if not all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in ws):
            raise ValueError(f"CostSettings.shape_weight must be >= 0, got {self.shape_weight!r}")
        if not (math.isfinite(self.fd_step) and 0 < self.fd_step < 0.1):
            raise ValueError(f"CostSettings.fd_step must lie in (0, 0.1), got {self.fd_step!r}")
        if self.fd_scheme not in ("forward", "central"):
            raise ValueError(
                f"CostSettings.fd_scheme must be 'forward' or 'central', got {self.fd_scheme!r}"
            )

    def target(self, rec: Recording) -> Target:
        """The cost target of a recording (:func:`make_target`)."""
        return make_target(rec, self)

    def weight(self, name: str) -> float:
        """Full-field weight of experiment ``name``."""
        if isinstance(self.shape_weight, Mapping):
            return float(self.shape_weight.get(name, 0.0))
        return float(self.shape_weight)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (enters checkpoint fingerprints)."""
        sw = (
            dict(self.shape_weight)
            if isinstance(self.shape_weight, Mapping)
            else float(self.shape_weight)
        )
        return {
            "n_points": self.n_points,
            "shape_weight": sw,
            "substeps": self.substeps,
            "options": repr(self.options),
            "fd_step": self.fd_step,
            "fd_scheme": self.fd_scheme,
        }


@dataclass(frozen=True, eq=False)
class Target:
    """What one experiment contributes to the cost.

    Attributes
    ----------
    name, build_args
        Experiment name and :func:`~bipanto.experiments.build` arguments.
    u : (n,) mm
        Cost displacements ``u_max·j/n``.
    measured : (n,) N
        Record interpolated at ``u``.
    f_max : N
        Largest measured |force|.
    interp_var : (n,)
        Variance of an interpolated sample in units of the record's noise
        variance (``w² + (1−w)²`` for interpolation weight ``w``).
    path : (p,) mm
        Displacements the solver is asked for (cost and shape points, substeps).
    force_index : (n,) int
        Position of each ``u`` in ``path``.
    shape_nodes, shape_index, shape_xy : (s,), (s,), (s, 2)
        Node id, position in ``path`` and measured position (mm, frame with
        vertex (0,0) at the origin) of every full-field sample with ``u > 0``.
    shape_origin : (2,) mm
        Reference position of vertex (0, 0) (subtracted from simulated positions).
    weight
        Full-field weight ``w``; shape residuals are dropped when 0.
    length : mm
        Length scale of shape residuals (``u_max``).
    """

    name: str
    build_args: tuple
    u: np.ndarray
    measured: np.ndarray
    f_max: float
    interp_var: np.ndarray
    path: np.ndarray
    force_index: np.ndarray
    shape_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    shape_index: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    shape_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    shape_origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    weight: float = 0.0
    length: float = 1.0

    @property
    def n_residuals(self) -> int:
        """Force residuals plus two per used shape sample."""
        return self.u.size + (2 * self.shape_nodes.size if self.weight > 0 else 0)

    keep = np.zeros(0, int)  # no node positions are needed
    inspect = None

    def finer(self) -> None:
        """No finer path to retry a failed solve on (the cost points are the path)."""
        return None

    def compare(self, force, shape_xy, dforce, dshape, names) -> tuple:
        """``(model values, residuals δ_i, ∂δ_i/∂p or None)`` of one simulation."""
        d = experiment_residuals(self, force, shape_xy)
        jac = experiment_jacobian(self, dforce, dshape, names) if names else None
        return force[self.force_index], d, jac


def make_target(rec: Recording, settings: CostSettings | None = None) -> Target:
    """Cost target of a recording (cost points, interpolated record, solver path)."""
    s = settings or CostSettings()
    n = s.n_points
    u_max = rec.u_max
    u = u_max * np.arange(1, n + 1) / n
    um, fm = rec.loading_curve()
    measured = np.interp(u, um, fm)
    k = np.clip(np.searchsorted(um, u) - 1, 0, um.size - 2)
    w = (um[k + 1] - u) / (um[k + 1] - um[k])
    interp_var = w**2 + (1 - w) ** 2
    f_max = rec.f_max
    if not f_max > 0:
        raise ValueError(f"recording {rec.name}: the measured force is zero everywhere")
    weight = s.weight(rec.name)
    base = u
    nodes = np.zeros(0, int)
    xy = np.zeros((0, 2))
    su = np.zeros(0)
    origin = np.zeros(2)
    if weight > 0 and rec.shapes is not None:
        sh = rec.shapes
        keep = sh.displacement > 0
        net = rec.experiment().network
        nodes = sh.nodes(net)[keep]
        xy, su = sh.xy[keep], sh.displacement[keep]
        origin = net.X[net.vertex(0, 0)].astype(float)
        base = np.union1d(u, su)
        # merge shape displacements that coincide with cost points up to rounding
        base = base[np.r_[True, np.diff(base) > 1e-9 * u_max]]
    starts = np.r_[0.0, base[:-1]]
    frac = np.arange(1, s.substeps + 1) / s.substeps
    path = (starts[:, None] + (base - starts)[:, None] * frac[None, :]).ravel()
    base_index = np.arange(1, base.size + 1) * s.substeps - 1

    def locate(v: np.ndarray) -> np.ndarray:
        return base_index[np.clip(np.searchsorted(base, v - 1e-9 * u_max), 0, base.size - 1)]

    return Target(
        rec.name,
        rec.build_args,
        u,
        measured,
        f_max,
        interp_var,
        path,
        locate(u),
        nodes,
        locate(su),
        xy,
        origin,
        weight,
        u_max,
    )


def experiment_residuals(t: Target, force: np.ndarray, shape_xy: np.ndarray | None) -> np.ndarray:
    """``δ_i`` (and ``ρ_i``) of one experiment, dimensionless, ``(n_residuals,)``.

    ``force`` is the simulated force along ``t.path`` (N, NaN where not reached);
    ``shape_xy`` the simulated ``(s, 2)`` positions of ``t.shape_nodes``.
    """
    d = (force[t.force_index] - t.measured) / t.f_max
    if t.weight > 0 and t.shape_nodes.size:
        rho = math.sqrt(t.weight) * (shape_xy - t.shape_origin - t.shape_xy) / t.length
        d = np.concatenate([d, rho.ravel()])
    return d


def experiment_jacobian(
    t: Target,
    dforce: Mapping[str, np.ndarray],
    dshape: Mapping[str, np.ndarray],
    names: list[str] | tuple[str, ...],
) -> np.ndarray:
    """``∂δ_i/∂p`` for the parameters ``names``, ``(n_residuals, len(names))``.

    ``dforce[p]`` is ``dF/dp`` along ``t.path`` and ``dshape[p]`` the ``(s, 2)``
    position derivatives at the shape samples.
    """
    cols = []
    for p in names:
        c = dforce[p][t.force_index] / t.f_max
        if t.weight > 0 and t.shape_nodes.size:
            c = np.concatenate([c, math.sqrt(t.weight) * np.asarray(dshape[p]).ravel() / t.length])
        cols.append(c)
    return np.stack(cols, axis=1) if cols else np.zeros((t.n_residuals, 0))


def experiment_cost(delta: np.ndarray) -> float:
    """``K_i = ½‖δ_i‖``: the cost of one experiment alone (eq. 20 with N = 1)."""
    return (
        0.5 * float(np.sqrt(np.sum(np.square(delta)))) if np.all(np.isfinite(delta)) else math.inf
    )


def total_cost(deltas: list[np.ndarray]) -> float:
    """``K = ½ sqrt(Σ_i ‖δ_i‖² / N)`` (eq. 20); ``inf`` if a residual is not finite."""
    if not deltas:
        raise ValueError("the cost needs at least one experiment")
    ks = [experiment_cost(d) for d in deltas]
    return math.sqrt(sum(k * k for k in ks) / len(ks)) if all(map(math.isfinite, ks)) else math.inf


def residual_vector(deltas: list[np.ndarray]) -> np.ndarray:
    """``r = [δ_1, δ_2, ...] / (2 sqrt(N))`` with ``‖r‖ = K``."""
    return np.concatenate(deltas) / (2.0 * math.sqrt(len(deltas)))


def jacobian_matrix(jacs: list[np.ndarray]) -> np.ndarray:
    """``∂r/∂p`` stacked like :func:`residual_vector`."""
    return np.vstack(jacs) / (2.0 * math.sqrt(len(jacs)))


@dataclass(frozen=True)
class DenseSettings:
    """The dense χ² residual kind (see the module docstring).

    Attributes
    ----------
    sigma
        Noise σ of each experiment's record, N.
    steps
        Equal path increments per experiment; a path that fails is solved
        once more with ``2·steps + 1`` increments (near a limit point the
        solver's path can depend on the increments).
    options
        Newton options for every simulation (``None``: defaults).
    fd_step, fd_scheme
        Finite differences for parameters without analytic sensitivities.
    keep
        Experiment -> displacements whose node positions are returned (the
        path states nearest to them).
    inspect
        Picklable ``inspect(experiment, result, n_path) -> dict`` run on
        every solved path (e.g. :class:`~bipanto.diagnosis.states.StateInspector`).
    """

    sigma: Mapping[str, float]
    steps: int = DENSE_STEPS
    options: NewtonOptions | None = None
    fd_step: float = 1e-5
    fd_scheme: str = "forward"
    keep: Mapping[str, Sequence[float]] | None = None
    inspect: Callable | None = None
    kind: ClassVar[str] = "dense"
    fd_floor: ClassVar[float] = 1e-3

    def target(self, rec: Recording, steps: int | None = None) -> DenseTarget:
        """The dense target of a recording."""
        n = self.steps if steps is None else steps
        path = dense_path(rec, n)
        want = np.asarray((self.keep or {}).get(rec.name, ()), float)
        keep = np.unique(np.clip(np.searchsorted(path, want - 1e-9), 0, path.size - 1))
        u, f = rec.loading_curve()
        return DenseTarget(
            rec.name,
            rec.build_args,
            u,
            f,
            float(self.sigma[rec.name]),
            path,
            keep,
            self.inspect,
            rec,
            self,
            n,
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {
            "kind": self.kind,
            "sigma": dict(self.sigma),
            "steps": self.steps,
            "options": repr(self.options),
            "fd_step": self.fd_step,
            "fd_scheme": self.fd_scheme,
        }


def dense_path(rec: Recording, steps: int = DENSE_STEPS) -> np.ndarray:
    """Fine solver path of a recording: ``steps`` increments and the shape displacements."""
    u = rec.u_max * np.arange(1, steps + 1) / steps
    if rec.shapes is not None:
        su = np.unique(rec.shapes.displacement[rec.shapes.displacement > 0])
        u = np.union1d(u, su)
        u = u[np.r_[True, np.diff(u) > 1e-9 * rec.u_max]]
    return u


@dataclass(frozen=True, eq=False)
class DenseTarget:
    """What one experiment contributes to the dense χ².

    Attributes
    ----------
    name, build_args
        Experiment name and :func:`~bipanto.experiments.build` arguments.
    u, measured : (n,)
        Recorded displacement (mm) and force (N): every sample.
    sigma
        Noise σ of the record, N.
    path : (m,) mm
        Displacements the solver is asked for.
    keep : (k,) int
        Path positions whose node positions are returned.
    inspect
        See :class:`DenseSettings`.
    recording, settings, steps
        Where the target came from (for :meth:`finer`).
    """

    name: str
    build_args: tuple
    u: np.ndarray
    measured: np.ndarray
    sigma: float
    path: np.ndarray
    keep: np.ndarray
    inspect: Callable | None
    recording: Recording
    settings: DenseSettings
    steps: int
    shape_nodes = np.zeros(0, int)
    shape_index = np.zeros(0, int)
    weight = 0.0

    @property
    def f_max(self) -> float:
        """Largest measured |force|, N."""
        return float(np.max(np.abs(self.measured)))

    def finer(self) -> DenseTarget | None:
        """The same target on a finer path (``2·steps + 1``; once: ``None`` after that)."""
        if self.steps != self.settings.steps:
            return None
        return self.settings.target(self.recording, 2 * self.steps + 1)

    def compare(self, force, shape_xy, dforce, dshape, names) -> tuple:
        """``(F_sim at u, (F_sim − F)/σ, ∂r/∂p or None)`` of one simulation along ``path``."""
        Y = np.stack([force] + [dforce[n] for n in names], axis=1)
        if np.all(np.isfinite(Y)):
            spline = CubicSpline(np.r_[0.0, self.path], np.vstack([np.zeros((1, Y.shape[1])), Y]))
            Z = spline(self.u)
        else:
            Z = np.full((self.u.size, Y.shape[1]), np.nan)
        r = -(self.measured - Z[:, 0]) / self.sigma
        return Z[:, 0], r, (Z[:, 1:] / self.sigma if names else None)


@dataclass(frozen=True)
class CycleSettings(DenseSettings):
    """Dense χ² of loading–unloading records along their branches.

    Every recorded sample ``k`` is compared with the model on *its* branch,
    ``r_k = (F_sim(u_k) − F_k)/σ_i``: the dense χ² generalised to records
    that unload (σ from :func:`~bipanto.experiments.cycles.cycle_noise`). The
    model follows the record's history, the points of
    :func:`~bipanto.experiments.cycles.cyclic_target` with ``steps`` per
    ``u_max`` along every branch (turning points included); its force at a
    sample is a cubic spline (not-a-knot) through the path states of the
    sample's branch from the turning point before it (``O(h⁴)``; linear
    interpolation on 1 mm steps is off by 0.02 N at 50 mm on A1, about the
    load-cell noise). ``keep`` and ``inspect`` are not used.
    """

    steps: int = CYCLE_STEPS

    def target(self, rec: Recording, steps: int | None = None) -> CycleTarget:
        """The samples of ``rec``, the history to simulate and the spline weights."""
        from ..experiments.cycles import cyclic_target

        ct = cyclic_target(rec, self.steps if steps is None else steps)
        P, pb = np.r_[0.0, ct.u], np.r_[0, ct.branch]
        lab = rec.branches.label(rec.displacement.size)
        W = np.zeros((rec.displacement.size, P.size))
        for b in range(int(ct.branch.max()) + 1):
            idx = np.flatnonzero(pb == b)
            idx = np.r_[idx[0] - 1, idx] if b else idx  # from the previous turning point
            idx = idx[np.argsort(P[idx])]
            m = np.flatnonzero(lab == b)
            x = np.clip(rec.displacement[m], P[idx[0]], P[idx[-1]])
            # the spline is linear in the data: its weights are its values on the identity
            W[np.ix_(m, idx)] = CubicSpline(P[idx], np.eye(idx.size))(x)
        u, f, s = rec.displacement.copy(), rec.force.copy(), float(self.sigma[rec.name])
        return CycleTarget(rec.name, rec.build_args, u, f, s, ct.u, np.zeros(0, int), None,
                           rec, self, self.steps, lab, W)  # fmt: skip

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {**super().to_dict(), "kind": "cycles"}


@dataclass(frozen=True, eq=False)
class CycleTarget(DenseTarget):
    """What one loading–unloading record contributes to the dense χ² (:class:`DenseTarget`).

    ``u``, ``measured`` are the samples in time order; ``path`` the history.

    Attributes
    ----------
    branch : (n,) int
        Branch of each sample.
    weights : (n, p + 1)
        ``F(u_k) = Σ_j W_kj F_j`` of the path values with ``F_0 = 0`` at ``u = 0`` prepended.
    """

    branch: np.ndarray
    weights: np.ndarray

    def finer(self) -> None:
        """No retry on another path (the history is the record's)."""
        return None

    def at_samples(self, Y: np.ndarray) -> np.ndarray:
        """Path values ``(p, c)`` at the samples, ``(n, c)``; NaN beyond a failed solve."""
        Y = np.vstack([np.zeros((1, Y.shape[1])), Y])
        ok = np.all(np.isfinite(Y), axis=1)
        Z = self.weights[:, ok] @ Y[ok]
        Z[np.any(self.weights[:, ~ok] != 0, axis=1)] = np.nan
        return Z

    def compare(self, force, shape_xy, dforce, dshape, names) -> tuple:
        """``(F_sim at the samples, (F_sim − F)/σ, ∂r/∂p or None)`` of one simulation."""
        Z = self.at_samples(np.stack([force] + [dforce[n] for n in names], axis=1))
        r = (Z[:, 0] - self.measured) / self.sigma
        return Z[:, 0], r, (Z[:, 1:] / self.sigma if names else None)
