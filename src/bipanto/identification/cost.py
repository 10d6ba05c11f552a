"""The paper's cost function (Harsch et al. 2022, eq. 19–20) and its residual form.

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
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..experiments.recordings import Recording
from ..solver.options import NewtonOptions

#: equilibria per experiment in the paper's cost
PAPER_POINTS = 20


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


def make_target(rec: Recording, settings: CostSettings | None = None) -> Target:
    """Cost target of a recording (cost points, interpolated record, solver path)."""
    s = settings or CostSettings()
    n = s.n_points
    u_max = rec.u_max
    u = u_max * np.arange(1, n + 1) / n
    um, fm = rec.displacement, rec.force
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
        nodes = np.array(
            [net.vertex(int(i), int(j)) for i, j in zip(sh.row[keep], sh.col[keep])], dtype=int
        )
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
