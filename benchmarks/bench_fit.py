"""Identification benchmark on ``data/paper-synthetic`` from the paper's start (20, 10, 50).

Measures (wall times are medians over ``--repeats``):

* one full cost evaluation (5 experiments × 20 equilibria), serially and on
  ``--workers`` processes, without and with the exact Jacobian;
* least squares (exact Jacobian): evaluations, path solves, wall time;
* Nelder–Mead (the paper's optimiser): evaluations, wall time (``--nm-repeats``).

Targets on 2 cores: Nelder–Mead ≤ 60 s, least squares ≤ 10 s, one cost
evaluation ≤ 0.3 s. Usage::

    python benchmarks/bench_fit.py [--workers 2] [--repeats 3] [--nm-repeats 1] [--out f.json]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _timing import median_time

from bipanto import PAPER_PARAMS, PAPER_START
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import Evaluator, fit
from bipanto.identification.executors import make_executor
from bipanto.io.atomic import write_text

DATA = Path(__file__).resolve().parents[1] / "data" / "paper-synthetic"
NAMES = ("k_e", "k_r1", "k_r2")
TARGETS = {"cost_evaluation_s": 0.3, "least_squares_s": 10.0, "nelder_mead_s": 60.0}


def bench_cost(ds, workers: int, repeats: int) -> dict:
    out = {}
    for w in sorted({1, workers}):
        ex = make_executor(w)
        try:
            ev = Evaluator(ds, executor=ex)
            ev.evaluate(PAPER_START)  # warm up workers and experiment caches
            t0, _ = median_time(lambda ev=ev: ev.evaluate(PAPER_PARAMS), repeats)
            t1, _ = median_time(lambda ev=ev: ev.evaluate(PAPER_PARAMS, NAMES), repeats)
        finally:
            ex.close()
        out[f"workers={w}"] = {"cost_s": t0, "cost_and_jacobian_s": t1}
    return out


def bench_fit(ds, method: str, workers: int, repeats: int) -> dict:
    t, r = median_time(lambda: fit(ds, method, PAPER_START, workers=workers), repeats)
    err = {k: r.values[k] / PAPER_PARAMS[k] - 1 for k in NAMES}
    return {
        "wall_s": t,
        "evaluations": r.evaluations,
        "solves": r.solves,
        "cost": r.cost,
        "params": r.values,
        "rel_error_vs_generating": err,
        "success": r.success,
        "message": r.message,
        "stderr": r.stderr,
        "workers": workers,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--nm-repeats", type=int, default=1)
    ap.add_argument("--skip-nm", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    ds = load_dataset(DATA)
    res: dict = {"data": str(DATA), "cpus": os.cpu_count(), "start": PAPER_START}
    res["cost_evaluation"] = bench_cost(ds, a.workers, a.repeats)
    for w in sorted({1, a.workers}):
        res[f"least_squares_workers={w}"] = bench_fit(ds, "least-squares", w, a.repeats)
    if not a.skip_nm:
        res[f"nelder_mead_workers={a.workers}"] = bench_fit(
            ds, "nelder-mead", a.workers, a.nm_repeats
        )
    best = {
        "cost_evaluation_s": min(v["cost_s"] for v in res["cost_evaluation"].values()),
        "least_squares_s": min(
            v["wall_s"] for k, v in res.items() if k.startswith("least_squares")
        ),
    }
    if not a.skip_nm:
        best["nelder_mead_s"] = res[f"nelder_mead_workers={a.workers}"]["wall_s"]
    res["targets"] = {
        k: {"target_s": TARGETS[k], "measured_s": v, "met": v <= TARGETS[k]}
        for k, v in best.items()
    }
    text = json.dumps(res, indent=1)
    if a.out:
        write_text(a.out, text + "\n")
    print(text)


if __name__ == "__main__":
    main()
