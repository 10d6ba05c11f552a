"""Turning points and branches of a displacement record in time order.

A loading–unloading record (displacement up to a level, down until the force
falls to zero, up to the next level ...) is split into *branches*: maximal runs
in which the displacement moves in one direction. Machine records are noisy and
quantised (a 100 Hz record at 0.01 mm crosshead resolution repeats and jitters
back by one step), so a reversal counts only when the displacement retreats
from its running extreme by more than a tolerance ``tol`` (hysteresis, the
zig-zag filter of signal processing):

* ``tol`` defaults to :func:`reversal_tolerance`: the larger of five times a
  robust estimate of the displacement noise (from second differences, which a
  smooth path hardly changes) and 2.5 quantisation steps (the smallest nonzero
  change between samples, when values repeat), and at least ``1e-6`` of the travelled range;
* the turning point is the sample where the running extreme was first reached
  (repeated values at a dwell belong to the branch that arrives there);
* repeated and back-jittering samples inside a branch are kept as they are.

A monotone record is one branch. Branch ``b`` holds samples
``start[b] .. stop[b]`` (inclusive); consecutive branches share their turning
point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: reversals must exceed this many noise standard deviations ...
NOISE_FACTOR = 5.0
#: ... and this many quantisation steps of the displacement (two-step back-jitter is noise)
QUANTUM_FACTOR = 2.5


def reversal_tolerance(u: np.ndarray) -> float:
    """Smallest retreat (mm) that counts as a reversal in the record ``u`` ``(n,)``.

    The noise standard deviation is estimated from second differences
    (``σ ≈ 1.4826 · median|Δ²u| / √6`` for white noise); the quantisation step
    is the smallest nonzero ``|Δu|`` of a record with repeated values (none otherwise).
    """
    u = np.asarray(u, float)
    span = float(np.ptp(u)) if u.size else 0.0
    if u.size < 3:
        return max(1e-6 * span, 1e-12)
    d1 = np.abs(np.diff(u))
    # repeated values are the mark of a quantised crosshead: its step is the
    # smallest nonzero change (in an unquantised record it is just the sampling)
    step = float(d1[d1 > 0].min()) if np.any(d1 > 0) and np.any(d1 == 0) else 0.0
    sigma = 1.4826 * float(np.median(np.abs(np.diff(u, 2)))) / np.sqrt(6.0)
    return max(NOISE_FACTOR * sigma, QUANTUM_FACTOR * step, 1e-6 * span, 1e-12)


@dataclass(frozen=True)
class Branches:
    """Branches of a record: sample ranges and directions.

    Attributes
    ----------
    start, stop : (b,) int
        First and last sample (inclusive) of each branch; ``start[b+1] == stop[b]``.
    direction : (b,) int
        +1 loading (displacement increasing), -1 unloading.
    tol : float
        Reversal tolerance used, mm.
    """

    start: np.ndarray
    stop: np.ndarray
    direction: np.ndarray
    tol: float

    def __len__(self) -> int:
        return int(self.start.size)

    @property
    def turning_points(self) -> np.ndarray:
        """Sample indices where the direction reverses, ``(b - 1,)``."""
        return self.stop[:-1].copy()

    def sizes(self) -> np.ndarray:
        """Samples of each branch after its starting point, ``(b,)`` (``stop - start``)."""
        return self.stop - self.start

    def label(self, n: int) -> np.ndarray:
        """Branch of every sample ``(n,)`` (a turning point belongs to the branch it ends)."""
        out = np.zeros(n, dtype=np.int64)
        for b in range(1, len(self)):
            out[self.start[b] + 1 : self.stop[b] + 1] = b
        return out


def split_branches(u: np.ndarray, tol: float | None = None) -> Branches:
    """Split a displacement record ``u`` ``(n,)`` (mm, time order) into branches.

    Parameters
    ----------
    u
        Displacements in time order, mm.
    tol
        Reversal tolerance, mm; default :func:`reversal_tolerance` of ``u``.

    Returns
    -------
    Branches
        One branch for a monotone record (the direction of its net change;
        +1 when it does not move beyond ``tol``).
    """
    u = np.asarray(u, float)
    n = u.size
    tol = reversal_tolerance(u) if tol is None else float(tol)
    turns: list[int] = []
    dirs: list[int] = []
    d = 0
    i_hi = i_lo = i_ext = 0
    # a short loop over samples (not springs): the zig-zag filter is sequential
    for k in range(1, n):
        x = u[k]
        if d == 0:
            if x > u[i_hi]:
                i_hi = k
            if x < u[i_lo]:
                i_lo = k
            if u[i_hi] - u[i_lo] > tol:
                # a counter-move before this point stayed within tol (else it
                # would have set the direction): it belongs to the first branch
                d = 1 if i_hi > i_lo else -1
                i_ext = i_hi if d > 0 else i_lo
        elif d > 0:
            if x > u[i_ext]:
                i_ext = k
            elif u[i_ext] - x > tol:
                turns.append(i_ext)
                dirs.append(1)
                d, i_ext = -1, k
        else:
            if x < u[i_ext]:
                i_ext = k
            elif x - u[i_ext] > tol:
                turns.append(i_ext)
                dirs.append(-1)
                d, i_ext = 1, k
    dirs.append(d if d != 0 else 1)
    start = np.array([0, *turns], dtype=np.int64)
    stop = np.array([*turns, n - 1], dtype=np.int64)
    return Branches(start, stop, np.array(dirs, dtype=np.int64), tol)
