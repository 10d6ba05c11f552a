"""Where do simulation and recording disagree? Tests on a force residual series.

The residual ``e = F_measured − F_simulated`` at the recorded displacements
is white noise of standard deviation ``σ`` if the model is right. A missing
piece of physics leaves a *systematic* residual: long runs of one sign, lag-1
correlation, block means beyond ``σ/√w`` — usually from some displacement on.

* ``σ`` comes from the recording itself
  (:func:`~bipanto.identification.stats.estimate_noise`);
* :func:`runs_test` (Wald–Wolfowitz), :func:`lag1_test`, :func:`block_chi2`;
* :func:`onset` — where the residual departs beyond ``k σ`` for good, refined
  by a least-squares change point (step or ramp);
* :func:`scan` (all tests, whole range and windows), :func:`locate` (the
  significant ones, Bonferroni-corrected, plus the onset);
* node-wise mismatch of positions (DIC) is in :mod:`~.positions`.

Every finding is a :class:`~.result.Mismatch` record.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from .result import Mismatch


def _series(displacement: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(displacement, dtype=float).ravel()
    e = np.asarray(residual, dtype=float).ravel()
    if u.shape != e.shape:
        raise ValueError(f"displacement {u.shape} and residual {e.shape} differ in length")
    ok = np.isfinite(u) & np.isfinite(e)
    if ok.sum() < 3:
        raise ValueError("need at least 3 finite residuals")
    order = np.argsort(u[ok], kind="stable")
    return u[ok][order], e[ok][order]


def runs_test(residual: np.ndarray) -> tuple[float, float]:
    """Wald–Wolfowitz runs test of the residual signs.

    Returns ``(z, p)``: ``z`` of the number of runs (negative = too few
    runs, i.e. long stretches of one sign) and the one-sided ``p = Φ(z)``.
    """
    s = np.sign(np.asarray(residual, dtype=float))
    s = s[s != 0]
    n1, n2 = int((s > 0).sum()), int((s < 0).sum())
    n = n1 + n2
    if n < 2:
        return 0.0, 1.0
    if n1 == 0 or n2 == 0:  # one run: probability 2 · 2⁻ⁿ under H0
        return -np.inf, min(1.0, 2.0 * 0.5**n)
    runs = 1 + int(np.count_nonzero(s[1:] != s[:-1]))
    mu = 2.0 * n1 * n2 / n + 1.0
    var = 2.0 * n1 * n2 * (2.0 * n1 * n2 - n) / (n * n * (n - 1.0))
    z = (runs - mu) / np.sqrt(var) if var > 0 else 0.0
    return float(z), float(stats.norm.cdf(z))


def lag1_test(residual: np.ndarray) -> tuple[float, float]:
    """Lag-1 autocorrelation ``r1`` and the one-sided p-value of ``r1 > 0``.

    Under white noise ``r1 ≈ N(-1/n, 1/n)``.
    """
    e = np.asarray(residual, dtype=float)
    n = e.size
    c = e - e.mean()
    den = float(c @ c)
    if den == 0.0 or n < 3:
        return 0.0, 1.0
    r1 = float(c[:-1] @ c[1:]) / den
    return r1, float(stats.norm.sf((r1 + 1.0 / n) * np.sqrt(n)))


def block_chi2(residual: np.ndarray, sigma: float, n_blocks: int = 20) -> tuple[float, int, float]:
    """Chi-square of block means against the noise level.

    The series is cut into ``min(n_blocks, n)`` consecutive blocks; with block
    means ``m_b`` of ``w_b`` samples, ``χ² = Σ w_b m_b² / σ²`` is χ² with one
    degree of freedom per block under white noise (independent blocks).

    Returns ``(chi2, dof, p)``.
    """
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be a positive noise level (N), got {sigma!r}")
    e = np.asarray(residual, dtype=float)
    blocks = np.array_split(e, min(int(n_blocks), e.size))
    chi2 = float(sum(b.size * b.mean() ** 2 for b in blocks) / sigma**2)
    return chi2, len(blocks), float(stats.chi2.sf(chi2, len(blocks)))


def _changepoint(u: np.ndarray, e: np.ndarray, last: int) -> tuple[int, str, float]:
    """Best step or ramp change point at index ``≤ last``: ``(index, kind, SSE)``.

    Step: ``e ≈ μ 1[i ≥ c]``; ramp: ``e ≈ a (u − u_c)₊``; both by reverse
    cumulative sums in O(n).
    """

    def tail(v: np.ndarray) -> np.ndarray:
        return np.cumsum(v[::-1])[::-1][: last + 1]

    n = e.size
    idx = np.arange(last + 1)
    ee = float(e @ e)
    se, su, suu, seu = tail(e), tail(u), tail(u * u), tail(e * u)
    sse_step = ee - se**2 / (n - idx)
    uc = u[idx]
    hh = suu - 2.0 * uc * su + (n - idx) * uc * uc
    eh = seu - uc * se
    good = hh > 1e-12 * max(1.0, float(hh.max(initial=0.0)))
    sse_ramp = np.where(good, ee - eh**2 / np.where(good, hh, 1.0), np.inf)
    i_s, i_r = int(np.argmin(sse_step)), int(np.argmin(sse_ramp))
    if sse_ramp[i_r] < sse_step[i_s]:
        return i_r, "ramp", float(sse_ramp[i_r])
    return i_s, "step", float(sse_step[i_s])


def _departure(e: np.ndarray, sigma: float, k: float, w: int, min_blocks: int) -> int | None:
    """First sample of the final run of block means beyond ``k σ/√w`` (None if none)."""
    nb = e.size // w
    if nb < min_blocks:
        return None
    m = e[e.size - nb * w :].reshape(nb, w).mean(axis=1)  # blocks aligned to the end
    out = np.abs(m) > k * sigma / np.sqrt(w)
    same = np.sign(m) == np.sign(m[-1])
    good = out & same
    if not good[-min_blocks:].all():
        return None
    inside = np.flatnonzero(~good)
    first = 0 if inside.size == 0 else int(inside[-1]) + 1
    return e.size - nb * w + first * w


def onset(
    displacement: np.ndarray,
    residual: np.ndarray,
    sigma: float,
    k: float = 3.0,
    blocks: tuple[int, ...] = (50, 25, 10, 5),
    min_blocks: int = 2,
) -> tuple[float, str, float] | None:
    """Displacement from which the residual departs beyond ``k σ`` for good.

    The residual is averaged over blocks (``n // b`` samples for each ``b`` in
    ``blocks``, finest first, so weak but persistent offsets are seen at a
    coarser scale); it has departed for good from the first block of the final
    run of blocks whose means all exceed ``k σ/√w`` with one sign (at least
    ``min_blocks`` of them). The onset is then refined by the least-squares
    change point (step or ramp) up to the end of that block.

    Returns
    -------
    (u_onset mm, kind "step"/"ramp", Δχ² of the change-point model) or None
    """
    u, e = _series(displacement, residual)
    n = e.size
    for b in blocks:
        w = max(1, n // int(b))
        start = _departure(e, sigma, k, w, min_blocks)
        if start is not None:
            break
    else:
        return None
    c, kind, sse = _changepoint(u, e, min(n - 1, start + w - 1))
    return float(u[c]), kind, float(((e @ e) - sse) / sigma**2)


def scan(
    experiment: str,
    displacement: np.ndarray,
    residual: np.ndarray,
    sigma: float,
    n_windows: int = 4,
    n_blocks: int = 20,
) -> list[Mismatch]:
    """All tests on the whole series and block chi-square on ``n_windows`` windows."""
    u, e = _series(displacement, residual)
    lo, hi = float(u[0]), float(u[-1])
    z, p = runs_test(e)
    r1, p1 = lag1_test(e)
    chi, dof, pc = block_chi2(e, sigma, n_blocks)
    out = [
        Mismatch(experiment, lo, hi, "runs test: too few sign runs (z)", z, p),
        Mismatch(experiment, lo, hi, "lag-1 autocorrelation of the residual (r1)", r1, p1),
        Mismatch(experiment, lo, hi, f"block-mean chi-square vs sigma ({dof} dof)", chi, pc),
    ]
    for part_u, part_e in zip(np.array_split(u, n_windows), np.array_split(e, n_windows)):
        if part_e.size < 2:
            continue
        chi, dof, pc = block_chi2(part_e, sigma, max(1, n_blocks // n_windows))
        mean = float(part_e.mean())
        out.append(
            Mismatch(
                experiment,
                float(part_u[0]),
                float(part_u[-1]),
                f"window chi-square ({dof} dof), mean residual {mean:+.3g} N",
                chi,
                pc,
            )
        )
    return out


def locate(
    experiment: str,
    displacement: np.ndarray,
    residual: np.ndarray,
    sigma: float,
    alpha: float = 0.01,
    n_windows: int = 4,
    n_blocks: int = 20,
    k: float = 3.0,
) -> list[Mismatch]:
    """Significant mismatches (Bonferroni over the :func:`scan` tests) and their onset.

    Returns an empty list when the residual is consistent with noise ``sigma``
    (family-wise false-alarm rate ≤ ``alpha``).
    """
    tests = scan(experiment, displacement, residual, sigma, n_windows, n_blocks)
    level = alpha / len(tests)
    found = [t for t in tests if t.p_value < level]
    if found:
        on = onset(displacement, residual, sigma, k)
        if on is not None:
            u0, kind, dchi = on
            u, _ = _series(displacement, residual)
            found.append(
                Mismatch(
                    experiment,
                    u0,
                    float(u[-1]),
                    f"onset: residual leaves ±{k:g}σ for good ({kind} change point, Δχ²)",
                    dchi,
                    float(stats.chi2.sf(dchi, 2)),
                )
            )
    return sorted(found, key=lambda m: (m.from_mm, m.p_value))


def events(
    u: np.ndarray, residual: np.ndarray, sigma: float, alpha: float = 0.01, m: int = 5
) -> list[tuple]:
    """Sudden force drops or jumps: a discontinuity of the residual between neighbours.

    Around each gap ``(u_k, u_{k+1})``, the ``m`` samples on either side are fitted
    with a continuous curve — a parabola whose slope may change at the gap's
    middle ``c`` (a smooth residual or a kink) — plus a step ``D`` between the sides::

        e_i = α + β_L min(x_i, 0) + β_R max(x_i, 0) + γ x_i² + D [i > k],  x = u − c

    ``z = D̂/se(D̂)`` (known σ) beyond the two-sided Bonferroni bound over the gaps
    is an event, the largest within ``m`` samples. Returns ``(u_k, u_{k+1}, D̂ N)``
    per event (negative ``D̂``: a drop).
    """
    u, e = _series(u, residual)
    z, D = np.zeros(u.size - 1), np.zeros(u.size - 1)
    for k in range(m - 1, u.size - m):
        i = np.arange(k - m + 1, k + m + 1)
        x = u[i] - 0.5 * (u[k] + u[k + 1])
        A = np.column_stack([np.ones(i.size), np.minimum(x, 0), np.maximum(x, 0), x * x, i > k])
        cov = np.linalg.pinv(A.T @ A)
        D[k] = (cov @ A.T @ e[i])[-1]
        z[k] = D[k] / (sigma * np.sqrt(max(cov[-1, -1], 1e-300)))
    bound = stats.norm.isf(alpha / (2 * max(u.size - 2 * m + 1, 1)))
    out: list[int] = []
    for k in np.argsort(-np.abs(z)):
        if abs(z[k]) <= bound:
            break
        if all(abs(k - j) > m for j in out):
            out.append(int(k))
    return [(float(u[k]), float(u[k + 1]), float(D[k])) for k in sorted(out)]


def censor(ds, final, alpha: float = 0.01) -> tuple:
    """The data set cut before each experiment's first sudden event, and the events.

    A record after a sudden event (a crack, a slipping grip) is no longer that of
    the specimen the model describes: the diagnosis compares models before it and
    reports the event as unexplained (:func:`find_unexplained`).
    """
    from dataclasses import replace

    from ..experiments.recordings import DataSet

    cut, found = {}, []
    for name, e in final.experiments.items():
        ev = events(e.u, e.residual, e.sigma, alpha)
        if ev:
            cut[name] = ev[0][0]
            found += [
                x for x in find_unexplained(final, alpha, only=name) if "sudden" in x["signal"]
            ]
    if not cut:
        return ds, found

    def before(r):
        m = r.displacement <= cut[r.name] + 1e-9
        sh = r.shapes
        if sh is not None:
            k = sh.displacement <= cut[r.name] + 1e-9
            sh = replace(
                sh,
                **{f: getattr(sh, f)[k] for f in ("displacement", "row", "col", "xy")},
                time=None if sh.time is None else sh.time[k],
            )
        return replace(
            r,
            displacement=r.displacement[m],
            force=r.force[m],
            shapes=sh,
            time=None if r.time is None else r.time[m],
        )

    return DataSet(tuple(before(r) if r.name in cut else r for r in ds), ds.path), found


def find_unexplained(
    final,
    alpha: float = 0.01,
    positions: list | None = None,
    only: str | None = None,
    floor: float = 1.2,
) -> list[dict]:
    """What the final model leaves: sudden events, then systematic residual, located.

    ``final`` is the final model's :class:`~.dense.DenseEval`. Per experiment:
    every event of :func:`events` (with the RMS/σ of the residual after it),
    else the range of the significant :func:`locate` findings when its RMS/σ
    exceeds ``floor`` (a pattern of a magnitude beyond noise);
    the baseline's position mismatch of that experiment (``positions``) adds
    the rows and columns where the DIC residual concentrates.
    """
    out = []
    for name, e in final.experiments.items():
        if only is not None and name != only:
            continue
        r = e.residual
        cells = next((p.signal for p in positions or [] if p.experiment == name), None)
        found = [
            {
                "experiment": name,
                "from_mm": a,
                "to_mm": b,
                "signal": f"sudden force {'drop' if s < 0 else 'jump'} of {abs(s):.3g} N "
                f"({abs(s) / e.sigma:.3g} σ) between neighbouring samples",
                "rms_ratio": float(np.sqrt(np.mean(r[e.u >= b] ** 2)) / e.sigma),
            }
            for a, b, s in events(e.u, r, e.sigma, alpha)
        ]
        ms = [] if found else locate(name, e.u, r, e.sigma, alpha)
        if ms:  # from the onset if there is one, else over the significant windows
            on = [m for m in ms if m.signal.startswith("onset")]
            span = on or [m for m in ms if m.to_mm - m.from_mm < np.ptp(e.u)] or ms
            lo, hi = min(m.from_mm for m in span), max(m.to_mm for m in span)
            sel = (e.u >= lo) & (e.u <= hi)
            worst = min(ms, key=lambda m: m.p_value)
            rms = float(np.sqrt(np.mean(r[sel] ** 2)) / e.sigma)
            if rms > floor:  # a pattern, and a magnitude beyond the noise floor
                found.append(
                    {
                        "experiment": name,
                        "from_mm": lo,
                        "to_mm": hi,
                        "signal": f"systematic residual: {worst.signal}",
                        "rms_ratio": rms,
                    }
                )
        out += [{**f, "cells": cells} if cells else f for f in found]
    return out
