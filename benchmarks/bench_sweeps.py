"""Sweep benchmark: serial versus a Dask ``LocalCluster`` on ``data/paper-synthetic``.

Three sweeps of issue 6, each run serially and on a ``LocalCluster`` of
``--workers`` processes (one thread each), with a check that both give the
same numbers bit for bit:

* a loss surface (``n×n + n`` cost evaluations, paper Fig. 9),
* a multi-start least-squares fit (``--starts`` fits),
* a parametric noise bootstrap (``--replicates`` refits).

Times include the cluster's start-up (reported separately), so the speed-up is
what a user sees. Usage::

    python benchmarks/bench_sweeps.py [--workers 2] [--grid 5] [--starts 4]
        [--replicates 4] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from pathlib import Path

from _timing import median_time

from bipanto import PAPER_PARAMS, PAPER_START
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import Evaluator
from bipanto.identification.executors import make_executor
from bipanto.identification.sensitivity import loss_surface
from bipanto.identification.sweeps import RunOptions, bootstrap, multistart
from bipanto.io.atomic import write_text

DATA = Path(__file__).resolve().parents[1] / "data" / "paper-synthetic"


def numbers(d):
    """``d`` without the fields that name the executor or time it."""
    if isinstance(d, dict):
        return {k: numbers(v) for k, v in d.items() if k not in ("wall_s", "executor", "workers")}
    if isinstance(d, list):
        return [numbers(v) for v in d]
    return d


def _surface(ds, ex, n: int) -> dict:
    s = loss_surface(Evaluator(ds, executor=ex), PAPER_PARAMS, n=n)
    return {"cost": s.cost, "line_cost": s.line_cost, "per_experiment": s.per_experiment}


def _multistart(ds, ex, starts: int) -> dict:
    return numbers(multistart(ds, starts, seed=1, run=RunOptions(executor=ex)).to_dict())


def _bootstrap(ds, ex, replicates: int) -> dict:
    r = bootstrap(
        ds, PAPER_PARAMS, replicates, seed=1, start=PAPER_START, run=RunOptions(executor=ex)
    )
    return numbers(r.to_dict())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--grid", type=int, default=5, help="loss-surface points per axis")
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--replicates", type=int, default=4)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    ds = load_dataset(DATA)
    t = time.perf_counter()
    cluster = make_executor(a.workers, dask="local")
    startup = time.perf_counter() - t
    sweeps = {
        f"loss surface {a.grid}x{a.grid}+{a.grid} evaluations": (_surface, a.grid),
        f"multi-start, {a.starts} least-squares fits": (_multistart, a.starts),
        f"bootstrap, {a.replicates} refits": (_bootstrap, a.replicates),
    }
    rows = []
    try:
        print(f"LocalCluster with {a.workers} workers started in {startup:.1f} s")
        print(f"{'sweep':42s} {'serial s':>9s} {'dask s':>8s} {'speed-up':>8s}  identical")
        for name, (run, size) in sweeps.items():
            serial = make_executor(1)
            t_s, out_s = median_time(lambda run=run, size=size: run(ds, serial, size), 1)
            t_d, out_d = median_time(lambda run=run, size=size: run(ds, cluster, size), 1)
            same = json.dumps(out_s) == json.dumps(out_d)
            rows.append(
                {
                    "sweep": name,
                    "serial_s": t_s,
                    "dask_s": t_d,
                    "speedup": t_s / t_d,
                    "identical": same,
                }
            )
            print(f"{name:42s} {t_s:9.1f} {t_d:8.1f} {t_s / t_d:8.2f}  {same}", flush=True)
    finally:
        cluster.close()
    res = {
        "data": str(DATA),
        "cpus": os.cpu_count(),
        "workers": a.workers,
        "cluster_startup_s": startup,
        "sweeps": rows,
        "peak_rss_MB_main_process": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if a.json:
        write_text(a.json, json.dumps(res, indent=1) + "\n")
    if not all(r["identical"] for r in rows):
        raise SystemExit("a Dask sweep differs from the serial run")


if __name__ == "__main__":
    main()
