"""The paper's cost (eq. 20) for records with loading and unloading branches.

The paper compares, for experiment ``i``, the simulated force ``f_ij`` with the
measured ``f̄_ij`` at ``n = 20`` equilibria ``u_ij = j·u_i,max/n``::

    δ_ij = (f_ij − f̄_ij) / f̄_i,max,     K = ½ sqrt( Σ_i Σ_j δ_ij² / N )

A cyclic record (:mod:`.branches`) is sampled the same way along every branch:

* the sampling step is the paper's, ``h_i = u_i,max / n``; a branch from
  ``a`` to ``b`` (the first one from the stress-free ``a = 0``) gets
  ``n_b = max(1, round(|b − a| / h_i))`` points ``a + (b − a)·j/n_b``,
  ``j = 1..n_b`` (its end, the turning point, included);
* ``f̄`` on a branch is the record of *that* branch interpolated at the
  points (samples of equal displacement averaged, so repeated quantised
  values are kept and jitter does not fold the interpolation);
* each experiment is normalised to the paper's weight: with ``m_i = Σ_b n_b``
  points, ``δ_ij`` is multiplied by ``sqrt(n / m_i)`` so that
  ``Σ_j δ_ij²`` is a mean over the experiment's points times ``n``.

A monotone record is one branch from 0 to ``u_max`` with ``n_b = n`` points and
weight 1: exactly the paper's points, residuals and cost. The simulated path
is the sequence of all branch points in time order (a history for
:func:`bipanto.solver.history.solve_history`); ``f_ij`` is the force there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from ..solver.options import NewtonOptions
from .recordings import Recording

#: equilibria per experiment of the paper's cost (eq. 20), the monotone case
PAPER_POINTS = 20


@dataclass(frozen=True, eq=False)
class CyclicTarget:
    """What one (possibly cyclic) record contributes to the cost.

    Attributes
    ----------
    name
        Experiment name.
    u : (m,) mm
        Cost displacements in time order (the path to simulate).
    measured : (m,) N
        Record interpolated at ``u`` on the branch of each point.
    branch : (m,) int
        Branch of each point.
    f_max : N
        Largest measured |force| of the record.
    weight
        ``sqrt(n / m)``: the experiment weighs like ``n`` paper points.
    """

    name: str
    u: np.ndarray
    measured: np.ndarray
    branch: np.ndarray
    f_max: float
    weight: float

    @property
    def n_points(self) -> int:
        """Cost points ``m``."""
        return int(self.u.size)


def _branch_curve(u: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples of one branch as an increasing curve: equal displacements averaged."""
    x, inv = np.unique(u, return_inverse=True)
    y = np.bincount(inv, weights=f) / np.bincount(inv)
    return x, y


def cyclic_target(rec: Recording, n_points: int = PAPER_POINTS) -> CyclicTarget:
    """Cost points, interpolated record and weight of a recording (see module docstring)."""
    if not (isinstance(n_points, int) and n_points >= 1):
        raise ValueError(f"n_points must be an integer >= 1, got {n_points!r}")
    f_max = rec.f_max
    if not f_max > 0:
        raise ValueError(f"recording {rec.name}: the measured force is zero everywhere")
    um, fm = rec.displacement, rec.force
    br = rec.branches
    h = rec.u_max / n_points
    us, fs, bs = [], [], []
    for b in range(len(br)):
        lo, hi = int(br.start[b]), int(br.stop[b])
        a = 0.0 if b == 0 else float(um[lo])
        end = float(um[hi])
        nb = max(1, round(abs(end - a) / h))
        pts = a + (end - a) * np.arange(1, nb + 1) / nb
        x, y = _branch_curve(um[lo : hi + 1], fm[lo : hi + 1])
        us.append(pts)
        fs.append(np.interp(pts, x, y))
        bs.append(np.full(nb, b))
    u = np.concatenate(us)
    return CyclicTarget(
        rec.name,
        u,
        np.concatenate(fs),
        np.concatenate(bs),
        f_max,
        math.sqrt(n_points / u.size),
    )


def cyclic_residuals(t: CyclicTarget, force: np.ndarray) -> np.ndarray:
    """Weighted ``δ_ij`` of one experiment ``(m,)`` from the simulated force at ``t.u`` (N)."""
    force = np.asarray(force, float)
    if force.shape != t.u.shape:
        raise ValueError(f"{t.name}: need one simulated force per cost point ({t.u.size})")
    return t.weight * (force - t.measured) / t.f_max


def cyclic_cost(deltas: list[np.ndarray]) -> float:
    """``K = ½ sqrt(Σ_i Σ_j δ_ij² / N)`` of the weighted residuals; ``inf`` if not finite."""
    if not deltas:
        raise ValueError("the cost needs at least one experiment")
    total = sum(float(np.sum(np.square(d))) for d in deltas)
    return 0.5 * math.sqrt(total / len(deltas)) if math.isfinite(total) else math.inf


# -- the dense χ² along branches: a residual kind of the evaluator ------------------
def cycle_noise(rec: Recording) -> float:
    """Load-cell noise σ (N) of a record: local cubic fits on each branch, pooled.

    :func:`~bipanto.identification.stats.estimate_noise` on every branch of at
    least 8 samples (ordered by displacement), ``σ² = Σ n_b σ_b² / Σ n_b``.
    """
    from ..identification.stats import estimate_noise

    br, u, f = rec.branches, rec.displacement, rec.force
    num = den = 0.0
    for lo, hi in zip(br.start, br.stop):
        o = lo + np.argsort(u[lo : hi + 1], kind="stable")
        s = estimate_noise(u[o], f[o])
        if math.isfinite(s):
            num, den = num + (o.size) * s * s, den + o.size
    return math.sqrt(num / den) if den else math.nan


@dataclass(frozen=True)
class CycleSettings:
    """Dense χ² of loading–unloading records along their branches.

    Every recorded sample ``k`` is compared with the model on *its* branch,
    ``r_k = (F_sim(u_k) − F_k)/σ_i`` (``χ² = Σ r²``, the dense χ² of
    monotone records generalised). The model follows the record's history:
    the points of :func:`cyclic_target` with ``n_points`` per ``u_max`` (step
    ``u_max/n_points`` along every branch, turning points included); its force
    at a sample is a cubic spline (not-a-knot) through the path states of the
    sample's branch, from the turning point before it (error ``O(h⁴)`` on smooth
    branches; linear interpolation on 1 mm steps is off by 0.02 N at 50 mm on A1,
    about the load-cell noise).

    Attributes
    ----------
    sigma
        Noise σ of each experiment's record, N (:func:`cycle_noise`).
    n_points
        Path points per ``u_max`` along every branch.
    options, fd_step, fd_scheme
        Newton options; finite differences for parameters without path sensitivities.
    """

    sigma: Mapping[str, float]
    n_points: int = 100
    options: NewtonOptions | None = None
    fd_step: float = 1e-5
    fd_scheme: str = "forward"
    #: χ² statistics, like the dense records of monotone tests
    kind: ClassVar[str] = "dense"
    fd_floor: ClassVar[float] = 1e-3

    def target(self, rec: Recording) -> CycleTarget:
        """The samples of ``rec``, the history to simulate and the interpolation weights."""
        ct = cyclic_target(rec, self.n_points)
        P = np.r_[0.0, ct.u]
        pb = np.r_[0, ct.branch]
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
        return CycleTarget(
            rec.name,
            rec.build_args,
            rec.displacement.copy(),
            rec.force.copy(),
            float(self.sigma[rec.name]),
            ct.u,
            lab,
            W,
        )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description (enters checkpoint fingerprints)."""
        return {
            "kind": "cycles",
            "sigma": dict(self.sigma),
            "n_points": self.n_points,
            "options": repr(self.options),
            "fd_step": self.fd_step,
            "fd_scheme": self.fd_scheme,
        }


@dataclass(frozen=True, eq=False)
class CycleTarget:
    """What one loading–unloading record contributes to the dense χ².

    Attributes
    ----------
    name, build_args
        Experiment name and :func:`~bipanto.experiments.build` arguments.
    u, measured : (n,)
        Recorded displacement (mm) and force (N), time order.
    sigma
        Noise σ of the record, N.
    path : (p,) mm
        The history the solver follows.
    branch : (n,) int
        Branch of each sample.
    weights : (n, p + 1)
        Sample values from path values: ``F(u_k) = Σ_j W_kj F_j`` with
        ``F_0 = 0`` at ``u = 0`` prepended to the path.
    """

    name: str
    build_args: tuple
    u: np.ndarray
    measured: np.ndarray
    sigma: float
    path: np.ndarray
    branch: np.ndarray
    weights: np.ndarray
    keep = np.zeros(0, int)
    inspect = None
    shape_nodes = np.zeros(0, int)
    shape_index = np.zeros(0, int)
    weight = 0.0

    @property
    def f_max(self) -> float:
        """Largest measured |force|, N."""
        return float(np.max(np.abs(self.measured)))

    def finer(self) -> None:
        """No retry on another path (the history is the record's)."""
        return None

    def at_samples(self, Y: np.ndarray) -> np.ndarray:
        """Path values ``(p, c)`` at the samples, ``(n, c)`` (a cubic spline per branch)."""
        Y = np.vstack([np.zeros((1, Y.shape[1])), Y])
        ok = np.all(np.isfinite(Y), axis=1)
        Z = self.weights[:, ok] @ Y[ok]
        Z[np.any(self.weights[:, ~ok] != 0, axis=1)] = np.nan  # beyond a failed solve
        return Z

    def compare(self, force, shape_xy, dforce, dshape, names) -> tuple:
        """``(F_sim at the samples, (F_sim − F)/σ, ∂r/∂p or None)`` of one simulation."""
        Z = self.at_samples(np.stack([force] + [dforce[n] for n in names], axis=1))
        r = (Z[:, 0] - self.measured) / self.sigma
        return Z[:, 0], r, (Z[:, 1:] / self.sigma if names else None)
