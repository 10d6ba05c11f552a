"""Cyclic-path benchmark: A1 loaded to 10, 20, 30, 40, 50 mm, unloaded to zero force between.

Elastic (paper parameters) and elastoplastic pins (``M_y = 2`` N·mm,
``H_p = 3`` N·mm/rad) at the default 0.5 mm step (~600 equilibrium states for
the elastic model): median wall time and CPU time of the whole path (solver
built inside, numba kernels warmed up before), states, Newton iterations,
factorisations, and the split of the solver's time. Target (issue 14): ≤ 2 s.

``--diagnose``: the blind diagnoses of ``data/cyclic-{plastic-pins,plastic-bars,
elastic}`` in their full form (A1 and A2, ``diagnose()`` defaults: 50 path
points per ``u_max``): median wall and CPU time per set (``--diagnose-repeats``),
the named effect and the errors against ``tests/diagnosis/truth/cyclic-*.json``.
Target (issue 14): ≤ 3 min.

Usage: ``python benchmarks/bench_cycles.py [--repeats 5] [--step 0.5]
[--diagnose [--diagnose-repeats 1] [--workers 1] [--sets plastic-pins,...]]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _timing import median_time

import bipanto
from bipanto.experiments import preset
from bipanto.model import SpringModel
from bipanto.physics.plasticity import plastic_model
from bipanto.solver import PathSolver
from bipanto.solver.history import cycle_history

LEVELS = (10.0, 20.0, 30.0, 40.0, 50.0)
ROOT = Path(__file__).resolve().parents[1]
SETS = ("plastic-pins", "plastic-bars", "elastic")


def diagnoses(sets, repeats: int, workers: int) -> None:
    """Blind diagnoses of the cyclic data sets: times, named effect, errors against the truth."""
    from bipanto.diagnosis import diagnose
    from bipanto.experiments.recordings import load_dataset

    for name in sets:
        ds = load_dataset(ROOT / "data" / f"cyclic-{name}")
        truth = json.loads((ROOT / "tests/diagnosis/truth" / f"cyclic-{name}.json").read_text())
        cpu, out = [], []

        def run():
            c = time.process_time()
            out.append(diagnose(ds, workers=workers))
            cpu.append(time.process_time() - c)

        wall, _ = median_time(run, repeats)
        d = out[-1]
        want = {**truth["base"], **truth["params"]}
        err = ", ".join(
            f"{k} {100 * (d.improved.params[k] / v - 1):+.1f} %" for k, v in want.items()
        )
        print(
            f"{name:>13}: effect {truth['effect']!r} -> verdict {d.verdict}; wall {wall:.0f} s "
            f"(median of {repeats}, {workers} worker(s)), CPU {np.median(cpu):.0f} s (this "
            f"process); {err}; RMS/σ baseline {d.baseline.stats.rms_ratio:.3g}, improved "
            f"{d.improved.stats.rms_ratio:.3g}; stages "
            + ", ".join(f"{k} {v:.0f} s" for k, v in d.stages.items())
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--diagnose", action="store_true", help="also the blind diagnoses")
    ap.add_argument("--diagnose-repeats", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--sets", default=",".join(SETS))
    args = ap.parse_args()
    exp = preset("A1")
    models = {
        "elastic": lambda: SpringModel(exp.network, bipanto.PAPER_PARAMS),
        "plastic pins": lambda: plastic_model(
            exp.network, {**bipanto.PAPER_PARAMS, "M_y": 2.0, "H_p": 3.0}
        ),
    }
    cycle_history(PathSolver(models["elastic"](), exp.reduction()), [2.0], 1.0)  # warm-up
    print(f"A1, cycles to {', '.join(f'{v:g}' for v in LEVELS)} mm, step {args.step} mm")
    for name, make in models.items():
        solvers = []

        def run():
            sv = PathSolver(make(), exp.reduction())
            solvers.append(sv)
            return cycle_history(sv, LEVELS, args.step, "A1")

        cpu = []

        def timed():
            c = time.process_time()
            out = run()
            cpu.append(time.process_time() - c)
            return out

        wall, res = median_time(timed, args.repeats)
        sv = solvers[-1]
        split = ", ".join(f"{k} {v:.2f} s" for k, v in sv.timings.items())
        print(
            f"{name:>13}: wall {wall:.2f} s (median of {args.repeats}), CPU "
            f"{np.median(cpu):.2f} s; {res.n_steps} states, {int(res.iterations.sum())} "
            f"Newton iterations, {sv.n_factorizations} factorisations, "
            f"{int(res.cuts.sum())} cuts; {split}"
        )
        print(f"{'':>15}residual displacements {[round(c.residual_mm, 2) for c in res.cycles]}")
    if args.diagnose:
        diagnoses(args.sets.split(","), args.diagnose_repeats, args.workers)


if __name__ == "__main__":
    main()
