"""Diagnosis benchmark: five experiments, the four candidates, wall time per stage.

Runs :func:`bipanto.diagnosis.diagnose` on a five-experiment data set (default
``data/concealed-contact``; ``--all`` runs the four ``data/concealed-*`` sets)
with ``--workers`` processes and prints the wall time of each stage (baseline
fit, locate, screening, each candidate refit, report), the verdict, the RMS
residual over the noise before and after, and whether the total meets the
target (≤ 300 s on 2 cores). The machine load at the start is printed too: on
a shared machine the times scale with it.

Usage::

    python benchmarks/bench_diagnose.py [--dataset DIR | --all] [--workers 2] [--out f.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from bipanto.diagnosis import diagnose
from bipanto.experiments.recordings import load_dataset
from bipanto.io.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 300.0


def run(path: Path, workers: int, steps: int, report: Path | None) -> dict:
    """One diagnosis; returns its timings and headline results."""
    ds = load_dataset(path)
    t0 = time.perf_counter()
    d = diagnose(
        ds,
        workers=workers,
        steps=steps,
        out=report,
        progress=lambda line: print(f"  {line}", flush=True),
    )
    wall = time.perf_counter() - t0
    return {
        "dataset": str(path),
        "experiments": ds.names,
        "workers": workers,
        "stages_s": d.stages,
        "total_s": wall,
        "verdict": d.verdict,
        "rms_ratio_before": d.baseline.stats.rms_ratio,
        "rms_ratio_after": d.improved.stats.rms_ratio,
        "params": d.improved.params,
        "meets_target": wall <= TARGET_S,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, default=ROOT / "data" / "concealed-contact")
    p.add_argument("--all", action="store_true", help="the four data/concealed-* sets")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--steps", type=int, default=100, help="dense path increments")
    p.add_argument("--report", type=Path, help="also write the report into this directory")
    p.add_argument("--out", type=Path, help="write the results as JSON")
    a = p.parse_args()
    sets = sorted((ROOT / "data").glob("concealed-*")) if a.all else [a.dataset]
    print(
        f"load average at start: {', '.join(f'{x:.2f}' for x in os.getloadavg())} "
        f"on {os.cpu_count()} cores"
    )
    results = []
    for path in sets:
        print(f"{path.name}:")
        rep = a.report / path.name if a.report else None
        r = run(path, a.workers, a.steps, rep)
        results.append(r)
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in r["stages_s"].items())
        print(
            f"  => verdict {r['verdict'] or '[]'}; RMS/σ {r['rms_ratio_before']:.3g} -> "
            f"{r['rms_ratio_after']:.3g}; total {r['total_s']:.1f} s "
            f"({'meets' if r['meets_target'] else 'MISSES'} the {TARGET_S:.0f} s target)\n"
            f"     {stages}"
        )
    if a.out:
        write_text(a.out, json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
