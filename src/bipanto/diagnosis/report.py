"""Text and Markdown reports of a :class:`~.result.Diagnosis`, and the output directory."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from ..experiments.recordings import DataSet
from ..io.atomic import write_text
from ..modelspec import ModelSpec
from .cyclic import MONOTONE_NOTE
from .result import NO_PHYSICS_NEEDED, Diagnosis, ModelFit


def _params(m: ModelFit) -> str:
    return ", ".join(
        f"{k} = {v:.4g}"
        + (f" ± {m.stats.stderr[k]:.2g}" if math.isfinite(m.stats.stderr.get(k, math.nan)) else "")
        for k, v in m.params.items()
    )


def text_report(d: Diagnosis) -> str:
    """Plain-text summary (what the CLI prints)."""
    b = d.baseline
    verdict = (
        ", ".join(d.verdict)
        if d.verdict
        else (
            "[] — " + NO_PHYSICS_NEEDED
            if d.fits_to_noise
            else "[] (no candidate explains the mismatch)"
        )
    )
    lines = [
        f"diagnosis of {d.dataset or 'data set'} ({', '.join(d.experiments)}): verdict {verdict}",
        "  noise σ from the records: "
        + ", ".join(f"{k} {1e3 * v:.3g} mN" for k, v in d.sigma.items()),
        f"  baseline: K = {b.cost:.5g}, RMS/σ = {b.stats.rms_ratio:.3g}, BIC = "
        f"{b.stats.bic:.6g}; {_params(b)}",
    ]
    if d.mismatches:
        lines.append("  mismatches of the baseline (all findings in diagnosis.json, report.md):")
        for name in d.experiments:
            ms = [m for m in d.mismatches if m.experiment == name]
            if not ms:
                continue
            on = [m for m in ms if m.signal.startswith("onset")]
            where = f", residual leaves ±3σ for good from {on[0].from_mm:.3g} mm" if on else ""
            lines.append(
                f"    {name}: {len(ms) - len(on)} significant tests (smallest p = "
                f"{min(m.p_value for m in ms):.2g}){where}"
            )
    else:
        lines.append("  mismatches of the baseline: none beyond noise")
    for s in d.states:
        if s.kind in ("crossing", "near_contact"):
            lines.append(f"    state {s.experiment}: {s.signal} ({s.from_mm:.3g}–{s.to_mm:.3g} mm)")
    lines.append("  screening (score S ~ χ²(1) under the baseline):")
    for s in d.screening:
        if s.failure:
            lines.append(f"    {s.physics:20s} FAILED: {s.failure}")
            continue
        imp = ", ".join(f"{k} ≈ {v:.3g}" for k, v in s.implied.items())
        lines.append(
            f"    {s.physics:20s} S = {s.statistic:10.4g}  ρ = {s.correlation:+.2f}  {imp}"
        )
    lines.append("  refits (best first):")
    for c in d.candidates:
        if not c.ok:
            lines.append(f"    {c.physics:20s} FAILED: {c.failure}")
            continue
        m, k = c.model, c.comparison
        lines.append(
            f"    {c.physics:20s} {'ACCEPTED' if c.accepted else 'rejected'}  K = "
            f"{m.cost:.4g}  RMS/σ = {m.stats.rms_ratio:.3g}  BIC = {m.stats.bic:.6g}"
            f"  F = {k.f_statistic:.3g} (p = {k.f_p:.2g})  z({k.null_parameter}) = "
            f"{k.z:.3g}  hold-out {m.stats.holdout_tail:.3g} vs "
            f"{b.stats.holdout_tail:.3g}"
        )
        lines.append(f"      {_params(m)}")
        if k.reasons or c.note:
            lines.append("      " + "; ".join(k.reasons + ([c.note] if c.note else [])))
    lines.append(
        f"  improved fit ({d.improved.physics}): K = {d.improved.cost:.5g}, RMS/σ = "
        f"{d.improved.stats.rms_ratio:.3g}"
    )
    lines.append("  " + d.conclusion)
    lines.append("  " + MONOTONE_NOTE)
    lines.append(
        "  wall time "
        + ", ".join(f"{k} {v:.1f} s" for k, v in d.stages.items())
        + f"; total {d.wall_s:.1f} s"
    )
    return "\n".join(lines)


def markdown_report(d: Diagnosis, figures: dict[str, list[str]]) -> str:
    """``report.md``: costs before/after, extra parameters, figures, the conclusion."""
    b, i = d.baseline, d.improved
    out = [
        f"# Diagnosis of `{d.dataset or 'data set'}`",
        "",
        f"**Verdict:** {', '.join(d.verdict) if d.verdict else '[]'}"
        + (
            ""
            if d.verdict
            else (
                f" — {NO_PHYSICS_NEEDED}."
                if d.fits_to_noise
                else " — no candidate explains the mismatch."
            )
        ),
        "",
        d.conclusion,
        "",
        MONOTONE_NOTE,
        "",
        "## Cost per experiment, before and after",
        "",
        f"Baseline vs improved fit ({i.physics}). K_i is the paper's cost (eq. 20) of "
        "one experiment; RMS/σ compares every recorded sample with the noise estimated "
        "from the record itself (1 = noise floor).",
        "",
        "| experiment | σ (mN) | K_i before | K_i after | RMS/σ before | RMS/σ after |",
        "|---|---|---|---|---|---|",
    ]
    for n in d.experiments:
        pb, pi = b.stats.per_experiment[n], i.stats.per_experiment[n]
        out.append(
            f"| {n} | {1e3 * d.sigma[n]:.3g} | {b.cost_per_experiment[n]:.4g} | "
            f"{i.cost_per_experiment[n]:.4g} | {pb['rms_ratio']:.3g} | "
            f"{pi['rms_ratio']:.3g} |"
        )
    out += [
        f"| all | | {b.cost:.4g} | {i.cost:.4g} | {b.stats.rms_ratio:.3g} | "
        f"{i.stats.rms_ratio:.3g} |",
        "",
        "## Candidates",
        "",
        "Hold-out: mean squared error (σ² units) of the largest 25 % of each record "
        "predicted from the rest; LOEO: of each experiment predicted from the others "
        "(both by one Gauss–Newton step from the full fit).",
        "",
        "| physics | accepted | K | RMS/σ | BIC | F (p) | z of extra | hold-out | LOEO | "
        "parameters |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| baseline | — | {b.cost:.4g} | {b.stats.rms_ratio:.3g} | {b.stats.bic:.6g} | — "
        f"| — | {b.stats.holdout_tail:.3g} | {b.stats.holdout_loeo:.3g} | {_params(b)} |",
    ]
    for c in d.candidates:
        if not c.ok:
            out.append(f"| {c.physics} | failed | | | | | | | | {c.failure} |")
            continue
        m, k = c.model, c.comparison
        yes = ("**yes**" if c.needed else "yes (not needed)") if c.accepted else "no"
        out.append(
            f"| {c.physics} | {yes} | {m.cost:.4g} | "
            f"{m.stats.rms_ratio:.3g} | {m.stats.bic:.6g} | {k.f_statistic:.3g} "
            f"({k.f_p:.2g}) | {k.z:.3g} ({k.null_parameter}) | "
            f"{m.stats.holdout_tail:.3g} | {m.stats.holdout_loeo:.3g} | {_params(m)} |"
        )
    if i.extras:
        out += [
            "",
            "Fitted extra parameters of the improved fit: "
            + ", ".join(
                f"{k} = {v:.4g} ± {i.stats.stderr.get(k, math.nan):.2g}"
                for k, v in i.extras.items()
            )
            + ".",
        ]
    out += ["", "## Where the baseline misses", ""]
    if d.mismatches:
        out += [
            f"- {m.experiment}, {m.from_mm:.3g}–{m.to_mm:.3g} mm: {m.signal} "
            f"(statistic {m.statistic:.3g}, p = {m.p_value:.2g})"
            for m in d.mismatches
        ]
    else:
        out.append(
            f"No test finds a systematic residual (Bonferroni, α = {d.alpha:g} per experiment)."
        )
    out += [
        f"- state {s.experiment}: {s.signal}"
        for s in d.states
        if s.kind in ("crossing", "near_contact")
    ]
    out += [f"- positions {p.experiment}: {p.signal}" for p in d.positions]
    out += [
        "",
        "## Screening",
        "",
        "| physics | signature | S | ρ | implied |",
        "|---|---|---|---|---|",
    ]
    for s in d.screening:
        out.append(
            f"| {s.physics} | {s.signature or s.failure} | {s.statistic:.4g} | "
            f"{s.correlation:+.2f} | "
            + ", ".join(f"{k} ≈ {v:.3g}" for k, v in s.implied.items())
            + " |"
        )
    for title, key in (
        ("Force curves before and after", "curves"),
        ("Residuals before and after", "residuals"),
        ("Deformed shape at the worst displacement", "shape"),
    ):
        if figures.get(key):
            out += ["", f"## {title}", ""] + [f"![{key}]({f})" for f in figures[key]]
    out += [
        "",
        "Wall time: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in d.stages.items())
        + f"; total {d.wall_s:.1f} s.",
        "",
    ]
    return "\n".join(out)


def write_outputs(
    d: Diagnosis, out: Path, ds: DataSet, specs: Sequence[ModelSpec], figures: bool = True
) -> None:
    """Write ``report.md`` (and PNG figures) into ``out`` (``diagnosis.json`` is saved last)."""
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, list[str]] = {}
    if figures:
        from ..plotting import diagnosis as plots

        files["curves"] = [plots.force_curves(d, out / "force_curves.png").name]
        files["residuals"] = [plots.residual_plot(d, out / "residuals.png").name]
        shape = plots.worst_shape(d, ds, specs, out / "shape_worst.png")
        if shape is not None:
            files["shape"] = [shape.name]
    write_text(out / "report.md", markdown_report(d, files))
