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
from dataclasses import dataclass

import numpy as np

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


# -- noise of a cyclic record (for the dense χ² along branches, CycleSettings) -------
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
