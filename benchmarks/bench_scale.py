"""Scaling benchmark: bias extension of n×n-cell sheets, 10 steps.

Prints a table — cells, DOF, steps, wall time, Newton iterations, peak memory,
time per DOF and the split into element kernels / assembly / factorisation /
solves — and fits the exponent p of ``time ∝ DOF^p``. Each size runs in a
fresh subprocess so peak RSS is its own. The sheet is stretched to 10 %
nominal strain (u = 1.7 n mm for 17 mm cells) in 10 equal steps.

Usage::

    python benchmarks/bench_scale.py [--sizes 10,20,30,50,100] [--huge] [--json out.json]

``--huge`` adds the 300×300-cell sheet (≈1.8M DOF; 6-10 minutes, 9 GB);
``--include earlier.json`` adds the rows of an earlier run to the table and
the exponent fit (so the 300×300 run need not be repeated).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

import numpy as np

from bipanto.io.atomic import write_text
from bipanto.solver.linear import METHODS

CHILD = textwrap.dedent(
    """
    import json, logging, os, resource, sys, time
    import numpy as np
    import bipanto
    from bipanto.experiments import build
    from bipanto.solver import NewtonOptions, PathSolver, pardiso

    n, solver = int(sys.argv[1]), sys.argv[2]
    # step cuts and indefinite-tangent fallbacks on stderr
    logging.basicConfig(level=logging.INFO, format="  %(name)s: %(message)s")
    t0, c0 = time.perf_counter(), time.process_time()
    exp = build("sheet", "extension", n, n)
    model = bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS)
    S = PathSolver(model, exp.reduction(), NewtonOptions(linear_solver=solver))
    t1, c1 = time.perf_counter(), time.process_time()
    done = [0]
    per_step = []  # factorisations of each step (the first includes the reference state's)

    rss_steps = []  # resident MB after each step (Linux: /proc/self/statm)

    def rss_now():
        try:
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except OSError:
            return float("nan")

    def step(k):  # progress on stderr, so that long sizes show signs of life
        done[0] += k
        per_step.append(S.n_factorizations - sum(per_step))
        rss_steps.append(round(rss_now()))
        print(f"  {n}x{n}: {done[0]}/10 steps, {S.n_factorizations} factorisations, "
              f"{time.perf_counter() - t1:.0f} s, {rss_steps[-1]} MB", file=sys.stderr,
              flush=True)

    r = S.solve_path(np.linspace(0.1, 1.0, 10) * 1.7 * n, progress=step)
    t2, c2 = time.perf_counter(), time.process_time()
    print(json.dumps({
        "cells": n, "n_dof": exp.network.n_dof, "steps": 10, "setup_s": t1 - t0,
        "solve_s": t2 - t1, "wall_s": t2 - t0, "solve_cpu_s": c2 - c1, "cpu_s": c2 - c0,
        "load_average": os.getloadavg(), "newton_iterations": int(r.iterations.sum()),
        "factorizations": S.n_factorizations, "indefinite_fallbacks": S.factorizer.fallbacks,
        "shifted_minres": S.factorizer.shifted,
        "solves": S.n_solves, "krylov_solves": S.n_krylov,
        "inexact_corrections": S.n_inexact, "short_corrections": S.n_krylov_short,
        "descents": S.n_descents, "predictors": S.predictors,
        "per_step_factorizations": per_step, "rss_per_step_MB": rss_steps,
        # MKL threads of large patterns, chosen once per process (0: all cores)
        "pardiso_threads": os.environ.get("BIPANTO_PARDISO_THREADS") or pardiso._LARGE_THREADS,
        "phases_s": S.timings,
        "linear_solver": S.factorizer.method, "single_precision": S.single,
        "force_N": float(r.force[-1]),
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }))
    """
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10,20,30,50,100")
    ap.add_argument("--huge", action="store_true", help="add 300x300 cells")
    ap.add_argument("--solver", default="auto", choices=list(METHODS))
    ap.add_argument("--json", help="write the rows to this file")
    ap.add_argument(
        "--include",
        action="append",
        default=[],
        help="rows of an earlier --json run to add to the table and the fit",
    )
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",") if s] + ([300] if args.huge else [])
    earlier = [r for f in args.include for r in json.loads(open(f).read())]
    rows = []
    head = (
        f"{'cells':>7s} {'DOF':>9s} {'steps':>5s} {'wall s':>8s} {'CPU s':>8s} {'iters':>5s} "
        f"{'peak MB':>8s} {'µs/DOF':>7s}  elements/assembly/factor/solve s"
    )
    print(head)
    for n in sizes + [r["cells"] for r in earlier]:
        if n in sizes:
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(n), args.solver],
                check=True,
                stdout=subprocess.PIPE,
                text=True,
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
        else:
            r = next(r for r in earlier if r["cells"] == n)
        rows.append(r)
        ph = r["phases_s"]
        print(
            f"{n:>3d}x{n:<3d} {r['n_dof']:>9d} {r['steps']:>5d} {r['wall_s']:>8.2f} "
            f"{r.get('cpu_s', float('nan')):>8.2f} "
            f"{r['newton_iterations']:>5d} {r['peak_rss_MB']:>8.0f} "
            f"{1e6 * r['wall_s'] / r['n_dof']:>7.1f}  {ph['elements']:.2f}/"
            f"{ph['assembly']:.2f}/{ph['factorization']:.2f}/{ph['solve']:.2f}"
            f"  [{r['linear_solver']}]",
            flush=True,
        )
    rows.sort(key=lambda r: r["n_dof"])
    if len(rows) >= 3:
        big = [r for r in rows if r["n_dof"] > 5000] or rows
        p = np.polyfit(np.log([r["n_dof"] for r in big]), np.log([r["wall_s"] for r in big]), 1)
        m = np.polyfit(
            np.log([r["n_dof"] for r in big]), np.log([r["peak_rss_MB"] for r in big]), 1
        )
        print(
            f"fitted exponent: wall time ∝ DOF^{p[0]:.2f}, peak memory ∝ DOF^{m[0]:.2f} "
            "(sizes with > 5000 DOF)"
        )
    if args.json:
        write_text(args.json, json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
