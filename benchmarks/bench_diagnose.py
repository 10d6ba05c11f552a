"""Diagnosis benchmark: every candidate and the joint steps, wall time per stage.

Runs :func:`bipanto.diagnosis.diagnose` on a five-experiment data set (default
``data/concealed-contact``; ``--all`` runs the four ``data/concealed-*`` sets,
``--openworld`` the eight ``data/openworld-*`` sets against their truths in
``tests/diagnosis/truth``) with ``--workers`` processes and prints the wall
time of each stage (baseline fit, locate, each forward step's screening and
refits, report), the verdict, the RMS residual over the noise before and
after, base-stiffness errors (open-world sets), and whether the total meets
the target (≤ 120 s on 2 cores). The machine's load (start and end) and the
CPU time of this process and its workers are printed too: on a shared machine
the wall times scale with the load, the CPU time much less.

Usage::

    python benchmarks/bench_diagnose.py [--dataset DIR | --all | --openworld] [--workers 2]
        [--steps 50] [--out f.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import threading
import time
from pathlib import Path

from bipanto.diagnosis import DiagnosisOptions, diagnose
from bipanto.experiments.recordings import load_dataset
from bipanto.io.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 120.0


class _CPU:
    """CPU time (user + system, s) of this process and every worker it spawned.

    Workers are forked from a forkserver and gone when the diagnosis ends, so a
    thread samples the process tree every 0.2 s (psutil; without it, this
    process's own time only, which misses the workers)."""

    def __init__(self) -> None:
        self.seen: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _poll(self) -> None:
        try:
            import psutil
        except ImportError:
            return
        me = psutil.Process()
        while not self._stop.wait(0.2):
            for p in [me, *me.children(recursive=True)]:
                try:
                    t = p.cpu_times()
                    self.seen[p.pid] = t.user + t.system
                except psutil.Error:
                    pass

    def __enter__(self) -> _CPU:
        self._t0 = resource.getrusage(resource.RUSAGE_SELF)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        own = resource.getrusage(resource.RUSAGE_SELF)
        self.own = own.ru_utime + own.ru_stime - self._t0.ru_utime - self._t0.ru_stime
        # the workers' last samples (this process's own time measured exactly)
        self.total = self.own + sum(v for k, v in self.seen.items() if k != os.getpid())


def run(path: Path, workers: int, steps: int, report: Path | None) -> dict:
    """One diagnosis; returns its timings and headline results."""
    ds = load_dataset(path)
    t0, load0 = time.perf_counter(), os.getloadavg()[0]
    with _CPU() as cpu:
        d = diagnose(
            ds,
            DiagnosisOptions(steps=steps),
            workers=workers,
            out=report,
            progress=lambda line: print(f"  {line}", flush=True),
        )
    wall = time.perf_counter() - t0
    truth_file = ROOT / "tests" / "diagnosis" / "truth" / f"{path.name}.json"
    truth = json.loads(truth_file.read_text("utf-8")) if truth_file.exists() else {}
    base = truth.get("base", {})
    return {
        "expected": truth.get("expected_candidates"),
        "base_error": {k: d.improved.params[k] / v - 1 for k, v in base.items()},
        "forms": d.forms,
        "instrument": d.instrument,
        "unexplained": d.unexplained,
        "cost_before": d.baseline.cost,
        "cost_after": d.improved.cost,
        "cpu_s": cpu.total,
        "load_start": load0,
        "load_end": os.getloadavg()[0],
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
    p.add_argument("--openworld", action="store_true", help="the eight data/openworld-* sets")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--steps", type=int, default=100, help="dense path increments")
    p.add_argument("--report", type=Path, help="also write the report into this directory")
    p.add_argument("--out", type=Path, help="write the results as JSON")
    a = p.parse_args()
    pattern = "concealed-*" if a.all else "openworld-*" if a.openworld else None
    sets = sorted((ROOT / "data").glob(pattern)) if pattern else [a.dataset]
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
        errs = ", ".join(f"{k} {100 * v:+.1f} %" for k, v in r["base_error"].items())
        print(
            f"  => verdict {r['verdict'] or '[]'} (expected {r['expected']}); RMS/σ "
            f"{r['rms_ratio_before']:.3g} -> {r['rms_ratio_after']:.3g}; K "
            f"{r['cost_before']:.4g} -> {r['cost_after']:.4g}; {errs}\n"
            f"     total {r['total_s']:.1f} s, CPU {r['cpu_s']:.1f} s, load "
            f"{r['load_start']:.2f} -> {r['load_end']:.2f} "
            f"({'meets' if r['meets_target'] else 'MISSES'} the {TARGET_S:.0f} s target)\n"
            f"     {stages}"
        )
    if a.out:
        write_text(a.out, json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
