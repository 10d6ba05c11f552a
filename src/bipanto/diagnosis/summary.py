"""Ranking of the refits and the diagnosis in words."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from .result import NO_PHYSICS_NEEDED, CandidateResult, Mismatch, ModelFit, Screening

#: what each candidate means physically (for the conclusion)
MEANING = {
    "self_contact": "bars touching each other instead of passing through",
    "nonlinear_extension": "bars that stiffen or soften with stretch",
    "nonlinear_rotation": "pins and fibre bending that stiffen or soften with rotation",
    "clamp_compliance": "a compliant clamp (grip, slip, frame) in series with the specimen",
}
UNITS = {
    "k_c": "N/mm",
    "t_c": "mm",
    "k_clamp": "N/mm",
    "c_e": "",
    "c_r": "",
    "k_e": "N/mm",
    "k_r1": "N·mm/rad",
    "k_r2": "N·mm/rad",
}


def rank(
    base: ModelFit, results: Sequence[CandidateResult]
) -> tuple[list[CandidateResult], list[str]]:
    """Candidates best first (accepted, then by BIC; failed last) and all names by BIC."""
    ok = sorted((r for r in results if r.ok), key=lambda r: (not r.accepted, r.criterion))
    failed = [r for r in results if not r.ok]
    names = sorted(
        [("baseline", base.stats.bic)] + [(r.physics, r.criterion) for r in ok], key=lambda t: t[1]
    )
    return ok + failed, [n for n, _ in names] + [r.physics for r in failed]


def select(ranked: Sequence[CandidateResult], floor: float = 1.2) -> list[str]:
    """The verdict: accepted candidates best first, without those the best makes redundant.

    When the best accepted candidate fits to the noise floor (RMS/σ ≤ ``floor``),
    the other accepted candidates are not needed (they only absorb part of the
    same signature; their ``note`` says so); otherwise all accepted ones are kept.
    Sets ``needed`` on the candidates.
    """
    accepted = [c for c in ranked if c.accepted]
    if not accepted:
        return []
    best = accepted[0]
    best.needed = True
    at_floor = best.model.stats.rms_ratio <= floor
    for c in accepted[1:]:
        c.needed = not at_floor
        if at_floor:
            c.note = (
                f"improves on the baseline, but not needed: {best.physics} already fits "
                f"to noise (RMS/σ = {best.model.stats.rms_ratio:.3g})"
            )
    return [c.physics for c in accepted if c.needed]


def _value(name: str, v: float, se: float | None) -> str:
    unit = UNITS.get(name, "")
    err = f" ± {se:.2g}" if se is not None and math.isfinite(se) else ""
    return f"{name} = {v:.4g}{err}{(' ' + unit) if unit else ''}"


def conclusion(
    base: ModelFit,
    ranked: Sequence[CandidateResult],
    verdict: Sequence[str],
    mismatches: Sequence[Mismatch],
    screening: Sequence[Screening],
    sigma: Mapping[str, float],
    alpha: float = 0.01,
) -> str:
    """One paragraph: what was found, and why."""
    bs = base.stats
    exps = sorted({m.experiment for m in mismatches})
    s_mean = sum(sigma.values()) / max(len(sigma), 1)
    head = (
        f"The baseline fit (K = {base.cost:.4g}) leaves an RMS residual of "
        f"{bs.rms_ratio:.3g} σ over {bs.n} samples (σ ≈ {1e3 * s_mean:.3g} mN, estimated "
        "from the records themselves)"
    )
    failed = [c for c in ranked if not c.ok]
    ftxt = (
        (" Refits that failed: " + "; ".join(f"{c.physics} ({c.failure})" for c in failed) + ".")
        if failed
        else ""
    )
    if not verdict:
        if not exps or bs.rms_ratio <= 1.1:
            found = (
                (
                    f" (isolated findings in {', '.join(exps)} are within what noise and "
                    "the candidates explain)"
                )
                if exps
                else ""
            )
            return (
                f"{head}, with no systematic pattern in any experiment{found}: "
                f"{NO_PHYSICS_NEEDED}. No candidate improves the fit beyond what noise "
                f"explains (family-wise level {100 * alpha:.2g} %, Bonferroni over "
                f"{len(ranked)} candidates).{ftxt}"
            )
        return (
            f"{head}; systematic residuals remain in {', '.join(exps)}, but none of the "
            f"candidates explains them beyond noise: the missing physics is not among "
            f"the candidates tried.{ftxt}"
        )
    best = next(c for c in ranked if c.physics == verdict[0])
    m, comp = best.model, best.comparison
    onsets = [x for x in mismatches if x.signal.startswith("onset")]
    where = (
        (" (onset " + ", ".join(f"{x.experiment} at {x.from_mm:.3g} mm" for x in onsets) + ")")
        if onsets
        else ""
    )
    scr = next((s for s in screening if s.physics == best.physics), None)
    why = ""
    if scr is not None and not scr.failure:
        rank_s = sorted((s for s in screening if not s.failure), key=lambda s: -s.statistic)
        pos = [s.physics for s in rank_s].index(best.physics) + 1
        why = (
            f" Screening already pointed there: its force signature ({scr.signature}) "
            f"correlates with the baseline residual (ρ = {scr.correlation:+.2f}, score "
            f"S = {scr.statistic:.3g}, rank {pos} of {len(rank_s)})"
        )
        if scr.evidence:
            why += "; " + "; ".join(scr.evidence[:3])
        why += "."
    extras = ", ".join(_value(k, v, m.stats.stderr.get(k)) for k, v in m.extras.items())
    bases = ", ".join(
        f"{k} {base.params[k]:.4g} → {m.params[k]:.4g}" for k in ("k_e", "k_r1", "k_r2")
    )
    others = list(verdict[1:])
    spare = [c.physics for c in ranked if c.accepted and not c.needed]
    otxt = (
        (f" Also needed (the best alone does not reach the noise floor): {', '.join(others)}.")
        if others
        else ""
    )
    if spare:
        otxt += (
            f" {', '.join(spare)} also improve{'s' if len(spare) == 1 else ''} on the "
            f"baseline beyond noise but leave{'s' if len(spare) == 1 else ''} "
            "systematic residuals: they absorb part of the same signature and are not "
            f"needed once {best.physics} is in."
        )
    return (
        f"{head}; the mismatch is systematic in {', '.join(exps) or 'the records'}{where}. "
        f"The best explanation is {best.physics} ({MEANING.get(best.physics, 'candidate')})"
        f": refitted, the RMS residual falls to {m.stats.rms_ratio:.3g} σ (χ² "
        f"{bs.chi2:.4g} → {m.stats.chi2:.4g}, F = {comp.f_statistic:.3g}, p = "
        f"{comp.f_p:.2g} against a level of {comp.level:.2g}), BIC {bs.bic:.4g} → "
        f"{m.stats.bic:.4g}, and the held-out largest displacements are predicted with a "
        f"mean squared error of {m.stats.holdout_tail:.3g} σ² instead of "
        f"{bs.holdout_tail:.3g} σ². Fitted extra parameters: {extras}; base stiffnesses "
        f"{bases}.{why}{otxt}{ftxt}"
    )
