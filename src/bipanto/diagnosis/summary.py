"""The diagnosis in words."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .result import NO_PHYSICS_NEEDED

#: what each candidate means physically (for the conclusion)
MEANING = {
    "self_contact": "bars touching each other instead of passing through",
    "nonlinear_extension": "bars that stiffen or soften with stretch",
    "nonlinear_rotation": "pins that stiffen or soften with rotation",
    "nonlinear_bending": "fibre bending that stiffens or softens with rotation",
    "clamp_compliance": "a compliant clamp (grip, slip, frame) in series with the specimen",
    "slack": "grip slack: the crosshead travels before each specimen engages (per test)",
    "force_offset": "a load-cell zero offset (per test)",
    "local_defect": "a print defect of one specimen (fused pins, a weak or broken bar)",
}
UNITS = {
    "k_c": "N/mm",
    "t_c": "mm",
    "k_clamp": "N/mm",
    "c_e": "",
    "c_r": "",
    "c_r1": "",
    "c_r2": "",
    "k_e": "N/mm",
    "k_r1": "N·mm/rad",
    "k_r2": "N·mm/rad",
    "u_slack": "mm",
    "f_offset": "N",
}


def _value(name: str, v: float, se: float | None) -> str:
    unit = UNITS.get(name.split("[")[0], "")
    err = f" ± {se:.2g}" if se is not None and math.isfinite(se) else ""
    return f"{name} = {v:.4g}{err}{(' ' + unit) if unit else ''}"


def where(unexplained: Sequence[dict]) -> str:
    """The unexplained entries in words."""
    return "; ".join(
        f"{u['experiment']} {u['from_mm']:.3g}–{u['to_mm']:.3g} mm ({u['signal']}, RMS "
        f"{u['rms_ratio']:.3g} σ{'; ' + u['cells'] if u.get('cells') else ''})"
        for u in unexplained
    )


def conclusion(d) -> str:
    """One paragraph: what was found, and why (of a :class:`~.result.Diagnosis`)."""
    base, m, ranked, verdict = d.baseline, d.improved, d.candidates, d.verdict
    steps, unexplained, mismatches, sigma, alpha = (
        d.steps,
        d.unexplained,
        d.mismatches,
        d.sigma,
        d.alpha,
    )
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
    missing = (
        f" The missing physics is not among the candidates tried; look at {where(unexplained)}."
        if unexplained
        else ""
    )
    if not verdict:
        if not unexplained and (not exps or bs.rms_ratio <= 1.1):
            found = (
                f" (isolated findings in {', '.join(exps)} are within what noise and "
                "the candidates explain)"
                if exps
                else ""
            )
            return (
                f"{head}, with no systematic pattern in any experiment{found}: "
                f"{NO_PHYSICS_NEEDED}. No candidate improves the fit beyond what noise "
                f"explains (family-wise level {100 * alpha:.2g} %, Bonferroni over "
                f"{len({c.physics for c in ranked})} candidates).{ftxt}"
            )
        return (
            f"{head}; systematic residuals remain in {', '.join(exps) or 'the records'}, but "
            f"none of the candidates explains them beyond noise.{missing or ' The missing physics is not among the candidates tried.'}{ftxt}"  # noqa: E501
        )
    added = [s for s in steps if s["step"] > 0]
    path = "; ".join(
        f"{'drop ' + s['added'][1:] if s['added'].startswith('-') else '+ ' + s['added']}"
        f"{' (' + s['form'] + ')' if s['form'] else ''}: χ² {s['chi2'] + s['delta_chi2']:.4g} → "
        f"{s['chi2']:.4g}, RMS {s['rms_ratio']:.3g} σ, BIC {s['bic']:.5g}"
        for s in added
    )
    extras = ", ".join(_value(k, v, m.stats.stderr.get(k)) for k, v in m.extras.items())
    bases = ", ".join(
        f"{k} {base.params[k]:.4g} → {m.params[k]:.4g}" for k in ("k_e", "k_r1", "k_r2")
    )
    means = "; ".join(f"{v} ({MEANING.get(v, 'candidate')})" for v in verdict)
    kind = "a partial explanation" if unexplained else "the explanation"
    located = "".join(
        f" Defect: {x['experiment']}, {x['where']}: {x['family']} ×{x['factor']:.3g} "
        f"± {x['stderr']:.2g}."
        for x in d.defects
    ) + "".join(f" {f['message']}." for f in d.defect_search.get("findings", []))
    return (
        f"{head}; the mismatch is systematic in {', '.join(exps) or 'the records'}. "
        f"Forward selection finds {kind}: {means}. Steps: {path}. The joint refit leaves "
        f"{m.stats.rms_ratio:.3g} σ (BIC {bs.bic:.5g} → {m.stats.bic:.5g}, paper cost K "
        f"{base.cost:.4g} → {m.cost:.4g}). Fitted extra parameters: {extras}; base "
        f"stiffnesses {bases}.{located}{missing}{ftxt}"
    )
