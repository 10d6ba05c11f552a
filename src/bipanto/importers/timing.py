"""Frames to force samples by time.

The camera takes a frame every few seconds, the machine samples much
faster, and the two clocks start at different moments: a frame taken at
DIC time ``t`` is machine time ``t + offset``. The offset is given or
estimated: first from the start of loading (the first machine sample and
the first frame where the crosshead has moved), then refined by least
squares between the driven side's displacement measured by DIC and the
crosshead record.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .errors import ImportFormatError, ImportFormatWarning

#: fraction of the displacement range that counts as "loading has started"
START_FRACTION = 0.01


@dataclass(frozen=True, eq=False)
class FrameMatch:
    """Frames matched to the force record.

    Attributes
    ----------
    offset
        Machine time minus DIC time, s.
    estimated
        True if ``offset`` was estimated (not given).
    machine_time : (f,) s
        Machine time of each frame.
    matched : (f,) bool
        Frame lies inside the force record.
    displacement : (f,) mm
        Crosshead displacement (relative to the record's start) at each frame; NaN if unmatched.
    """

    offset: float
    estimated: bool
    machine_time: np.ndarray
    matched: np.ndarray
    displacement: np.ndarray

    def report(self) -> str:
        """One line."""
        how = "estimated from the start of loading" if self.estimated else "given"
        return (
            f"timing: offset {self.offset:.4g} s ({how}); {int(self.matched.sum())} of "
            f"{self.matched.size} frames inside the force record"
        )


def _start(t: np.ndarray, u: np.ndarray) -> float | None:
    """Time at which ``u`` first leaves its start by START_FRACTION of its range."""
    ok = np.isfinite(u)
    t, u = t[ok], u[ok]
    if u.size < 2:
        return None
    rel = np.abs(u - u[0])
    thr = START_FRACTION * rel.max()
    k = int(np.argmax(rel > thr))
    if k == 0 or rel.max() == 0:
        return None
    # linear interpolation to the crossing
    a, b = rel[k - 1], rel[k]
    return float(t[k - 1] + (thr - a) / (b - a) * (t[k] - t[k - 1]))


def match_frames(
    frame_time: np.ndarray,
    machine_time: np.ndarray,
    machine_u: np.ndarray,
    *,
    offset: float | None = None,
    dic_u: np.ndarray | None = None,
    source: str = "DIC",
) -> FrameMatch:
    """Match frames at DIC times ``frame_time`` (s) to a machine record.

    Parameters
    ----------
    frame_time : (f,) s
    machine_time, machine_u : (n,)
        Machine time (s, non-decreasing) and crosshead displacement (mm,
        relative to its start).
    offset
        Machine time minus DIC time, s; estimated when None (needs ``dic_u``).
    dic_u : (f,) mm
        Driven-side displacement measured by DIC (for the estimate).
    """
    ft = np.asarray(frame_time, float)
    estimated = offset is None
    if estimated:
        if dic_u is None:
            raise ImportFormatError(
                f"{source}: cannot estimate the time offset; give --time-offset S"
            )
        tm0, td0 = _start(machine_time, machine_u), _start(ft, dic_u)
        if tm0 is None or td0 is None:
            raise ImportFormatError(
                f"{source}: no start of loading found in "
                f"{'the force record' if tm0 is None else 'the DIC frames'}; give --time-offset S"
            )
        offset = _refine(tm0 - td0, ft, dic_u, machine_time, machine_u)
    mt = ft + offset
    lo, hi = machine_time[0], machine_time[-1]
    inside = (mt >= lo) & (mt <= hi)
    # a frame in a gap of the record (a pause in logging) matches no sample either
    k = np.clip(np.searchsorted(machine_time, mt), 1, machine_time.size - 1)
    gap = machine_time[k] - machine_time[k - 1]
    dt = np.median(np.diff(machine_time)) if machine_time.size > 1 else np.inf
    inside &= gap <= max(10 * dt, 1e-9)
    u = np.where(inside, np.interp(mt, machine_time, machine_u), np.nan)
    if not inside.any():
        raise ImportFormatError(
            f"{source}: no DIC frame matches a force sample (frames at machine time "
            f"{mt[0]:.4g} … {mt[-1]:.4g} s, record {lo:.4g} … {hi:.4g} s); give --time-offset S"
        )
    if not inside.all():
        out = np.flatnonzero(~inside)
        warnings.warn(
            f"{source}: {out.size} DIC frame(s) match no force sample (frame numbers "
            f"{', '.join(str(int(k)) for k in out[:8])}{' …' if out.size > 8 else ''} by "
            f"position) and are left out; give --time-offset S if the offset "
            f"{offset:.4g} s is wrong",
            ImportFormatWarning,
            stacklevel=2,
        )
    return FrameMatch(float(offset), estimated, mt, inside, u)


def _refine(guess, ft, dic_u, mt, mu) -> float:
    """Offset minimising the misfit of DIC and crosshead displacement near ``guess``."""
    ok = np.isfinite(dic_u)
    if ok.sum() < 3:
        return float(guess)
    step = float(np.median(np.diff(ft))) if ft.size > 1 else 1.0
    best = float(guess)
    for width in (3 * step, 0.1 * step):
        taus = best + np.linspace(-width, width, 241)
        cost = []
        for tau in taus:
            m = np.interp(ft[ok] + tau, mt, mu, left=np.nan, right=np.nan)
            r = m - dic_u[ok]
            cost.append(np.nanmean(r**2) if np.isfinite(r).sum() >= 3 else np.inf)
        best = float(taus[int(np.argmin(cost))])
    return best
