"""Defect search benchmark: every ``data/defect-*`` set blind, with times and errors.

For each set: a baseline fit on the dense force records (bounded
Levenberg–Marquardt, as the diagnosis's baseline), then
:func:`bipanto.diagnosis.defects.find_defects` (the sensitivity search over all
cells × 3 families of every specimen, refit and acceptance). Prints per set the
located cells and factors against the truth (``tests/diagnosis/truth``), the
base-stiffness errors, the RMS/σ after the refit, the wall times of the baseline
fit, the search and the refits, and whether baseline + search meets the target
(≤ 180 s on 2 cores). ``--freeform`` also fits the free-form pin law on
``data/freeform-saturating`` and reports the fraction of the strain grid where
the generating law lies inside the 95 % band. ``--diagnose fused`` runs the
whole :func:`bipanto.diagnosis.diagnose` (baseline, forward selection, defect
search, free-form laws, report and figures) on ``data/defect-<set>`` and reports
its wall time, the CPU time of this process (the pool's workers are the
forkserver's children, not counted), the stage times,
the verdict, the located cells and the base-stiffness errors (target: ≤ 180 s
on 2 cores for a 9×9 specimen).

Usage::

    python benchmarks/bench_defects.py [--sets fused,broken] [--workers 2] [--freeform]
                                       [--diagnose fused] [--out f.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
from _timing import median_time

from bipanto import PAPER_PARAMS
from bipanto.diagnosis.defects import find_defects, fit_freeform
from bipanto.experiments.recordings import load_dataset
from bipanto.identification.cost import DenseSettings
from bipanto.identification.executors import make_executor
from bipanto.identification.optimize import fit
from bipanto.identification.stats import estimate_noise
from bipanto.io.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 180.0
SETS = ("fused", "weak", "broken", "clamp", "forceonly", "none")


def _baseline(ds, sigma, executor):
    settings = DenseSettings(sigma, steps=40)
    return fit(ds, "levenberg-marquardt", dict(PAPER_PARAMS), settings=settings, executor=executor)


def run(name: str, executor) -> dict:
    ds = load_dataset(ROOT / "data" / f"defect-{name}")
    truth = json.loads((ROOT / "tests/diagnosis/truth" / f"defect-{name}.json").read_text())
    sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
    t0 = time.perf_counter()
    base = _baseline(ds, sigma, executor)
    t1 = time.perf_counter()
    s = find_defects(ds, base, sigma, executor=executor)
    t2 = time.perf_counter()
    final = s.refit.values if s.refit else base.values
    return {
        "set": name,
        "truth": truth["defects"],
        "defects": [d.to_dict() for d in s.defects],
        "flagged": [d.to_dict() for d in s.flagged],
        "findings": [f.message for f in s.findings],
        "warnings": s.warnings,
        "accepted": s.accepted,
        "base_error_pct": {k: 100 * (final[k] / v - 1) for k, v in truth["base"].items()},
        "rms_ratio": s.refit.statistics.rms_ratio if s.refit else base.statistics.rms_ratio,
        "baseline_s": t1 - t0,
        "search_s": t2 - t1,
        "total_s": t2 - t0,
        "meets_target": t2 - t0 <= TARGET_S,
    }


def freeform(executor) -> dict:
    ds = load_dataset(ROOT / "data" / "freeform-saturating")
    truth = json.loads((ROOT / "tests/diagnosis/truth/freeform-saturating.json").read_text())
    sigma = {r.name: estimate_noise(*r.loading_curve()) for r in ds}
    t0 = time.perf_counter()
    base = _baseline(ds, sigma, executor)
    ff = fit_freeform(ds, "pins", sigma, base, executor=executor)
    law, k = truth["law"], truth["base"]["k_r1"]
    s = np.asarray(ff.record["strain"])
    g = k * (1 + law["a"] * np.tanh(s / law["s1"]) ** 2)
    inside = np.abs(np.asarray(ff.record["stiffness"]) - g) <= np.asarray(ff.record["band"])
    return {
        "intervals": ff.intervals,
        "cv": ff.cv,
        "rms_ratio_baseline": base.statistics.rms_ratio,
        "rms_ratio": ff.fit.statistics.rms_ratio,
        "inside_band": float(inside.mean()),
        "base_error_pct": {
            k2: 100 * (ff.fit.values[k2] / v - 1) for k2, v in truth["base"].items()
        },
        "wall_s": time.perf_counter() - t0,
    }


def full_diagnosis(name: str, workers: int) -> dict:
    """A whole diagnosis with defects on ``data/defect-<name>`` (wall and CPU time)."""
    import resource
    import tempfile

    from bipanto.diagnosis import diagnose

    truth = json.loads((ROOT / "tests/diagnosis/truth" / f"defect-{name}.json").read_text())

    def cpu() -> float:
        a, b = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime

    c0, t0 = cpu(), time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        d = diagnose(ROOT / "data" / f"defect-{name}", workers=workers, out=out)
    wall, used = time.perf_counter() - t0, cpu() - c0
    return {
        "set": name,
        "workers": workers,
        "wall_s": wall,
        "cpu_main_s": used,
        "stages_s": d.stages,
        "verdict": d.verdict,
        "truth": truth["defects"],
        "defects": d.defects,
        "rms_ratio": d.improved.stats.rms_ratio,
        "base_error_pct": {
            k: 100 * (d.improved.params[k] / v - 1) for k, v in truth["base"].items()
        },
        "meets_target": wall <= TARGET_S,
    }


def sensitivity_cost() -> dict:
    """Wall time of one A1 evaluation with all 246 Jacobian columns against 3 columns."""
    from bipanto.diagnosis.defects import STEPS, FieldSettings
    from bipanto.identification.evaluator import Evaluator
    from bipanto.physics.defects import DefectSpec, all_factor_names

    ds = load_dataset(ROOT / "data" / "defect-none").subset(["A1"])
    names = all_factor_names("A1", 9, 9)
    settings = FieldSettings({"A1": 0.025}, {"A1": 0.02}, STEPS)
    base = ["k_e", "k_r1", "k_r2"]
    p = {**PAPER_PARAMS, **dict.fromkeys(names, 1.0)}
    t_all, _ = median_time(
        lambda: Evaluator(ds, DefectSpec(factors=tuple(names)), settings).evaluate(p, base + names),
        3,
    )
    t_base, _ = median_time(lambda: Evaluator(ds, DefectSpec(), settings).evaluate(p, base), 3)
    return {"columns": len(names) + 3, "all_columns_s": t_all, "base_columns_s": t_base,
            "ratio": t_all / t_base}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default=",".join(SETS))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--freeform", action="store_true")
    p.add_argument("--sensitivity", action="store_true", help="time the 246-column Jacobian")
    p.add_argument("--diagnose", metavar="SET", help="a whole diagnosis of data/defect-SET")
    p.add_argument("--out", type=Path)
    a = p.parse_args()
    if a.diagnose:  # its own process pool: nothing else runs
        print(f"load average at start: {os.getloadavg()[0]:.2f}")
        r = full_diagnosis(a.diagnose, a.workers)
        print(json.dumps(r, indent=1, default=float), flush=True)
        if a.out:
            write_text(a.out, json.dumps(r, indent=1, default=float) + "\n")
        return
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    executor = make_executor(a.workers)
    out = []
    try:
        for name in a.sets.split(","):
            r = run(name, executor)
            out.append(r)
            print(json.dumps(r, default=float), flush=True)
        if a.sensitivity:
            r = sensitivity_cost()
            out.append({"sensitivity": r})
            print(json.dumps(r), flush=True)
        if a.freeform:
            r = freeform(executor)
            out.append({"freeform": r})
            print(json.dumps(r, default=float), flush=True)
    finally:
        executor.close()
    if a.out:
        write_text(a.out, json.dumps(out, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
