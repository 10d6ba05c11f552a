"""Cyclic-path benchmark: A1 loaded to 10, 20, 30, 40, 50 mm, unloaded to zero force between.

Elastic (paper parameters) and elastoplastic pins (``M_y = 2`` N·mm,
``H_p = 3`` N·mm/rad) at the default 0.5 mm step (~600 equilibrium states for
the elastic model): median wall time and CPU time of the whole path (solver
built inside, numba kernels warmed up before), states, Newton iterations,
factorisations, and the split of the solver's time. Target (issue 14): ≤ 2 s.

Usage: ``python benchmarks/bench_cycles.py [--repeats 5] [--step 0.5]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_time

import bipanto
from bipanto.experiments import preset
from bipanto.model import SpringModel
from bipanto.physics.plasticity import plastic_model
from bipanto.solver import PathSolver
from bipanto.solver.history import cycle_history

LEVELS = (10.0, 20.0, 30.0, 40.0, 50.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--step", type=float, default=0.5)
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


if __name__ == "__main__":
    main()
