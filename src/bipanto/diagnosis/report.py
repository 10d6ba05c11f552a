"""Text and Markdown reports of a :class:`~.result.Diagnosis`, and the output directory."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..experiments.recordings import DataSet
from ..io.atomic import write_text
from ..modelspec import ModelSpec
from .cyclic import MONOTONE_NOTE
from .result import NO_PHYSICS_NEEDED, Diagnosis, ModelFit
from .summary import where as where_text


def _params(m: ModelFit) -> str:
    return ", ".join(
        f"{k} = {v:.4g}"
        + (f" ± {m.stats.stderr[k]:.2g}" if math.isfinite(m.stats.stderr.get(k, math.nan)) else "")
        for k, v in m.params.items()
    )


def _step_rows(d: Diagnosis) -> list[str]:
    """One line per forward step: what it added, cost, RMS/σ, BIC."""
    return [
        f"{s['step']}: {s['added'] or 'baseline'}{' (' + s['form'] + ')' if s['form'] else ''}"
        f" — K = {s['cost']:.4g}, χ² = {s['chi2']:.5g}, RMS/σ = {s['rms_ratio']:.3g}, "
        f"BIC = {s['bic']:.6g}"
        for s in d.steps
    ]


def text_report(d: Diagnosis) -> str:
    """The report the CLI prints: ``report.md`` without its figures."""
    return markdown_report(d, {})


def markdown_report(d: Diagnosis, figures: dict[str, list[str]]) -> str:
    """``report.md``: costs before/after, extra parameters, figures, the conclusion."""
    b, i = d.baseline, d.improved
    out = [
        f"# Diagnosis of `{d.dataset or 'data set'}`",
        "",
        f"**Verdict:** {', '.join(d.verdict) if d.verdict else '[]'}"
        + (" — partial: systematic residual remains (see Unexplained)" if d.partial else "")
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
        f"Baseline vs improved fit ({'+'.join(i.physics) or 'baseline'}). K_i is the "
        "paper's cost (eq. 20) of one experiment; RMS/σ compares every recorded sample "
        "with the noise estimated from the record itself (1 = noise floor).",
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
        "## Forward selection",
        "",
        *[f"- step {row}" for row in _step_rows(d)],
        "",
        "## Refits",
        "",
        "Each refit extends the model of its step's start. Hold-out: mean squared "
        "error (σ² units) of the largest 25 % of each record predicted from the rest; "
        "LOEO: of each experiment predicted from the others (both by one Gauss–Newton "
        "step from the full fit).",
        "",
        "| step | physics | accepted | K | RMS/σ | BIC | F (p) | z of extra | hold-out | LOEO | "
        "parameters |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        f"| 0 | baseline | — | {b.cost:.4g} | {b.stats.rms_ratio:.3g} | {b.stats.bic:.6g} | — "
        f"| — | {b.stats.holdout_tail:.3g} | {b.stats.holdout_loeo:.3g} | {_params(b)} |",
    ]
    for c in d.candidates:
        if not c.ok:
            out.append(f"| {c.step} | {c.physics} | failed | | | | | | | | {c.failure} |")
            continue
        m, k = c.model, c.comparison
        yes = ("**yes**" if c.needed else "yes (not needed)") if c.accepted else "no"
        out.append(
            f"| {c.step} | {c.physics}{' (' + c.form + ')' if c.form else ''} | {yes} | "
            f"{m.cost:.4g} | {m.stats.rms_ratio:.3g} | {m.stats.bic:.6g} | {k.f_statistic:.3g} "
            f"({k.f_p:.2g}) | {k.z:.3g} ({k.null_parameter}) | "
            f"{m.stats.holdout_tail:.3g} | {m.stats.holdout_loeo:.3g} | {_params(m)} |"
        )
    out += [
        f"- instrument {n}: " + ", ".join(f"{k} = {v:.3g}" for k, v in x.items())
        for n, x in d.instrument.items()
    ]
    if d.unexplained:
        out += ["", "## Unexplained", ""] + [f"- {where_text([u])}" for u in d.unexplained]
    out += _defect_lines(d, figures) + _law_lines(d, figures)
    if d.warnings:
        out += ["", "## Warnings", ""] + [f"- {w}" for w in d.warnings]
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
        "| step | physics | signature | S | ρ | implied |",
        "|---|---|---|---|---|---|",
    ]
    for s in d.screening:
        out.append(
            f"| {s.step} | {s.physics} | {s.signature or s.failure} | {s.statistic:.4g} | "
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


def _defect_lines(d: Diagnosis, figures: dict[str, list[str]]) -> list[str]:
    """``## Local defects``: each accepted cell in the specimen's own terms, the
    specimen-level findings (no DIC: cannot locate to a cell), the maps."""
    s = d.defect_search
    if not s:
        return []
    out = ["", "## Local defects", ""]
    out += [
        f"- {x['experiment']}, cell {x['cell']} = {x['where']}: {x['family']} "
        f"×{x['factor']:.3g} ± {x['stderr']:.2g} ({'stiffer' if x['factor'] > 1 else 'softer'})"
        for x in d.defects
    ]
    out += [f"- {f['message']}" for f in s.get("findings", [])]
    if not d.defects and not s.get("findings"):
        flagged = ", ".join(f"{f['family']}@{f['experiment']}{f['cell']}" for f in s["flagged"])
        out.append(
            "No cell of any specimen is stiffer or softer beyond noise"
            + (f" (flagged, then rejected by the refit: {flagged})" if flagged else "")
            + "."
        )
    out += [
        "",
        "Cells: `[row, col]` from 0, row 0 at the bottom edge, column 0 at the fixed (left) "
        "clamp; in words counted from 1. Each factor multiplies the stiffness of its family "
        "in that cell (1 nominal), refitted with the shared base stiffnesses on the forces "
        "and the DIC positions.",
    ]
    return out + [f"![defects]({f})" for f in figures.get("defects", [])]


def _law_lines(d: Diagnosis, figures: dict[str, list[str]]) -> list[str]:
    """``## Free-form laws``: what was fitted, beside which parametric law, the figures."""
    if not d.laws:
        return []
    out = ["", "## Free-form laws", ""]
    for law in d.laws:
        if "failure" in law:
            out.append(f"- {law['family']}: the free-form fit failed ({law['failure']})")
            continue
        k, b = law["stiffness"], law["band"]
        out.append(
            f"- {law['family']}: monotone spline, {law['intervals']} interval(s) by "
            f"cross-validation, RMS/σ = {law['rms_ratio']:.3g}; tangent stiffness "
            f"{k[0]:.4g} → {k[-1]:.4g} ± {b[-1]:.2g} at strain {law['strain'][-1]:.3g}"
            + (f"; beside {law['parametric_form']}: {_outside(law)}" if "parametric" in law else "")
        )
    return out + [f"![laws]({f})" for f in figures.get("laws", [])]


def _outside(law: dict) -> str:
    """Where the accepted parametric law leaves the free form's band, in words."""
    s, k, b, p = (np.asarray(law[f]) for f in ("strain", "stiffness", "band", "parametric"))
    out = np.abs(p - k) > b
    if not out.any():
        return "within the free form's 95 % band at every strain"
    return (
        f"outside the free form's 95 % band on {100 * out.mean():.0f} % of the strains "
        f"(from {s[out].min():.3g}), the data ask for another shape there"
    )


def write_outputs(
    d: Diagnosis,
    out: Path,
    ds: DataSet,
    specs: Sequence[ModelSpec],
    figures: bool = True,
    search=None,
) -> None:
    """Write ``report.md`` (and PNG figures) into ``out`` (``diagnosis.json`` is saved last).

    ``search`` (a :class:`~.defects.DefectSearch`) adds a residual map per specimen
    with accepted defects.
    """
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, list[str]] = {}
    if figures:
        from ..plotting import diagnosis as plots
        from ..plotting.defects import defect_map, freeform_plot

        maps = getattr(search, "residual_map", {})
        hit = sorted({x["experiment"] for x in d.defects} & set(maps))
        files["defects"] = [defect_map(search, e, out / f"defects_{e}.png").name for e in hit]
        files["laws"] = [
            freeform_plot(
                law, out / f"law_{law['family']}.png",
                (lambda s, law=law: np.interp(s, law["strain"], law["parametric"]))
                if "parametric" in law else None,
                law.get("parametric_form", "parametric form"),
            ).name
            for law in d.laws
            if "failure" not in law
        ]  # fmt: skip

        files["curves"] = [plots.force_curves(d, out / "force_curves.png").name]
        files["residuals"] = [plots.residual_plot(d, out / "residuals.png").name]
        shape = plots.worst_shape(d, ds, specs, out / "shape_worst.png")
        if shape is not None:
            files["shape"] = [shape.name]
    write_text(out / "report.md", markdown_report(d, files))
